"""Mission progress: which waypoint is pursued, switched inside its goal radius."""

import math

import numpy as np

from piaug_nav.core.waypoints import Waypoints


class Mission:
    """Track progress through a list of waypoints (the vehicle's actual position)."""

    def __init__(self, waypoints: Waypoints, goal_radius: float = 0.0) -> None:
        """Start at the first waypoint; ``goal_radius`` > 0 overrides the file's radii."""
        self.positions = np.asarray(waypoints.positions, dtype=float)[:, :2]
        self.radius = (np.full(len(self.positions), goal_radius) if goal_radius > 0
                       else np.asarray(waypoints.radius, dtype=float))
        self.frame_id = waypoints.frame_id
        self.index = 0

    @property
    def done(self) -> bool:
        """True once the last waypoint was reached."""
        return self.index >= len(self.positions)

    def distance(self, xy: np.ndarray) -> float:
        """Distance from ``xy`` to the pursued waypoint (0 when done)."""
        if self.done:
            return 0.0
        return float(np.linalg.norm(self.positions[self.index] - np.asarray(xy)[:2]))

    def update(self, xy: np.ndarray) -> int:
        """Advance past every waypoint whose goal circle contains ``xy``; return the index."""
        while not self.done and self.distance(xy) < self.radius[self.index]:
            self.index += 1
        return self.index

    def same_course(self, other: 'Mission') -> bool:
        """Tell whether ``other`` has the same waypoints, radii and frame (progress aside)."""
        return (self.frame_id == other.frame_id and self.positions.shape == other.positions.shape
                and np.array_equal(self.positions, other.positions)
                and np.array_equal(self.radius, other.radius))

    def upcoming(self, count: int):
        """Return positions (M, 2) and radii (M,) of the next ``count`` waypoints (M >= 1)."""
        end = min(len(self.positions), self.index + count)
        start = min(self.index, len(self.positions) - 1)
        return self.positions[start:max(end, start + 1)], self.radius[start:max(end, start + 1)]


class MissWatch:
    """The missed-goal watchdog (``config.MissConfig``) over (pursued goal, distance) steps.

    Pure bookkeeping, so that a recorded run's statuses (waypoint index and distance per
    tick) can be replayed through it (``tools/figure8_miss_replay.py``).
    """

    def __init__(self, cfg, limit: float) -> None:
        """``cfg``: a MissConfig; ``limit``: the speed critic's configured limit (m/s)."""
        self.cfg, self.limit = cfg, limit
        self.misses = 0  # in all, since the watch started
        self.reset(-1)

    def reset(self, index: int) -> None:
        """Watch goal ``index`` afresh: no approach yet, the configured speeds."""
        self.index, self.closest, self.last = index, math.inf, math.inf
        self.approaching = False  # a closest approach is tracked from the first step closer
        self.goal_misses, self.speed_limit = 0, math.inf

    def update(self, index: int, distance: float) -> bool:
        """Take one step's pursued goal and distance to it; return True for a new miss.

        With ``factor`` < 1 a miss lowers ``speed_limit`` (inf = the configured speeds) until
        the goal changes.
        """
        cfg = self.cfg
        if index != self.index:  # a goal reached (or a new mission): speeds restored
            self.reset(index)
        last, self.last = self.last, distance
        if not self.approaching:  # driving away (a goal behind, or after a miss) is no miss
            self.approaching, self.closest = distance < last < math.inf, distance
            return False
        if distance < self.closest:
            self.closest = distance
            return False
        if not (self.closest < cfg.near and distance > self.closest + cfg.margin):
            return False
        self.goal_misses += 1
        self.misses += 1
        if cfg.factor < 1:  # slow down (MissConfig: off by default)
            self.speed_limit = max(cfg.min_speed,
                                   min(self.limit, self.speed_limit) * cfg.factor)
        self.approaching = False  # the next miss needs the next approach
        return True
