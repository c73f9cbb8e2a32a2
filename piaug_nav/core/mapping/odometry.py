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

INS motion prior (pose_source ``kiss_ins_prior``, :class:`LidarOdometry` with an ``ins``
track): KISS-ICP predicts each sweep with its constant-velocity model, ``last_delta`` (the
motion between the two previous sweeps), which is both the ICP initial guess and the deskew
motion. With an INS, ``last_delta`` is replaced before every sweep by the INS's vehicle motion
between the two sweeps' reference times, taken to the lidar (``M^-1 D M``), and the odom frame
is anchored at the INS pose of the first sweep, so the lidar odometry starts in the INS frame.
With ``ins.deskew`` and usable times, the sweep is deskewed with the INS pose of every firing
time (to its latest point, ``stamp + max(times)``) before KISS-ICP sees it (its own deskew is
then not used). A registration that moves the pose farther than ``ins.max_correction`` /
``ins.max_rotation_correction`` from the INS prediction is rejected (the sweep keeps the
prediction, and is mapped with it): on the simulator's first moving sweeps KISS-ICP's minimum
lies decimetres to metres from the truth even from the true pose (mapping_accuracy.md).
Without a usable INS the sweep falls back to KISS-ICP's own model and deskew setting, and says
so in ``Registered.note``.

INS poses (pose_source ``ins``, :class:`InsOdometry`): no registration; the vehicle pose of a
sweep is the INS pose at its reference time and, with usable per-point times and
``ins.deskew``, every point is placed with the INS pose of its own firing time.
"""

import dataclasses
from typing import NamedTuple, Optional, Tuple, Union

from kiss_icp.config import KISSConfig
from kiss_icp.kiss_icp import KissICP
import numpy as np

from piaug_nav.core.mapping import transforms as tf
from piaug_nav.core.mapping.ins import deskew, InsTrack
from piaug_nav.core.rig import LidarConfig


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
    note: str = ''  # a fallback taken for this sweep (for a throttled warning), '' = none


class Skipped(NamedTuple):
    """A sweep that was not registered, and why (one line)."""

    stamp: float
    reason: str
    kind: str = 'error'  # shape | empty | non-finite | too few | diverged | no ins | error


def lidar_mount(lidar: LidarConfig = LidarConfig()) -> np.ndarray:
    """Return T_vehicle_lidar of a rig lidar (axes aligned with the vehicle)."""
    return tf.make_pose(translation=lidar.position())


class LidarOdometry:
    """KISS-ICP wrapped with input checks and the vehicle/odom frames; optional INS prior."""

    def __init__(self, config: OdometryConfig = OdometryConfig(),
                 mount: Optional[np.ndarray] = None,
                 initial_pose: Optional[np.ndarray] = None,
                 ins: Optional[InsTrack] = None) -> None:
        self.config = config
        self.mount = lidar_mount() if mount is None else np.asarray(mount, dtype=float)
        self.initial = np.eye(4) if initial_pose is None else np.asarray(initial_pose, float)
        self.ins = ins
        self._kiss = KissICP(config.kiss())
        self._to_odom = self.initial @ self.mount  # odom <- kiss frame
        self._last = self._to_odom
        self._anchored = ins is None  # with an INS, the odom frame waits for its first pose
        self._first_stamp: Optional[float] = None
        self._last_time: Optional[float] = None  # reference time of the last registered sweep

    def register(self, points: np.ndarray, times: Optional[np.ndarray] = None,
                 stamp: float = 0.0) -> Union[Registered, Skipped]:
        """Register one sweep of (N, 3) lidar-frame points; ``times`` (N,) s after ``stamp``."""
        checked = check_sweep(points, times, stamp, self.config)
        if isinstance(checked, Skipped):
            return checked
        xyz, usable, dropped = checked
        xyz, t, stamps, deskewed, note = self._deskew(xyz, usable, stamp)
        predicted = self._predict(t, stamp)
        if isinstance(predicted, Skipped):
            return predicted
        if self.ins is not None and self._last_time is not None and not predicted:
            frame, gated = self._register_gated(xyz, stamps)
        else:
            (frame, _), gated = self._kiss.register_frame(xyz, stamps), ''
        kiss_pose = self._kiss.last_pose
        if not np.isfinite(kiss_pose).all():
            # Start over from the last good pose rather than from the odom origin.
            self._kiss = KissICP(self.config.kiss())
            self._to_odom, self._last_time = self._last, None
            return Skipped(stamp, 'registration diverged (non-finite pose); odometry restarted',
                           'diverged')
        sensor_pose = self._to_odom @ kiss_pose
        self._last, self._last_time = sensor_pose, t
        return Registered(t, sensor_pose, sensor_pose @ tf.invert(self.mount),
                          tf.transform_points(sensor_pose, frame), dropped, deskewed,
                          '; '.join(n for n in (note, predicted, gated) if n))

    def _register_gated(self, xyz: np.ndarray, stamps: np.ndarray) -> Tuple[np.ndarray, str]:
        """Run KissICP.register_frame (kiss-icp 1.3, step by step) with the INS gate.

        :return: (the preprocessed sweep, '' or the note of a rejected registration)
        """
        kiss, c = self._kiss, self.ins.config
        frame = kiss.preprocessor.preprocess(xyz, stamps, kiss.last_delta)
        source, frame_downsample = kiss.voxelize(frame)
        sigma = kiss.adaptive_threshold.get_threshold()
        guess = kiss.last_pose @ kiss.last_delta  # the INS prediction
        new_pose = kiss.registration.align_points_to_map(
            points=source, voxel_map=kiss.local_map, initial_guess=guess,
            max_correspondance_distance=3 * sigma, kernel=sigma)
        deviation = tf.invert(guess) @ new_pose
        shift = float(np.linalg.norm(deviation[:3, 3]))
        angle = float(np.arccos(np.clip((np.trace(deviation[:3, :3]) - 1) / 2, -1.0, 1.0)))
        note = ''
        if not np.isfinite(deviation).all() or (c.max_correction > 0 and (
                shift > c.max_correction or angle > c.max_rotation_correction)):
            note = (f'registration {shift:.2f} m / {np.degrees(angle):.1f} deg from the INS '
                    f'prediction: rejected, INS-predicted pose used')
            new_pose, deviation = guess, np.eye(4)
        kiss.adaptive_threshold.update_model_deviation(deviation)
        kiss.local_map.update(frame_downsample, new_pose)
        kiss.last_delta = tf.invert(kiss.last_pose) @ new_pose
        kiss.last_pose = new_pose
        return frame, note

    def _deskew(self, xyz: np.ndarray, usable: np.ndarray, stamp: float):
        """Return (points, reference time, times for KISS-ICP, deskewed, note) of a sweep."""
        note = ''
        if self.ins is not None and self.ins.config.deskew and len(usable):
            end = stamp + reference_offset(usable, True)
            moved = deskew(self.ins, xyz, stamp + usable, self.mount, end)
            if moved.value is not None:
                return moved.value, end, np.zeros(0), True, ''
            note = f'no INS deskew ({moved.reason})'
        stamps = usable if self.config.deskew else np.zeros(0)
        return (xyz, stamp + reference_offset(usable, self.config.deskew), stamps,
                bool(len(stamps)), note)

    def _predict(self, t: float, stamp: float) -> Union[str, Skipped]:
        """Anchor the odom frame and set KISS-ICP's motion prior from the INS (if any).

        :return: '' or the fallback taken (a note), or a Skipped while waiting for the INS
        """
        if self.ins is None:
            return ''
        if not self._anchored:
            start = self.ins.pose_at(t)
            if start.value is None:
                self._first_stamp = stamp if self._first_stamp is None else self._first_stamp
                if stamp - self._first_stamp < self.ins.config.wait:
                    return Skipped(stamp, f'waiting for the INS odometry to anchor the odom '
                                          f'frame: {start.reason}', 'no ins')
                self._anchored = True
                return (f'no INS pose to anchor the odom frame after {self.ins.config.wait} s '
                        f'({start.reason}): started at initial_pose')
            self.initial, self._anchored = start.value, True
            self._to_odom = self._last = start.value @ self.mount
            return ''
        if self._last_time is None:
            return ''
        motion = self.ins.motion(self._last_time, t)
        if motion.value is None:
            return f'no INS motion prior ({motion.reason}): constant-velocity model'
        self._kiss.last_delta = tf.invert(self.mount) @ motion.value @ self.mount
        return ''


class InsOdometry:
    """The INS poses as the sweeps' poses (pose_source ins): input checks, deskew, frames."""

    def __init__(self, config: OdometryConfig, mount: Optional[np.ndarray],
                 ins: InsTrack) -> None:
        self.config, self.ins = config, ins
        self.mount = lidar_mount() if mount is None else np.asarray(mount, dtype=float)

    def register(self, points: np.ndarray, times: Optional[np.ndarray] = None,
                 stamp: float = 0.0) -> Union[Registered, Skipped]:
        """Place one sweep of (N, 3) lidar-frame points with the INS; ``times`` as above."""
        checked = check_sweep(points, times, stamp, self.config)
        if isinstance(checked, Skipped):
            return checked
        xyz, usable, dropped = checked
        ins_deskew = self.ins.config.deskew and len(usable) > 0
        t = stamp + reference_offset(usable, ins_deskew)
        found = self.ins.pose_at(t)
        if found.value is None:
            return Skipped(stamp, f'no INS pose for the sweep: {found.reason}', 'no ins')
        sensor_pose = found.value @ self.mount
        note = ''
        if ins_deskew:
            moved = deskew(self.ins, xyz, stamp + usable, self.mount, t)
            if moved.value is None:
                note = f'no INS deskew ({moved.reason})'
            xyz = moved.value if moved.value is not None else xyz
        return Registered(t, sensor_pose, found.value, tf.transform_points(sensor_pose, xyz),
                          dropped, ins_deskew and not note, note)


def check_sweep(points: np.ndarray, times: Optional[np.ndarray], stamp: float,
                config: OdometryConfig) -> Union[Tuple[np.ndarray, np.ndarray, int], Skipped]:
    """Return (finite in-range points (M, 3) float64, their usable times, dropped) or Skipped."""
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3:
        return Skipped(stamp, f'points must be (N, 3), got {points.shape}', 'shape')
    with np.errstate(invalid='ignore', over='ignore'):
        r2 = np.einsum('ij,ij->i', points.astype(np.float64), points.astype(np.float64))
        keep = np.isfinite(r2)
        keep &= (r2 >= config.min_range ** 2) & (r2 <= config.max_range ** 2)
    n_keep = int(keep.sum())
    if n_keep < config.min_points:
        kind = ('empty' if len(points) == 0 else 'too few' if n_keep
                else 'non-finite' if not np.isfinite(points).all(axis=1).any() else 'too few')
        return Skipped(stamp, f'only {n_keep} of {len(points)} points are finite and within '
                              f'[{config.min_range}, {config.max_range}] m '
                              f'(need {config.min_points})', kind)
    xyz = np.ascontiguousarray(points[keep], dtype=np.float64)
    return xyz, usable_times(times, keep), len(points) - n_keep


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
