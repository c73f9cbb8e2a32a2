"""Figure-8 metrics (paper V-D, Table III) from the simulator's ground truth.

A run is a **success** when the vehicle's true position entered every goal circle in order
(Start, Goal 1 .. Goal N, Finish) within the time limit, without a collision. The **mean
speed** excludes the acceleration phase (start to Goal 1) and the deceleration phase (the
last goal to Finish): it is the time average of the true forward speed between entering
Goal 1 and entering the last goal before Finish. The **deviation** is the distance from the
course line (the two circles) up to entering Finish, and says whether the vehicle left the
course. A **stand-still** is the true speed below 0.2 m/s for more than 3 s with goals left
(the controller's stall watchdog, ``control.config.StallConfig``, measured on the truth).
"""

import math
from typing import List, NamedTuple, Sequence

import numpy as np

from piaug_nav.core.control.config import StallConfig

STILL_SPEED, STILL_TIME = StallConfig.speed, StallConfig.time


class RunMetrics(NamedTuple):
    """What one run achieved; times in seconds from the start of the run."""

    success: bool
    reason: str  # why it failed ('' on success)
    goals_reached: int  # waypoints entered in order, Start included
    goals_total: int
    goal_times: List[float]  # NaN for waypoints not reached
    mean_speed: float  # m/s, Goal 1 -> last goal (NaN if not both reached)
    lap_time: float  # s, Goal 1 -> last goal
    max_speed: float  # m/s, whole run
    max_deviation: float  # m from the course line
    collision: bool
    sim_time: float  # s simulated
    # stand-stills with goals left (true speed < STILL_SPEED for > STILL_TIME s before Finish)
    stand_stills: int = 0
    ends_still: bool = False  # the run ended in one (goals left, standing still)


def goal_times(t: np.ndarray, xy: np.ndarray, waypoints: np.ndarray,
               radius: np.ndarray) -> List[float]:
    """Return the first time each waypoint's circle is entered, each after the previous one."""
    times, start = [], 0
    for p, r in zip(waypoints[:, :2], radius):
        inside = np.flatnonzero(np.linalg.norm(xy[start:] - p, axis=1) < r)
        if len(inside) == 0:
            return times + [math.nan] * (len(waypoints) - len(times))
        start += int(inside[0])
        times.append(float(t[start]))
    return times


def mean_speed_between(t: np.ndarray, speed: np.ndarray, t0: float, t1: float) -> float:
    """Return the time average of ``speed`` over [t0, t1] (NaN if the window is empty)."""
    if not (math.isfinite(t0) and math.isfinite(t1)) or t1 <= t0:
        return math.nan
    window = (t >= t0) & (t <= t1)
    if window.sum() < 2:
        return math.nan
    tw, sw = t[window], speed[window]
    area = float(((sw[1:] + sw[:-1]) * np.diff(tw)).sum() / 2.0)  # trapezoidal rule
    return area / float(tw[-1] - tw[0])


def stand_stills(t: np.ndarray, speed: np.ndarray, until: float,
                 slow: float = STILL_SPEED, longer: float = STILL_TIME):
    """Return (count, ends_still) of the spells of ``speed < slow`` longer than ``longer`` s.

    Only times before ``until`` count (goals left); a spell that runs to the end of the data
    (or to ``until``) is ``ends_still`` when it is longer than ``longer``.
    """
    keep = t < until
    t, still = t[keep], speed[keep] < slow
    if not len(t):
        return 0, False
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(np.int8), [0]])))
    starts, ends = edges[::2], edges[1::2] - 1  # inclusive index ranges of the spells
    lengths = t[ends] - t[starts]
    count = int((lengths > longer).sum())
    ends_still = bool(len(ends) and ends[-1] == len(t) - 1 and lengths[-1] > longer)
    return count, ends_still


def course_distance(xy: np.ndarray, course: np.ndarray) -> np.ndarray:
    """Return the distance (N,) of points (N, 2) to a closed polyline course (M, 2)."""
    a, b = course, np.roll(course, -1, axis=0)
    ab = b - a
    out = np.full(len(xy), np.inf)
    for i in range(0, len(xy), 2000):  # bounded memory: 2000 x M segments at a time
        p = xy[i:i + 2000, None, :] - a[None]
        s = np.clip((p * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
        out[i:i + 2000] = np.linalg.norm(p - s[..., None] * ab, axis=-1).min(axis=1)
    return out


def run_metrics(truth: dict, waypoints: np.ndarray, radius: Sequence[float],
                course: np.ndarray, time_limit: float) -> RunMetrics:
    """Return the metrics of one run from its ground truth (``Simulator.truth()`` fields)."""
    t, xy = truth['t'], np.column_stack([truth['x'], truth['y']])
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (len(waypoints),))
    times = goal_times(t, xy, np.asarray(waypoints), radius)
    reached = int(np.isfinite(times).sum())
    collision = bool(np.asarray(truth['collision']).any())
    # On the course until Finish is entered; the coasting after it is not part of the course.
    until = times[-1] if reached == len(waypoints) else math.inf
    driven = xy[t <= until]
    deviation = float(course_distance(driven, course).max()) if len(driven) else math.nan
    last_goal = len(waypoints) - 2  # the goal before Finish
    t1 = times[1] if len(times) > 1 else math.nan
    t2 = times[last_goal] if last_goal >= 1 else math.nan
    reasons = []
    if reached < len(waypoints):
        reasons.append(f'waypoint {reached} of {len(waypoints)} not reached')
    elif times[-1] > time_limit:
        reasons.append(f'finished after the {time_limit:g} s limit')
    if collision:
        reasons.append('collision')
    speed = np.abs(truth['vx'])
    still, ends_still = stand_stills(t, np.hypot(truth['vx'], truth.get('vy', 0.0 * t)),
                                     until)
    return RunMetrics(
        success=not reasons, reason='; '.join(reasons), goals_reached=reached,
        goals_total=len(waypoints), goal_times=times,
        mean_speed=mean_speed_between(t, speed, t1, t2),
        lap_time=(t2 - t1) if math.isfinite(t1) and math.isfinite(t2) else math.nan,
        max_speed=float(speed.max(initial=0.0)), max_deviation=deviation,
        collision=collision, sim_time=float(t[-1]) if len(t) else 0.0,
        stand_stills=still, ends_still=ends_still)
