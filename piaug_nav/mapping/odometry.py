"""Lidar odometry: KISS-ICP on one sweep at a time, robust to bad clouds.

Frames (docs/conventions.md): the lidar is mounted at ``mount`` = T_vehicle_lidar (rig.py:
axes aligned with the vehicle). The odometry frame ``odom`` is ``initial_pose`` @ (the vehicle
frame at the first registered sweep), so with the default identity it starts under the rear
axle, z = 0 on the ground. KISS-ICP works in its own frame (the lidar at the first sweep);
T_odom_vehicle = initial @ M @ T_kiss @ M^-1 with M = mount.

Deskewing: KISS-ICP 1.3 maps every point to the time of the *latest* point of the sweep
(measured; its per-point times are normalised by their min and max), so the pose of a
deskewed sweep is stamped ``stamp + max(times)``. With deskewing off but usable times, the
sweep is registered as is and stamped at its middle, ``stamp + (min + max) / 2`` (a rigid fit
of a skewed sweep lands there); without usable times (absent, non-finite or all equal) it is
stamped ``stamp``.
"""

import dataclasses
from typing import NamedTuple, Optional, Union

from kiss_icp.config import KISSConfig
from kiss_icp.kiss_icp import KissICP
import numpy as np

from piaug_nav.mapping import transforms as tf
from piaug_nav.rig import LidarConfig


@dataclasses.dataclass(frozen=True)
class OdometryConfig:
    """KISS-ICP settings plus the checks applied before a sweep is registered."""

    max_range: float = 100.0  # m; farther returns are dropped
    min_range: float = 2.5  # m; nearer returns (the vehicle itself) are dropped
    voxel_size: float = 0.0  # m; 0 = max_range / 100 (KISS-ICP's rule)
    max_points_per_voxel: int = 20
    # Deskew with the cloud's per-point time field when it has a usable one. Off by default:
    # on the simulator KISS-ICP's constant-velocity deskewing made the odometry run away
    # (docs/results/mapping_accuracy.md), while registering the raw sweep drifted 0.3 %.
    deskew: bool = False
    max_num_iterations: int = 500
    convergence_criterion: float = 1.0e-4
    max_num_threads: int = 0  # 0 = automatic
    initial_threshold: float = 2.0  # m, KISS-ICP adaptive threshold before any motion
    min_motion_th: float = 0.1  # m
    min_points: int = 100  # a sweep with fewer finite points in range is skipped

    def __post_init__(self) -> None:
        if not 0 <= self.min_range < self.max_range:
            raise ValueError('need 0 <= min_range < max_range')
        if self.voxel_size < 0 or self.min_points < 1:
            raise ValueError('voxel_size must be >= 0 and min_points >= 1')

    def kiss(self) -> KISSConfig:
        """Return the KISS-ICP configuration."""
        config = KISSConfig()
        config.data.max_range, config.data.min_range = self.max_range, self.min_range
        config.data.deskew = self.deskew
        config.mapping.voxel_size = self.voxel_size or self.max_range / 100.0
        config.mapping.max_points_per_voxel = self.max_points_per_voxel
        config.registration.max_num_iterations = self.max_num_iterations
        config.registration.convergence_criterion = self.convergence_criterion
        config.registration.max_num_threads = self.max_num_threads
        config.adaptive_threshold.initial_threshold = self.initial_threshold
        config.adaptive_threshold.min_motion_th = self.min_motion_th
        return config


class Registered(NamedTuple):
    """One registered sweep."""

    stamp: float  # s, the time the pose and the deskewed points refer to
    sensor_pose: np.ndarray  # (4, 4) T_odom_lidar
    vehicle_pose: np.ndarray  # (4, 4) T_odom_vehicle
    points: np.ndarray  # (M, 3) float64, the deskewed sweep in the odom frame, range-filtered
    dropped: int  # non-finite or out-of-range points that were removed
    deskewed: bool


class Skipped(NamedTuple):
    """A sweep that was not registered, and why (one line)."""

    stamp: float
    reason: str
    kind: str = 'error'  # shape | empty | non-finite | too few | diverged | error


def lidar_mount(lidar: LidarConfig = LidarConfig()) -> np.ndarray:
    """Return T_vehicle_lidar of a rig lidar (axes aligned with the vehicle)."""
    return tf.make_pose(translation=lidar.position())


class LidarOdometry:
    """KISS-ICP wrapped with input checks and the vehicle/odom frames."""

    def __init__(self, config: OdometryConfig = OdometryConfig(),
                 mount: Optional[np.ndarray] = None,
                 initial_pose: Optional[np.ndarray] = None) -> None:
        self.config = config
        self.mount = lidar_mount() if mount is None else np.asarray(mount, dtype=float)
        self.initial = np.eye(4) if initial_pose is None else np.asarray(initial_pose, float)
        self._kiss = KissICP(config.kiss())
        self._to_odom = self.initial @ self.mount  # odom <- kiss frame
        self._last = self._to_odom

    def register(self, points: np.ndarray, times: Optional[np.ndarray] = None,
                 stamp: float = 0.0) -> Union[Registered, Skipped]:
        """Register one sweep of (N, 3) lidar-frame points; ``times`` (N,) s after ``stamp``."""
        points = np.asarray(points)
        if points.ndim != 2 or points.shape[1] != 3:
            return Skipped(stamp, f'points must be (N, 3), got {points.shape}', 'shape')
        keep = self._usable(points, times)
        n_keep = int(keep.sum())
        if n_keep < self.config.min_points:
            kind = ('empty' if len(points) == 0 else 'too few' if n_keep
                    else 'non-finite' if not np.isfinite(points).all(axis=1).any() else 'too few')
            return Skipped(stamp, f'only {n_keep} of {len(points)} points are finite and within '
                                  f'[{self.config.min_range}, {self.config.max_range}] m '
                                  f'(need {self.config.min_points})', kind)
        xyz = np.ascontiguousarray(points[keep], dtype=np.float64)
        usable = usable_times(times, keep)
        stamps = usable if self.config.deskew else np.zeros(0)
        frame, _ = self._kiss.register_frame(xyz, stamps)
        kiss_pose = self._kiss.last_pose
        if not np.isfinite(kiss_pose).all():
            # Start over from the last good pose rather than from the odom origin.
            self._kiss = KissICP(self.config.kiss())
            self._to_odom = self._last
            return Skipped(stamp, 'registration diverged (non-finite pose); odometry restarted',
                           'diverged')
        sensor_pose = self._to_odom @ kiss_pose
        self._last = sensor_pose
        t = stamp + reference_offset(usable, self.config.deskew)
        return Registered(t, sensor_pose, sensor_pose @ tf.invert(self.mount),
                          tf.transform_points(sensor_pose, frame), len(points) - n_keep,
                          bool(len(stamps)))

    def _usable(self, points: np.ndarray, times: Optional[np.ndarray]) -> np.ndarray:
        """Return the mask of finite points within the range limits."""
        with np.errstate(invalid='ignore', over='ignore'):
            r2 = np.einsum('ij,ij->i', points.astype(np.float64), points.astype(np.float64))
            keep = np.isfinite(r2)
            keep &= (r2 >= self.config.min_range ** 2) & (r2 <= self.config.max_range ** 2)
        return keep


def usable_times(times: Optional[np.ndarray], keep: np.ndarray) -> np.ndarray:
    """Return the per-point times of the kept points, or an empty array if not usable."""
    if times is None or len(times) != len(keep):
        return np.zeros(0)
    t = np.asarray(times, dtype=np.float64)[keep]
    if not np.isfinite(t).all() or t.max() - t.min() <= 0:
        return np.zeros(0)
    return t


def reference_offset(times: np.ndarray, deskew: bool) -> float:
    """Return the time (s after the stamp) a registered sweep refers to (module docstring)."""
    if len(times) == 0:
        return 0.0
    return float(times.max()) if deskew else 0.5 * float(times.min() + times.max())
