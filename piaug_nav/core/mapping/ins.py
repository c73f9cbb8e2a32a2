"""The vehicle's GPS/INS odometry for the mapping pipelines: a short, interpolated pose history.

The INS (``/odometry/filtered_odom`` on TartanDrive and in the simulator) reports the pose of
the odometry child frame ``c`` in its odom frame and the twist in ``c``. The vehicle frame is
``b``, with ``R_wb = R_wc Rz(heading_offset)`` (docs/conventions.md). :class:`InsTrack` keeps
the last few seconds of vehicle poses and answers the lidar pipelines' questions: the vehicle
poses at given times (linear in position, normalised-linear in the quaternion between the two
samples around each time, or a short extrapolation with the newest sample's twist), the motion
between two times, ``T(t0)^-1 T(t1)``, and the sweep deskewed with a pose per point time (the
simulator's vehicle, without suspension, rolls and pitches with every bump, within a sweep: a
constant-velocity deskew cannot follow that, poses at 50 Hz can). A question it cannot answer
(no sample yet, a gap, too old, too far ahead) gets a one-line reason instead of a pose.
"""

import bisect
import dataclasses
from typing import List, NamedTuple, Optional, Sequence

import numpy as np

from piaug_nav.core.mapping import transforms as tf


@dataclasses.dataclass(frozen=True)
class InsConfig:
    """Where the INS odometry comes from and how far it may be trusted in time."""

    # nodes: nav_msgs/Odometry of the vehicle (relative); its twist frame and heading offset
    # are costmap_node's ``conventions.*`` (data/conventions.py)
    topic: str = 'odometry/filtered_odom'
    max_gap: float = 0.25  # s; no interpolation across a longer gap between two samples
    max_extrapolation: float = 0.05  # s past the newest sample (its twist, held)
    history: float = 3.0  # s of samples kept
    # pose_source kiss_ins_prior: sweeps wait this long (s) for a first INS pose to anchor the
    # odom frame in the INS frame; then the odometry starts at initial_pose instead.
    wait: float = 1.0
    # Deskew sweeps (with usable per-point times) with the INS pose of every firing time.
    deskew: bool = True
    # s, time constant of a complementary filter of the INS pose with the INS's own twist
    # (predict with the twist, pull towards the reported pose); 0 = the reported poses as they
    # are. The simulator's INS pose has white noise (3 mrad, 2 cm) on every message, its twist
    # far less per sweep; see mapping_accuracy.md.
    smoothing: float = 0.2
    # pose_source kiss_ins_prior: an ICP result farther than this from the INS prediction
    # (m, rad per sweep) is not trusted: the sweep takes the INS-predicted pose (0 = no gate).
    max_correction: float = 0.2
    max_rotation_correction: float = 0.0175
    # Nodes: a sweep whose last point is up to ``sweep_wait`` s (beyond max_extrapolation)
    # newer than the newest INS sample (the cloud arrived before the odometry of the same
    # moment) waits for the INS instead of being skipped; at most ``pending_sweeps`` wait.
    sweep_wait: float = 0.25
    pending_sweeps: int = 3
    # Nodes: a sweep waits for the INS sample at or after its last point, so its poses are
    # interpolated (as tf2's message filters wait for a transform rather than extrapolate);
    # only a sweep pushed out of the queue (``pending_sweeps``) extrapolates. Without it the
    # poses of a sweep depended on whether its cloud or the odometry of the same moment came
    # first, and the same lockstep run gave different costmaps (docs/results/figure8.md).
    interpolate: bool = True

    def __post_init__(self) -> None:
        if min(self.max_gap, self.history) <= 0 or \
                min(self.max_extrapolation, self.wait, self.smoothing, self.max_correction,
                    self.max_rotation_correction) < 0:
            raise ValueError('ins: max_gap and history must be > 0, max_extrapolation, wait, '
                             'smoothing and the corrections >= 0')
        if self.sweep_wait < 0 or self.pending_sweeps < 0:
            raise ValueError(f'ins: sweep_wait and pending_sweeps must be >= 0, got '
                             f'{self.sweep_wait}, {self.pending_sweeps}')


class InsSample(NamedTuple):
    """One INS message as the vehicle's pose and body twist."""

    stamp: float  # s
    pose: np.ndarray  # (4, 4) T_odom_vehicle
    linear: np.ndarray  # (3,) m/s, vehicle frame
    angular: np.ndarray  # (3,) rad/s, vehicle frame


class Lookup(NamedTuple):
    """Poses, a motion or points from the track, or ``None`` and why not."""

    value: Optional[np.ndarray]
    reason: str = ''


def vehicle_sample(stamp: float, position: Sequence[float], quaternion: Sequence[float],
                   linear: Sequence[float], angular: Sequence[float],
                   heading_offset: float = 0.0) -> InsSample:
    """Return the vehicle-frame sample of an INS message (child frame rotated by the offset)."""
    rz = tf.rot_z(heading_offset)
    pose = tf.arrays_to_pose(position, quaternion)
    pose[:3, :3] = pose[:3, :3] @ rz
    return InsSample(float(stamp), pose, rz.T @ np.asarray(linear, float),
                     rz.T @ np.asarray(angular, float))


def _skew(w: np.ndarray) -> np.ndarray:
    k = np.zeros(w.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    return k


def _series(w: np.ndarray):
    """Return (K, sin t / t, (1 - cos t) / t^2, (t - sin t) / t^3) of rotation vectors w."""
    angle = np.linalg.norm(w, axis=-1)[..., None, None]
    small = angle < 1e-6
    t = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle ** 2 / 6, np.sin(t) / t)
    b = np.where(small, 0.5 - angle ** 2 / 24, (1.0 - np.cos(t)) / t ** 2)
    c = np.where(small, 1.0 / 6 - angle ** 2 / 120, (t - np.sin(t)) / t ** 3)
    return _skew(w), a, b, c


def rotation_exp(rotvec: np.ndarray) -> np.ndarray:
    """Return the rotation matrices (..., 3, 3) of rotation vectors (..., 3) (Rodrigues)."""
    k, a, b, _ = _series(np.asarray(rotvec, dtype=np.float64))
    return np.eye(3) + a * k + b * (k @ k)


def twist_exp(linear: np.ndarray, angular: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Return the motions (N, 4, 4) of body twists (3,) held for ``dt`` (N,) s (SE(3) exp)."""
    dt = np.atleast_1d(np.asarray(dt, dtype=np.float64))[:, None]
    k, a, b, c = _series(np.asarray(angular, float)[None, :] * dt)
    out = np.broadcast_to(np.eye(4), (len(dt), 4, 4)).copy()
    out[:, :3, :3] = np.eye(3) + a * k + b * (k @ k)
    v = np.eye(3) + b * k + c * (k @ k)
    out[:, :3, 3] = np.einsum('nij,nj->ni', v, np.asarray(linear, float)[None, :] * dt)
    return out


def exp_se3(linear: np.ndarray, angular: np.ndarray, dt: float) -> np.ndarray:
    """Return the 4x4 motion of a body twist held for ``dt`` s."""
    return twist_exp(linear, angular, np.array([dt]))[0]


def quaternions_to_matrices(q: np.ndarray) -> np.ndarray:
    """Return the rotations (N, 3, 3) of quaternions (N, 4) x, y, z, w (normalised first)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], 1)


class InsTrack:
    """The last ``history`` seconds of INS samples, in stamp order."""

    def __init__(self, config: InsConfig = InsConfig()) -> None:
        self.config = config
        self.samples: List[InsSample] = []
        self._stamps: List[float] = []
        self._quaternions: List[np.ndarray] = []

    @property
    def newest(self) -> float:
        """Stamp (s) of the newest sample; -inf when there is none."""
        return self._stamps[-1] if self._stamps else -float('inf')

    def covers(self, t: float) -> bool:
        """Return whether a pose at ``t`` needs no more extrapolation than allowed."""
        return t - self.newest <= self.config.max_extrapolation

    def ready(self, t: float) -> bool:
        """Return whether a waiting sweep ending at ``t`` may go.

        With ``interpolate``: once a sample at or after ``t`` is there; without: once the
        allowed extrapolation covers ``t``.
        """
        return self.newest >= t if self.config.interpolate else self.covers(t)

    def worth_waiting(self, t: float) -> bool:
        """Return whether a sweep ending at ``t`` should wait for the next INS samples."""
        c = self.config
        goes_at_once = 0.0 if c.interpolate else c.max_extrapolation  # past the newest sample
        ahead = t - self.newest - goes_at_once
        return 0.0 < ahead <= c.sweep_wait + c.max_extrapolation - goes_at_once

    def add(self, sample: InsSample) -> str:
        """Add a sample; return '' or why it was rejected (non-finite, not newer).

        A sample older than the newest by more than ``history`` (a clock that jumped back)
        clears the track and starts it again.
        """
        values = np.concatenate([[sample.stamp], sample.pose.ravel(), sample.linear,
                                 sample.angular])
        if not np.isfinite(values).all():
            return 'non-finite INS odometry'
        if abs(np.linalg.det(sample.pose[:3, :3]) - 1.0) > 1e-3:
            return 'INS odometry with an invalid orientation'
        if self._stamps and sample.stamp <= self._stamps[-1]:
            if sample.stamp >= self._stamps[-1] - self.config.history:
                return (f'INS odometry at {sample.stamp:.3f} s is not newer than the last one '
                        f'({self._stamps[-1]:.3f} s)')
            # The clock jumped back by more than the history (a replay restarted): start over.
            del self.samples[:], self._stamps[:], self._quaternions[:]
        sample = self._smooth(sample)
        self.samples.append(sample)
        self._stamps.append(sample.stamp)
        self._quaternions.append(tf.matrix_to_quaternion(sample.pose[:3, :3]))
        old = bisect.bisect_left(self._stamps, sample.stamp - self.config.history)
        del self.samples[:old], self._stamps[:old], self._quaternions[:old]
        return ''

    def _smooth(self, sample: InsSample) -> InsSample:
        """Return the sample with its pose filtered (``InsConfig.smoothing``)."""
        if not self.samples or self.config.smoothing <= 0:
            return sample
        last = self.samples[-1]
        dt = sample.stamp - last.stamp
        if dt > self.config.max_gap:
            return sample
        # Trapezoidal twist over the interval, then a first-order pull towards the report.
        predicted = last.pose @ exp_se3(0.5 * (last.linear + sample.linear),
                                        0.5 * (last.angular + sample.angular), dt)
        w = dt / (self.config.smoothing + dt)
        qa = tf.matrix_to_quaternion(predicted[:3, :3])
        qb = tf.matrix_to_quaternion(sample.pose[:3, :3])
        qb = qb if qa @ qb >= 0 else -qb
        pose = tf.make_pose(tf.quaternion_to_matrix((1 - w) * qa + w * qb),
                            (1 - w) * predicted[:3, 3] + w * sample.pose[:3, 3])
        return sample._replace(pose=pose)

    def poses_at(self, times: np.ndarray) -> Lookup:
        """Return the vehicle poses (N, 4, 4) at ``times`` (N,) s, or why there are none."""
        c, t = self.config, np.asarray(times, dtype=np.float64)
        if not self.samples:
            return Lookup(None, 'no INS odometry received yet')
        stamps = np.asarray(self._stamps)
        if t.min() < stamps[0]:
            return Lookup(None, f'no INS odometry before {t.min():.3f} s (oldest kept '
                                f'{stamps[0]:.3f} s)')
        ahead = t.max() - stamps[-1]
        if ahead > c.max_extrapolation:
            return Lookup(None, f'the newest INS odometry is {ahead:.3f} s older than the sweep '
                                f'(max_extrapolation {c.max_extrapolation} s)')
        j = np.clip(np.searchsorted(stamps, t, side='right'), 1, len(stamps) - 1)
        if len(stamps) > 1:
            gap = float((stamps[j] - stamps[j - 1])[t < stamps[-1]].max(initial=0.0))
            if gap > c.max_gap:
                return Lookup(None, f'a {gap:.3f} s gap in the INS odometry (max_gap '
                                    f'{c.max_gap} s)')
        poses = np.empty((len(t), 4, 4))
        inside = t <= stamps[-1]
        if len(stamps) > 1 and inside.any():
            a, b = j[inside] - 1, j[inside]
            w = ((t[inside] - stamps[a]) / (stamps[b] - stamps[a]))[:, None]
            qs = np.asarray(self._quaternions)
            qb = qs[b] * np.sign(np.einsum('ij,ij->i', qs[a], qs[b]))[:, None]
            positions = np.stack([s.pose[:3, 3] for s in self.samples])
            poses[inside] = np.eye(4)
            poses[inside, :3, :3] = quaternions_to_matrices((1 - w) * qs[a] + w * qb)
            poses[inside, :3, 3] = (1 - w) * positions[a] + w * positions[b]
        late = ~inside if len(stamps) > 1 else np.ones(len(t), bool)
        if late.any():  # at or past the newest sample: its twist, held
            last = self.samples[-1]
            poses[late] = last.pose @ twist_exp(last.linear, last.angular,
                                                t[late] - last.stamp)
        return Lookup(poses)

    def pose_at(self, t: float) -> Lookup:
        """Return the vehicle pose (4, 4) at ``t`` s, or why there is none."""
        found = self.poses_at(np.array([t]))
        return found if found.value is None else Lookup(found.value[0])

    def motion(self, t0: float, t1: float) -> Lookup:
        """Return the vehicle motion ``T(t0)^-1 T(t1)`` (4x4), or why there is none."""
        found = self.poses_at(np.array([t0, t1]))
        return found if found.value is None else Lookup(tf.invert(found.value[0]) @ found.value[1])


def deskew(track: InsTrack, points: np.ndarray, times: np.ndarray, mount: np.ndarray,
           reference_time: float) -> Lookup:
    """Return sweep points moved with the INS pose of each point's time to ``reference_time``.

    :param points: (N, 3) in the lidar frame at each point's time
    :param times: (N,) s, the absolute time of each point
    :param mount: (4, 4) T_vehicle_lidar
    :return: Lookup whose ``value`` holds the (N, 3) points in the lidar frame at
        ``reference_time``, or the reason why not
    """
    keys, inverse = np.unique(times, return_inverse=True)  # one pose per firing time
    found = track.poses_at(np.append(keys, reference_time))
    if found.value is None:
        return found
    sensor = found.value @ mount  # (K + 1, 4, 4) T_odom_lidar
    to_ref = np.einsum('ij,njk->nik', tf.invert(sensor[-1]), sensor[:-1])
    out = np.einsum('nij,nj->ni', to_ref[inverse, :3, :3], points) + to_ref[inverse, :3, 3]
    return Lookup(out)
