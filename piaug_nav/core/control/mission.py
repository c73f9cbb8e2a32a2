"""Mission progress: which waypoint is pursued, switched inside its goal radius."""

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
