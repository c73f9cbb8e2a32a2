"""A dataset's odometry conventions, declared once and detected from the data when ``auto``.

Two conventions differ between datasets (docs/conventions.md, "Dataset conventions"):

- ``twist_frame``: the frame of the odometry twist, ``child`` (nav_msgs/Odometry: the child
  frame c) or ``world`` (the odom frame). ``auto`` compares the twist with the velocity
  finite-differenced from the poses (central differences over ``BASELINE`` s), in both frames,
  over the moving samples, and takes the frame whose RMS residual is clearly smaller (at most
  ``CLEAR_RATIO`` of the other's).
- ``heading_offset`` (rad): vehicle frame b = odometry child frame c rotated about z,
  ``R_wb = R_wc Rz(offset)``. ``auto`` compares the direction of travel (of the same position
  differences) with the odometry yaw while moving; the circular mean of their difference
  snaps to the nearest of 0, +pi/2, -pi/2, pi when within ``SNAP_TOLERANCE`` rad, else it is
  refused. The vehicle's origin (rear axle, the KBM's reference point) moves along its heading
  when it does not slide, so a slide or a reversal shows as spread, not as a biased mean as
  long as most of the window is driven forward.

Both need motion: fewer than ``MIN_SAMPLES`` samples at ``MIN_SPEED`` or more is *undecidable*
(the reason says so); ``twist_frame`` also needs the yaw to separate the two frames. The
offline tools (extract, inspect) decide on a whole bag, the nodes online on a sliding window
(:class:`OnlineDetector`). No ROS here: nodes convert their messages and call this module.
"""

import dataclasses
import math
from typing import List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from piaug_nav.core.config import AutoNumber

AUTO = 'auto'
TWIST_FRAMES = (AUTO, 'child', 'world')
SNAP_TARGETS = (0.0, math.pi / 2, -math.pi / 2, math.pi)
# Talon SRX steering feedback: 415 units <-> 30 degrees, sign per TARTANDRIVE.md §2
TALON_TO_DELTA = (30.0 / 415.0) * (-math.pi / 180.0)
BASELINE = 0.2  # s; positions are differenced over +-BASELINE / 2 around every sample
MAX_GAP = 0.25  # s; no difference across a longer gap between two odometry samples
MIN_SPEED = 1.0  # m/s (horizontal): slower samples do not count as moving
MIN_SAMPLES = 25  # moving samples needed for a decision
CLEAR_RATIO = 0.5  # the chosen frame's residual is at most this share of the other's
MAX_RELATIVE_RESIDUAL = 0.5  # ... and at most this share of the RMS speed
SNAP_TOLERANCE = 0.2  # rad
MIN_CONSISTENCY = 0.5  # mean resultant length of the travel-vs-yaw differences
MIN_OPPOSITE = 0.05  # share of samples travelling against the rest that is worth a warning
WINDOW = 10.0  # s of odometry the online detector keeps


@dataclasses.dataclass(frozen=True)
class ConventionsConfig:
    """The dataset conventions of every node and tool (ROS names ``conventions.*``).

    ``heading_offset`` is ``'auto'`` or a number of radians (a YAML number is accepted too);
    ``talon_to_delta`` converts ``/ros_talon/current_position`` (Talon units) to the wheel
    angle in rad (positive = left).
    """

    twist_frame: str = AUTO
    heading_offset: AutoNumber = AUTO
    talon_to_delta: float = TALON_TO_DELTA

    def __post_init__(self) -> None:
        if self.twist_frame not in TWIST_FRAMES:
            raise ValueError(f'conventions.twist_frame must be one of {", ".join(TWIST_FRAMES)}'
                             f', got {self.twist_frame!r}')
        parse_offset(self.heading_offset)
        if not math.isfinite(self.talon_to_delta):
            raise ValueError('conventions.talon_to_delta must be finite')

    @property
    def offset(self) -> Optional[float]:
        """Return the heading offset given in radians, or None for ``auto``."""
        return parse_offset(self.heading_offset)


def parse_offset(value) -> Optional[float]:
    """Return the heading offset (rad) of a parameter value, None for ``auto``; or raise."""
    if isinstance(value, str) and value.strip().lower() == AUTO:
        return None
    try:
        offset = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'conventions.heading_offset must be auto or a number of radians, '
                         f'got {value!r}') from None
    if not math.isfinite(offset):
        raise ValueError('conventions.heading_offset must be finite')
    return offset


class Resolved(NamedTuple):
    """The conventions in force: frame of the twist and heading offset (rad)."""

    twist_frame: str
    heading_offset: float
    source: str  # where they came from: 'params', 'simulator metadata', 'detected', mixed


class TwistFrameResult(NamedTuple):
    """Outcome of :func:`detect_twist_frame`; ``frame`` None = undecidable (``reason``)."""

    frame: Optional[str]
    residual_child: float  # m/s, RMS |twist - finite-differenced velocity in c|
    residual_world: float  # m/s, the same in the world frame
    samples: int  # moving samples used
    reason: str = ''
    speed: float = float('nan')  # m/s, RMS of the finite-differenced velocity

    def describe(self) -> str:
        """One line: the decision and both residuals (none when too few samples moved)."""
        if self.samples < MIN_SAMPLES:
            return f'twist frame undecidable: {self.reason}'
        res = (f'residual child {self.residual_child:.3f} m/s, world '
               f'{self.residual_world:.3f} m/s over {self.samples} moving samples')
        return f'twist frame {self.frame} ({res})' if self.frame else \
            f'twist frame undecidable: {self.reason} ({res})'

    def residual_in(self, frame: str) -> float:
        """Return the RMS residual (m/s) of the twist read in ``frame`` (child or world)."""
        return self.residual_child if frame == 'child' else self.residual_world


class HeadingResult(NamedTuple):
    """Outcome of :func:`detect_heading_offset`; ``offset`` None = undecidable (``reason``)."""

    offset: Optional[float]
    mean: float  # rad, circular mean of (direction of travel - odometry yaw)
    residual: float  # rad, |mean - snapped value| (nan when nothing to snap to)
    spread: float  # rad, circular standard deviation of the differences
    samples: int
    reason: str = ''
    # share of the moving samples that travel opposite (within pi/4 of mean + pi) to the
    # mean direction: driven in reverse, if the mean is the forward one
    opposite: float = 0.0

    def describe(self) -> str:
        """One line: the decision, the mean difference and its residual."""
        if self.samples < MIN_SAMPLES:
            return f'heading offset undecidable: {self.reason}'
        res = (f'travel - yaw {self.mean:+.4f} rad, residual {self.residual:.4f} rad, spread '
               f'{self.spread:.3f} rad over {self.samples} moving samples')
        if self.opposite >= MIN_OPPOSITE:
            res += f', {self.opposite:.0%} of them travelling the opposite way'
        return f'heading offset {self.offset:+.4f} rad ({res})' if self.offset is not None \
            else f'heading offset undecidable: {self.reason} ({res})'

    def reverse_warning(self) -> str:
        """Return one line when a decided offset rests on a drive partly in reverse, else ''.

        The offset is decided on the direction most moving samples travel (module
        docstring): a drive mostly in reverse gives the true offset + pi.
        """
        if self.offset is None or self.opposite < MIN_OPPOSITE:
            return ''
        return (f'heading offset {self.offset:+.4f} rad assumes the vehicle drove forward in '
                f'most of the moving samples; {self.opposite:.0%} travel the opposite way '
                '(reversing): if most of the drive was in reverse, the offset is off by pi; '
                'set conventions.heading_offset')


def wrap(angle):
    """Wrap angles to (-pi, pi]."""
    return np.arctan2(np.sin(angle), np.cos(angle))


def quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """Return (N, 3, 3) rotations of (N, 4) quaternions x, y, z, w (normalised first)."""
    q = np.asarray(q, np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True).clip(1e-12)
    x, y, z, w = q.T
    return np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                     2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                     2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
                    axis=-1).reshape(-1, 3, 3)


def quaternion_yaw(q: np.ndarray) -> np.ndarray:
    """Return the ZYX yaw (rad) of (N, 4) quaternions x, y, z, w."""
    x, y, z, w = np.asarray(q, np.float64).T
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def twist_to_child(quaternion: np.ndarray, linear: np.ndarray, angular: np.ndarray,
                   twist_frame: str) -> Tuple[np.ndarray, np.ndarray]:
    """Return the twist (N, 3), (N, 3) in the child frame: ``v_c = R_wc^T v_w`` if world."""
    linear, angular = np.asarray(linear, np.float64), np.asarray(angular, np.float64)
    if twist_frame == 'child':
        return linear, angular
    if twist_frame != 'world':
        raise ValueError(f'twist frame must be child or world, got {twist_frame!r}')
    r = quaternion_matrices(np.atleast_2d(quaternion))
    lin = np.einsum('nji,nj->ni', r, np.atleast_2d(linear))
    ang = np.einsum('nji,nj->ni', r, np.atleast_2d(angular))
    return lin.reshape(linear.shape), ang.reshape(angular.shape)


def travel_velocities(t: np.ndarray, position: np.ndarray, baseline: float = BASELINE,
                      max_gap: float = MAX_GAP) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return (indices (M,), world velocities (M, 3)) finite-differenced from the positions.

    ``v(t_i) = (p(t_i + h) - p(t_i - h)) / 2h`` with ``h = baseline / 2``, p interpolated
    linearly; only samples whose interval lies inside the data and bridges no gap longer than
    ``max_gap`` get one. ``t`` must be increasing (s).
    """
    t, p = np.asarray(t, np.float64), np.asarray(position, np.float64)
    if len(t) < 3:
        return np.zeros(0, np.int64), np.zeros((0, 3))
    h = 0.5 * baseline
    inside = (t - h >= t[0]) & (t + h <= t[-1])
    gap = np.concatenate([[0], np.cumsum(np.diff(t) > max_gap)])  # gaps before each sample
    lo = np.searchsorted(t, t - h, 'right') - 1  # the samples interpolated around t -+ h
    hi = np.searchsorted(t, t + h, 'left')
    lo, hi = lo.clip(0, len(t) - 1), hi.clip(0, len(t) - 1)
    ok = inside & (gap[hi] == gap[lo])
    idx = np.flatnonzero(ok)
    ahead = np.stack([np.interp(t[idx] + h, t, p[:, k]) for k in range(3)], axis=1)
    behind = np.stack([np.interp(t[idx] - h, t, p[:, k]) for k in range(3)], axis=1)
    return idx, (ahead - behind) / (2 * h)


def _moving(t, position) -> Tuple[np.ndarray, np.ndarray]:
    idx, v = travel_velocities(t, position)
    moving = np.linalg.norm(v[:, :2], axis=1) >= MIN_SPEED
    return idx[moving], v[moving]


def _not_moving(samples: int) -> str:
    return (f'only {samples} odometry samples while moving at {MIN_SPEED:g} m/s or more '
            f'(need {MIN_SAMPLES})')


def detect_twist_frame(t, position, quaternion, linear) -> TwistFrameResult:
    """
    Decide the frame of the odometry twist from the poses (see the module docstring).

    :param t: (N,) increasing stamps, s
    :param position: (N, 3) odometry positions; ``quaternion`` (N, 4) x, y, z, w
    :param linear: (N, 3) the twist's linear velocity as recorded
    """
    idx, v_world = _moving(t, position)
    nan = float('nan')
    if len(idx) < MIN_SAMPLES:
        return TwistFrameResult(None, nan, nan, len(idx), _not_moving(len(idx)))
    r = quaternion_matrices(np.asarray(quaternion)[idx])
    v_child = np.einsum('nji,nj->ni', r, v_world)
    twist = np.asarray(linear, np.float64)[idx]
    res = {frame: float(np.sqrt(np.mean(np.sum((twist - v) ** 2, axis=1))))
           for frame, v in (('child', v_child), ('world', v_world))}
    best = min(res, key=res.get)
    other = res['world' if best == 'child' else 'child']
    speed = float(np.sqrt(np.mean(np.sum(v_world ** 2, axis=1))))
    out = TwistFrameResult(best, res['child'], res['world'], len(idx), speed=speed)
    if res[best] > MAX_RELATIVE_RESIDUAL * speed:  # first: a zero twist fits both "equally"
        return out._replace(frame=None, reason=(
            f'neither frame matches the motion (RMS speed {speed:.2f} m/s; is the twist '
            'recorded at all?)'))
    if res[best] > CLEAR_RATIO * other:
        return out._replace(frame=None, reason=(
            'the two frames fit about equally well (the yaw did not move them apart enough)'))
    return out


def detect_heading_offset(t, position, quaternion) -> HeadingResult:
    """
    Decide the heading offset from the direction of travel and the odometry yaw.

    :param t: (N,) increasing stamps, s; ``position`` (N, 3); ``quaternion`` (N, 4) x, y, z, w
    """
    idx, v_world = _moving(t, position)
    nan = float('nan')
    if len(idx) < MIN_SAMPLES:
        return HeadingResult(None, nan, nan, nan, len(idx), _not_moving(len(idx)))
    travel = np.arctan2(v_world[:, 1], v_world[:, 0])
    d = wrap(travel - quaternion_yaw(np.asarray(quaternion)[idx]))
    resultant = complex(np.mean(np.cos(d)), np.mean(np.sin(d)))
    length = abs(resultant)
    mean = math.atan2(resultant.imag, resultant.real)
    spread = math.sqrt(max(0.0, -2.0 * math.log(max(length, 1e-12))))  # 0.0, never -0.0
    snapped = min(SNAP_TARGETS, key=lambda c: abs(float(wrap(mean - c))))
    residual = abs(float(wrap(mean - snapped)))
    opposite = float(np.mean(np.abs(wrap(d - mean - math.pi)) < math.pi / 4))
    out = HeadingResult(snapped, mean, residual, spread, len(idx), opposite=opposite)
    if length < MIN_CONSISTENCY:
        # axial statistics (the doubled angles): one axis travelled both ways is a drive
        # partly in reverse, which the mean of the single angles cannot show
        axial = complex(np.mean(np.cos(2 * d)), np.mean(np.sin(2 * d)))
        axis = 0.5 * math.atan2(axial.imag, axial.real)
        one_way = float(np.mean(np.abs(wrap(d - axis)) < math.pi / 4))
        other_way = float(np.mean(np.abs(wrap(d - axis - math.pi)) < math.pi / 4))
        reversing = abs(axial) >= MIN_CONSISTENCY
        return out._replace(offset=None, opposite=min(one_way, other_way), reason=(
            'the direction of travel does not keep a fixed angle to the yaw' + (
                f' ({max(one_way, other_way):.0%} / {min(one_way, other_way):.0%} of the '
                'moving samples travel the two ways along one axis: a drive partly in '
                'reverse)' if reversing else '')))
    if residual > SNAP_TOLERANCE:
        return out._replace(offset=None, reason=(
            f'travel - yaw {mean:+.3f} rad is not within {SNAP_TOLERANCE} rad of 0, '
            '+-pi/2 or pi'))
    return out._replace(offset=float(snapped))


class Detection(NamedTuple):
    """Both detections on the same samples."""

    twist: TwistFrameResult
    heading: HeadingResult


def detect(t, position, quaternion, linear) -> Detection:
    """Run both detectors on one set of odometry samples."""
    return Detection(detect_twist_frame(t, position, quaternion, linear),
                     detect_heading_offset(t, position, quaternion))


def resolve(config: ConventionsConfig, detection: Optional[Detection] = None,
            given: Optional[dict] = None) -> Tuple[Optional[Resolved], str]:
    """
    Return (the conventions in force or None, why not / what was used) for one source.

    Precedence per convention: ``given`` (a simulator bag's metadata: ``twist_frame``,
    ``heading_offset``), then a value set in ``config``, then the detection (``auto``).
    """
    given = given or {}
    frame, offset, sources, missing = None, None, [], []
    if given.get('twist_frame') in ('child', 'world'):
        frame, _ = given['twist_frame'], sources.append('simulator metadata')
    elif config.twist_frame != AUTO:
        frame, _ = config.twist_frame, sources.append('params')
    elif detection is not None and detection.twist.frame is not None:
        frame, _ = detection.twist.frame, sources.append('detected')
    else:
        missing.append(detection.twist.describe() if detection is not None
                       else 'twist frame not detected yet')
    if given.get('heading_offset') is not None:
        offset, _ = float(given['heading_offset']), sources.append('simulator metadata')
    elif config.offset is not None:
        offset, _ = config.offset, sources.append('params')
    elif detection is not None and detection.heading.offset is not None:
        offset, _ = detection.heading.offset, sources.append('detected')
    else:
        missing.append(detection.heading.describe() if detection is not None
                       else 'heading offset not detected yet')
    if missing:
        return None, '; '.join(missing)
    source = ' + '.join(sorted(set(sources)))
    return Resolved(frame, offset, source), ''


def log_line(resolved: Resolved, detection: Optional[Detection]) -> str:
    """One line for the logs: the conventions in force and, if detected, both residuals."""
    line = (f'conventions: twist frame {resolved.twist_frame}, heading offset '
            f'{resolved.heading_offset:+.4f} rad ({resolved.source})')
    if detection is not None:
        line += f'; detection: {detection.twist.describe()}; {detection.heading.describe()}'
    return line


def needs_detection(config: ConventionsConfig, given: Optional[dict] = None) -> bool:
    """Return whether any convention is left to the data."""
    given = given or {}
    return (config.twist_frame == AUTO and given.get('twist_frame') not in ('child', 'world')) \
        or (config.offset is None and given.get('heading_offset') is None)


class OnlineDetector:
    """The nodes' detector: odometry samples in, the conventions out once decidable.

    ``add`` keeps the last ``WINDOW`` s of samples and runs the detectors on them every
    ``every`` samples added; while undecided, the first window that decides both fixes them
    for good (``resolved``) and until then ``reason`` says what is missing. Once fixed
    (detected or given), the later windows are still checked: a window that decides another
    value than the one in force (a drive that began in reverse gives the heading offset + pi;
    a wrong ``twist_frame`` in the params) sets ``contradiction`` to one line saying so, and
    the nodes warn with it after each check (``checked``); mppi_node does not drive while it
    is set, and it clears when a later window agrees again. The value in force never changes
    while running.
    """

    def __init__(self, config: ConventionsConfig, every: int = 10) -> None:
        self.config, self.every = config, every
        self.resolved, self.detection = resolve(config)[0], None
        self.reason = '' if self.resolved else 'waiting for moving odometry to detect the ' \
            'conventions'
        self.contradiction = ''
        self.checked = False  # whether the last ``add`` ran the detectors
        self._t: List[float] = []
        self._rows: List[Sequence[float]] = []
        self._added = 0  # samples added since the detectors last ran

    @property
    def ready(self) -> bool:
        """Whether the conventions are known."""
        return self.resolved is not None

    def child_twist(self, quaternion, linear, angular) -> Tuple[np.ndarray, np.ndarray]:
        """Return one sample's twist in the child frame (the conventions must be ready)."""
        return twist_to_child(quaternion, linear, angular, self.resolved.twist_frame)

    def add(self, stamp: float, position, quaternion, linear) -> bool:
        """Add one odometry sample; return True when this sample decided the conventions."""
        self.checked = False
        if self._t and stamp <= self._t[-1]:
            if stamp < self._t[-1] - WINDOW:  # the clock jumped back: start over
                self._t.clear()
                self._rows.clear()
            else:
                return False
        self._t.append(float(stamp))
        self._rows.append(list(position) + list(quaternion) + list(linear))
        while self._t[-1] - self._t[0] > WINDOW:
            self._t.pop(0)
            self._rows.pop(0)
        self._added += 1
        self.checked = self._added >= self.every
        if not self.checked:
            return False
        self._added = 0
        rows = np.asarray(self._rows, np.float64)
        detection = detect(np.asarray(self._t), rows[:, :3], rows[:, 3:7], rows[:, 7:10])
        if self.resolved is not None:
            self.contradiction = contradiction(self.resolved, detection)
            return False
        self.detection = detection
        self.resolved, why = resolve(self.config, detection)
        if self.resolved is None:
            self.reason = f'conventions undecided: {why}'
            return False
        self.reason = ''
        # a value given in the params that this same window contradicts: said at once
        self.contradiction = contradiction(self.resolved, detection)
        return True


def contradiction(resolved: Resolved, detection: Detection,
                  source: str = f'the last {WINDOW:g} s of odometry') -> str:
    """Return one line if ``detection`` (of ``source``) decides otherwise than ``resolved``."""
    found = []
    t = detection.twist
    if t.frame is not None and t.frame != resolved.twist_frame:
        found.append(f'twist frame {t.frame} (in force: {resolved.twist_frame}; residual child '
                     f'{t.residual_child:.3f}, world {t.residual_world:.3f} m/s)')
    elif t.frame is None and t.samples >= MIN_SAMPLES and \
            t.residual_in(resolved.twist_frame) > MAX_RELATIVE_RESIDUAL * t.speed:
        found.append(f'the twist read in frame {resolved.twist_frame} does not match the '
                     f'motion (residual {t.residual_in(resolved.twist_frame):.3f} m/s for an RMS '
                     f'speed of {t.speed:.3f} m/s)')
    offset = detection.heading.offset
    apart = abs(float(wrap(offset - resolved.heading_offset))) if offset is not None else 0.0
    if apart > SNAP_TOLERANCE:
        found.append(f'heading offset {offset:+.4f} rad (in force: '
                     f'{resolved.heading_offset:+.4f}' + (
                         '; a window driven in reverse shows the offset + pi)'
                         if apart > math.pi - SNAP_TOLERANCE else ')'))
    if not found:
        return ''
    return (f'conventions contradicted by {source}: '
            + '; '.join(found) + f'; kept the {resolved.source} values (set twist_frame / '
            'heading_offset to fix them)')
