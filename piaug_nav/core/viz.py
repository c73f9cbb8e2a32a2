"""What the viewers show, as arrays (no ROS): rollout colours, goal circles, height grids.

``piaug_nav.ros.markers`` turns these into visualization_msgs/MarkerArray (mppi_node) and
nav_msgs/OccupancyGrid (map_node); ``piaug_nav.core.recording`` plots a recorded run with them.
"""

import dataclasses
from typing import Tuple

import numpy as np

LAYERS = ('min', 'max', 'mean', 'std')  # piaug_msgs/LocalMaps height layers, in order


@dataclasses.dataclass(frozen=True)
class VizConfig:
    """What the viewer topics hold (not ROS parameters: they change no behaviour)."""

    rollouts: int = 20  # lowest-cost sampled rollouts on mppi/markers
    line_width: float = 0.1  # m
    circle_points: int = 32  # segments of a goal circle
    height_range: Tuple[float, float] = (-2.0, 2.0)  # m above the vehicle origin -> 0..100
    std_range: Tuple[float, float] = (0.0, 1.0)  # m of height spread -> 0..100


def cost_colours(costs: np.ndarray) -> np.ndarray:
    """Return (n, 4) RGBA in [0, 1]: the lowest cost green, the highest red, linear between.

    Non-finite costs are grey; equal costs are all green. Alpha is 0.8.
    """
    costs = np.asarray(costs, dtype=np.float64).reshape(-1)
    out = np.tile([0.5, 0.5, 0.5, 0.8], (len(costs), 1))
    finite = np.isfinite(costs)
    if finite.any():
        lo, hi = costs[finite].min(), costs[finite].max()
        s = (costs[finite] - lo) / (hi - lo) if hi > lo else np.zeros(finite.sum())
        out[finite, 0], out[finite, 1], out[finite, 2] = s, 1.0 - s, 0.0
    return out


def circle(centre, radius: float, points: int = 32) -> np.ndarray:
    """Return xy (points + 1, 2) of a closed circle; the first point is repeated at the end."""
    a = np.linspace(0.0, 2.0 * np.pi, points + 1)
    a[-1] = 0.0
    return np.column_stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)])


def height_cells(layer: np.ndarray, valid: np.ndarray, value_range: Tuple[float, float]):
    """Return int8 occupancy cells of a height layer: range mapped to 0..100, -1 unobserved."""
    lo, hi = value_range
    scaled = np.clip((np.asarray(layer, np.float64) - lo) / (hi - lo), 0.0, 1.0) * 100.0
    cells = np.rint(np.nan_to_num(scaled, nan=0.0)).astype(np.int8)
    cells[(np.asarray(valid) == 0) | ~np.isfinite(layer)] = -1
    return cells
