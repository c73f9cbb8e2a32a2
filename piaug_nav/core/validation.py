"""Checks of every input field the nodes use, without ROS: one short reason per failure.

``piaug_nav.ros.msgs`` converts messages and calls these checks; nodes catch
:class:`InvalidInput` (a ``ValueError``), count it by its ``reason`` and log one throttled
warning per distinct reason (:class:`ReasonLog`). The stateful checks (odometry jumps, header
stamps against the node clock) are small classes here too, so that they are testable on plain
numbers. Limits are parameters (:class:`InputLimits`, ``limits.*`` on the nodes).
"""

import dataclasses
import math
import re
import threading
import time
from typing import Callable, Dict, Optional, Sequence, Tuple

import numpy as np

# Talon SRX position limit of the steering servo (TARTANDRIVE.md: range +-450 "degrees").
TALON_LIMIT = 450.0


class InvalidInput(ValueError):
    """An input message that must not be used; ``reason`` is its short, stable key."""

    def __init__(self, reason: str, detail: str = '') -> None:
        self.reason = reason
        super().__init__(f'{reason}: {detail}' if detail else reason)


@dataclasses.dataclass(frozen=True)
class InputLimits:
    """What the nodes accept (ROS names ``limits.*``)."""

    costmap_resolution_min: float = 0.02  # m per cell
    costmap_resolution_max: float = 5.0
    max_cells: int = 4_000_000  # of a costmap, local maps or image (pixels)
    planar_tolerance: float = 1e-3  # |qx|, |qy| of a grid origin that must be planar
    quaternion_tolerance: float = 0.05  # | |q| - 1 | up to this is normalised, above rejected
    max_position: float = 1.0e5  # m from the odometry origin
    max_speed: float = 40.0  # m/s, linear twist norm
    max_angular_rate: float = 10.0  # rad/s, angular twist norm
    # m a position may move between two odometry messages beyond max_speed * dt
    max_jump: float = 5.0
    talon_limit: float = TALON_LIMIT  # |steering feedback| in Talon units
    max_points: int = 1_000_000  # of one point cloud
    future_tolerance: float = 0.5  # s a header stamp may lie ahead of the node clock
    max_height: float = 1000.0  # m, |a local-map height| (min, max, mean, std layers)

    def __post_init__(self) -> None:
        if not 0 < self.costmap_resolution_min <= self.costmap_resolution_max:
            raise ValueError('0 < costmap_resolution_min <= costmap_resolution_max is required')
        if min(self.max_cells, self.max_points) < 1:
            raise ValueError('max_cells and max_points must be positive')
        if min(self.quaternion_tolerance, self.planar_tolerance, self.max_position,
               self.max_speed, self.max_angular_rate, self.max_jump, self.talon_limit,
               self.future_tolerance, self.max_height) <= 0:
            raise ValueError('every tolerance and limit must be positive')


DEFAULT_LIMITS = InputLimits()


def finite(name: str, *arrays) -> None:
    """Raise InvalidInput unless every value is finite."""
    for a in arrays:
        if not np.isfinite(np.asarray(a, dtype=np.float64)).all():
            raise InvalidInput(f'{name} non-finite')


def unit_quaternion(name: str, q: Sequence[float], tolerance: float) -> np.ndarray:
    """Return ``q`` normalised if its norm is within ``tolerance`` of 1; else raise."""
    q = np.asarray(q, dtype=np.float64)
    finite(f'{name} orientation', q)
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > tolerance:
        raise InvalidInput(f'{name} orientation is not a unit quaternion', f'norm {norm:.3g}')
    return q / norm


def planar_quaternion(name: str, q: Sequence[float], limits: InputLimits) -> np.ndarray:
    """Return a unit quaternion that only rotates about z (a map lying in the plane)."""
    q = unit_quaternion(name, q, limits.quaternion_tolerance)
    if abs(q[0]) > limits.planar_tolerance or abs(q[1]) > limits.planar_tolerance:
        raise InvalidInput(f'{name} orientation not planar', f'{q.round(3).tolist()}')
    return q


def grid_size(name: str, width: int, height: int, limits: InputLimits) -> None:
    """Raise unless a width x height grid is non-empty and under the cell limit."""
    if width <= 0 or height <= 0:
        raise InvalidInput(f'{name} empty', f'{width}x{height} cells')
    if width * height > limits.max_cells:
        raise InvalidInput(f'{name} too large', f'{width}x{height} > {limits.max_cells} cells')


def resolution(name: str, value: float, limits: InputLimits) -> float:
    """Return a finite cell size within the limits; else raise."""
    slack = 1e-6  # relative: the message field is float32 (0.02 arrives as 0.0199999996)
    if not (math.isfinite(value) and limits.costmap_resolution_min * (1 - slack) <= value
            <= limits.costmap_resolution_max * (1 + slack)):
        raise InvalidInput(f'{name} resolution out of range',
                           f'{value!r} m not in [{limits.costmap_resolution_min}, '
                           f'{limits.costmap_resolution_max}]')
    return float(value)


def plausible_origin(name: str, position, limits: InputLimits) -> None:
    """Raise for a grid origin that is non-finite or beyond ``max_position`` of the origin."""
    finite(f'{name} origin', position)
    if float(np.abs(np.asarray(position, dtype=np.float64)).max()) > limits.max_position:
        raise InvalidInput(f'{name} origin implausible',
                           f'beyond {limits.max_position:g} m of the origin')


def costmap(width: int, height: int, length: int, res: float, position, quaternion,
            limits: InputLimits = DEFAULT_LIMITS) -> np.ndarray:
    """Check an occupancy grid's fields; return its normalised origin quaternion."""
    grid_size('costmap', width, height, limits)
    if length != width * height:
        raise InvalidInput('costmap size mismatch', f'{width}x{height} with {length} cells')
    resolution('costmap', res, limits)
    plausible_origin('costmap', position, limits)
    return planar_quaternion('costmap origin', quaternion, limits)


def costmap_cells(cells: np.ndarray) -> None:
    """Raise unless every cell is an OccupancyGrid value: -1 (unknown) or 0..100.

    Below -1 was read as unknown (cost 0) and driven through; above 100 as lethal.
    """
    bad = cells[(cells < -1) | (cells > 100)]
    if bad.size:
        raise InvalidInput('costmap cells out of range',
                           f'{bad.size} cell(s) outside -1 (unknown) and 0..100, e.g. '
                           f'{int(bad[0])}')


def local_maps(width: int, height: int, lengths: Tuple[int, int, int], res: float, position,
               quaternion, limits: InputLimits = DEFAULT_LIMITS) -> np.ndarray:
    """Check LocalMaps sizes (before any resize) and pose; return the origin quaternion."""
    grid_size('local maps', width, height, limits)
    if tuple(lengths) != (3 * width * height, 4 * width * height, width * height):
        raise InvalidInput('local maps size mismatch',
                           f'layers rgb/heights/valid of {tuple(lengths)} values do not match '
                           f'{width}x{height}')
    resolution('local maps', res, limits)
    plausible_origin('local maps', position, limits)
    return planar_quaternion('local maps origin', quaternion, limits)


def local_map_heights(heights: np.ndarray, limits: InputLimits = DEFAULT_LIMITS) -> None:
    """Raise for a finite local-map height beyond ``max_height`` (NaN/inf: empty cells)."""
    finite_values = heights[np.isfinite(heights)]
    if finite_values.size and float(np.abs(finite_values).max()) > limits.max_height:
        raise InvalidInput('local maps heights implausible',
                           f'|height| up to {float(np.abs(finite_values).max()):.3g} m > '
                           f'{limits.max_height:g} m')


def image(width: int, height: int, limits: InputLimits = DEFAULT_LIMITS) -> None:
    """Raise for a 0-sized image or one over the pixel limit."""
    grid_size('image', width, height, limits)


def odometry(position, quaternion, linear, angular,
             limits: InputLimits = DEFAULT_LIMITS) -> np.ndarray:
    """Check one odometry sample's values; return the normalised quaternion."""
    finite('odometry position', position)
    finite('odometry twist', linear, angular)
    q = unit_quaternion('odometry', quaternion, limits.quaternion_tolerance)
    if float(np.abs(np.asarray(position, dtype=np.float64)).max()) > limits.max_position:
        raise InvalidInput('odometry position implausible',
                           f'beyond {limits.max_position:g} m of the origin')
    speed = float(np.linalg.norm(linear))
    if speed > limits.max_speed:
        raise InvalidInput('odometry speed implausible',
                           f'{speed:.3g} m/s > {limits.max_speed:g}')
    rate = float(np.linalg.norm(angular))
    if rate > limits.max_angular_rate:
        raise InvalidInput('odometry angular rate implausible',
                           f'{rate:.3g} rad/s > {limits.max_angular_rate:g}')
    return q


def steering(value: float, limits: InputLimits = DEFAULT_LIMITS) -> float:
    """Return a steering feedback value (Talon units) if finite and within the Talon range."""
    if not math.isfinite(value):
        raise InvalidInput('steering non-finite')
    if abs(value) > limits.talon_limit:
        raise InvalidInput('steering out of the Talon range',
                           f'{value:.3g} beyond +-{limits.talon_limit:g}')
    return float(value)


def point_count(width: int, height: int, limits: InputLimits = DEFAULT_LIMITS) -> None:
    """Raise for a cloud of more than ``max_points`` points (checked before reading it)."""
    if width * height > limits.max_points:
        raise InvalidInput('point cloud too large',
                           f'{width * height} points > max_points {limits.max_points}')


class JumpCheck:
    """Rejects an odometry position further from the last accepted one than physics allows.

    Allowed: ``max_jump + max_speed * dt`` with dt the stamp difference, so after a gap the
    position is accepted again once it is reachable. A relocation that persists (the
    rejected samples reachable from each other for ``relocate_time`` s: an odometry reset, or
    a stray first message that became the reference) is taken as the new reference: the
    call that does so returns True (the node says so), otherwise None.
    """

    def __init__(self, limits: InputLimits = DEFAULT_LIMITS, relocate_time: float = 1.0) -> None:
        self.limits, self.relocate_time = limits, relocate_time
        self.last: Optional[Tuple[float, np.ndarray]] = None
        self._track: Optional[Tuple[float, float, np.ndarray]] = None  # first, last, position

    def _reachable(self, stamp: float, p: np.ndarray, since: float, q: np.ndarray) -> bool:
        limit = self.limits.max_jump + self.limits.max_speed * abs(stamp - since)
        return float(np.linalg.norm(p - q)) <= limit

    def __call__(self, stamp: float, position) -> Optional[bool]:
        """Raise InvalidInput for a jump; remember an accepted sample."""
        p = np.asarray(position, dtype=np.float64)
        if self.last is not None and not self._reachable(stamp, p, *self.last):
            track = self._track
            if track is not None and self._reachable(stamp, p, track[1], track[2]):
                if stamp - track[0] >= self.relocate_time:
                    self.last, self._track = (stamp, p), None
                    return True
                self._track = (track[0], stamp, p)
            else:
                self._track = (stamp, stamp, p)
            dt = abs(stamp - self.last[0])
            jump = float(np.linalg.norm(p - self.last[1]))
            raise InvalidInput('odometry position jump', f'{jump:.3g} m in {dt:.3f} s')
        self.last, self._track = (stamp, p), None
        return None

    def reset(self) -> None:
        """Forget the reference (the odometry's frame changed)."""
        self.last = self._track = None


def stamp(name: str, stamp_s: float, now: float, limits: InputLimits = DEFAULT_LIMITS) -> float:
    """Return the stamp ``stamp_s`` (s) unless it lies too far in the future of ``now``.

    An old stamp is not an error here: the watchdog makes it stale (its age counts, whatever
    its arrival time).
    """
    if not math.isfinite(stamp_s):
        raise InvalidInput(f'{name} stamp non-finite')
    if stamp_s - now > limits.future_tolerance:
        raise InvalidInput(f'{name} stamp in the future',
                           f'{stamp_s - now:.3f} s ahead of the node clock')
    return stamp_s


class ReasonLog:
    """Counts rejected inputs by reason and says when each reason may be logged again.

    One warning per distinct reason per ``period`` seconds (a different fault right after
    another one is still logged); ``counts()`` is what a diagnostics publisher reads.
    Thread-safe (mppi_node uses one from its executor and its solver thread).
    """

    def __init__(self, period: float = 5.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.period, self.clock = period, clock
        self._counts: Dict[str, int] = {}
        self._last: Dict[str, float] = {}
        self._lock = threading.Lock()

    def __call__(self, reason: str) -> bool:
        """Count one occurrence of ``reason``; return True if it should be logged now.

        Digits are masked (``#``): the same reason with other numbers is one reason.
        """
        reason = re.sub(r'\d+', '#', reason)
        now = self.clock()
        with self._lock:
            self._counts[reason] = self._counts.get(reason, 0) + 1
            if now - self._last.get(reason, -math.inf) < self.period:
                return False
            self._last[reason] = now
            return True

    def counts(self) -> Dict[str, int]:
        """Return {reason: occurrences so far} (a copy)."""
        with self._lock:
            return dict(self._counts)

    def total(self) -> int:
        """Return the number of rejected inputs so far."""
        with self._lock:
            return sum(self._counts.values())


def reason_of(exc: BaseException) -> str:
    """Return the throttle key of an exception: its reason, or its type for anything else."""
    if isinstance(exc, InvalidInput):
        return exc.reason
    return type(exc).__name__
