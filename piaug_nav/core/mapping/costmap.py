"""Ground estimate and lethal-height costmap from a height grid (paper IV: costmapping).

Ground: a morphological opening (erosion, then dilation, with a square window) of the per-cell
lowest point. Opening keeps planes and gentle slopes exactly (min then max of a linear
function over the same window gives it back) and removes any bump narrower than the window,
so obstacles up to ``ground_window`` wide disappear from the ground while terrain stays; the
lowest point (not the mean) keeps the ground under tree canopies. Unobserved cells take no
part (+inf in the erosion, -inf in the dilation). Where the terrain rises towards the edge of
the observed cells, the ground there is cut to the last full window: up to slope x
ground_window / 2 too low (0.3 m on a 0.3 rad slope with the default 2 m window).

Overhangs: a point more than ``overhang_height`` above the ground (canopies, branches the
vehicle passes under) is not added to the grid (:func:`below_overhang`, applied per sweep
with the ground estimated from the grid plus that sweep).

Cost of an observed cell from its height above ground h = max z - ground:
``100`` (lethal) when h >= lethal_height, else ``round(traversable_cost * h / lethal_height)``
clipped to [0, traversable_cost]; unobserved cells are -1 (unknown).
"""

import dataclasses
from typing import Optional, Tuple

import numpy as np
from scipy import ndimage

from piaug_nav.core.mapping.gridmap import GridStats, HeightGrid

LETHAL = 100
UNKNOWN = -1


@dataclasses.dataclass(frozen=True)
class CostmapConfig:
    """How heights above ground become costs."""

    lethal_height: float = 0.5  # m above ground: at or above, the cell is lethal
    traversable_cost: int = 20  # cost of a traversable cell just below lethal_height
    ground_window: float = 2.0  # m, side of the opening window (wider than any obstacle)
    overhang_height: float = 2.5  # m above ground; higher points are ignored (0 = keep all)
    min_points: int = 1  # a cell with fewer points is unknown
    # Only points this close (m) to the lidar enter the grid: farther ones carry the
    # odometry's attitude error times their range (0 = no limit).
    max_point_range: float = 0.0

    def __post_init__(self) -> None:
        if self.lethal_height <= 0 or self.ground_window <= 0 or self.min_points < 1:
            raise ValueError('lethal_height and ground_window must be > 0, min_points >= 1')
        if self.overhang_height < 0 or 0 < self.overhang_height <= self.lethal_height:
            raise ValueError('overhang_height must be 0 (off) or above lethal_height')
        if not 0 <= self.traversable_cost < LETHAL:
            raise ValueError(f'traversable_cost must be in [0, {LETHAL})')


def estimate_ground(surface: np.ndarray, size: int) -> np.ndarray:
    """Return the opening of an (H, W) height layer (NaN = unobserved) with a square window.

    NaN stays NaN; an observed cell always gets a finite ground (its own window holds it).
    """
    size = max(1, int(size)) | 1  # odd, centred
    observed = np.isfinite(surface)
    eroded = ndimage.minimum_filter(np.where(observed, surface, np.inf), size=size,
                                    mode='constant', cval=np.inf)
    eroded[~np.isfinite(eroded)] = -np.inf
    ground = ndimage.maximum_filter(eroded, size=size, mode='constant', cval=-np.inf)
    return np.where(observed, ground, np.nan)


def window_cells(window: float, resolution: float) -> int:
    """Return the opening window in cells (odd, at least 1)."""
    return max(1, int(round(window / resolution))) | 1


def below_overhang(grid: HeightGrid, points: np.ndarray, window: float, overhang: float,
                   index: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> np.ndarray:
    """Return the (N,) mask of points at most ``overhang`` above the ground (0 = all).

    The ground is the opening of the grid's lowest points with these points added; points
    outside the grid are kept (the grid ignores them anyway).
    """
    if overhang <= 0:
        return np.ones(len(points), dtype=bool)
    flat, inside = grid.cell_index(points[:, :2]) if index is None else index
    ground = estimate_ground(grid.floor_with(points, (flat, inside)),
                             window_cells(window, grid.resolution))
    height = np.full(len(points), -np.inf)
    height[inside] = points[inside, 2] - ground.ravel()[flat[inside]]
    return ~(height > overhang)


def insert(grid: HeightGrid, points: np.ndarray, colours: Optional[np.ndarray],
           window: float, overhang: float) -> int:
    """Add the points (and colours) that are not overhangs to the grid; return how many."""
    flat, inside = grid.cell_index(points[:, :2])
    keep = below_overhang(grid, points, window, overhang, (flat, inside))
    return grid.update(points[keep], None if colours is None else colours[keep],
                       (flat[keep], inside[keep]))


def height_above_ground(stats: GridStats, config: CostmapConfig) -> np.ndarray:
    """Return (H, W) max height above the estimated ground; NaN where unknown."""
    observed = stats.count >= config.min_points
    ground = estimate_ground(np.where(observed, stats.low, np.nan),
                             window_cells(config.ground_window, stats.resolution))
    return np.where(observed, stats.high - ground, np.nan)


def costs_from_heights(height: np.ndarray, config: CostmapConfig) -> np.ndarray:
    """Return (H, W) int8 costs of heights above ground (NaN = unknown -1)."""
    known = np.isfinite(height)
    h = np.where(known, height, 0.0)
    scaled = np.rint(config.traversable_cost * np.clip(h / config.lethal_height, 0.0, 1.0))
    cost = np.where(h >= config.lethal_height, LETHAL,
                    np.minimum(scaled, config.traversable_cost))
    return np.where(known, cost, UNKNOWN).astype(np.int8)


def compute_costmap(stats: GridStats, config: CostmapConfig = CostmapConfig()) -> np.ndarray:
    """Return the (H, W) int8 costmap of a height grid: -1 unknown, 0..traversable, 100."""
    return costs_from_heights(height_above_ground(stats, config), config)
