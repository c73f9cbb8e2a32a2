"""A rolling height grid: registered points binned into per-cell height statistics.

The grid is axis-aligned in the odom frame with cell edges on multiples of the resolution, so
a cell keeps its identity when the grid rolls with the vehicle (cells that leave are dropped,
cells that enter start empty). Row i <-> y, column j <-> x, as in nav_msgs/OccupancyGrid.
Per cell it keeps the count, sum and sum of squares of z, min and max z, and optionally the
sum of the colours of coloured points; all updates are vectorised (np.bincount,
np.minimum.at), no loop over points.
"""

import dataclasses
from typing import NamedTuple, Optional, Tuple

import numpy as np


@dataclasses.dataclass(frozen=True)
class GridConfig:
    """Size of the rolling grid around the vehicle."""

    size: float = 60.0  # m, side of the square grid
    resolution: float = 0.25  # m
    # Roll the grid when the vehicle is this far (m) from its centre; 0 = size / 10.
    recentre_distance: float = 0.0
    # s of history a cell keeps: between memory and 2 x memory (two grids, the older one is
    # read, the newer one replaces it every ``memory`` s), so slow odometry drift does not
    # pile up in the cells; 0 = keep everything while the cell is in the grid.
    memory: float = 0.0

    def __post_init__(self) -> None:
        if not 0 < self.resolution < self.size:
            raise ValueError('need 0 < resolution < size')

    @property
    def cells(self) -> int:
        """Number of cells along each side."""
        return int(round(self.size / self.resolution))


class GridStats(NamedTuple):
    """Per-cell statistics (H, W); NaN where a cell holds no point."""

    count: np.ndarray  # (H, W) int64
    low: np.ndarray  # min z
    high: np.ndarray  # max z
    mean: np.ndarray
    std: np.ndarray
    origin: np.ndarray  # (2,) x, y of the corner of cell (0, 0) in the odom frame
    resolution: float


class HeightGrid:
    """Accumulates registered points (odom frame) into a rolling grid of height statistics."""

    def __init__(self, config: GridConfig = GridConfig(), colour: bool = False) -> None:
        self.config = config
        self.resolution = config.resolution
        self.shape = (config.cells, config.cells)  # (rows = y, cols = x)
        self.corner = np.zeros(2, dtype=np.int64)  # lattice index (ix, iy) of cell (0, 0)
        self._colour = colour
        self._layers = self._empty()
        self._placed = False

    def _empty(self) -> dict:
        n = self.shape[0] * self.shape[1]
        layers = {'count': np.zeros(n), 'sum': np.zeros(n), 'sumsq': np.zeros(n),
                  'min': np.full(n, np.inf), 'max': np.full(n, -np.inf)}
        if self._colour:
            layers['rgb'] = np.zeros((n, 3))
            layers['rgb_count'] = np.zeros(n)
        return layers

    @property
    def origin(self) -> np.ndarray:
        """Return x, y of the corner of cell (0, 0) in the odom frame."""
        return self.corner * self.resolution

    def recentre(self, x: float, y: float) -> bool:
        """Roll the grid so that (x, y) is near its centre; return whether it moved."""
        half = np.array(self.shape[::-1]) // 2
        wanted = np.floor(np.array([x, y]) / self.resolution).astype(np.int64) - half
        limit = (self.config.recentre_distance or self.config.size / 10.0) / self.resolution
        if self._placed and np.abs(wanted - self.corner).max() <= limit:
            return False
        shift, self.corner, self._placed = wanted - self.corner, wanted, True
        self._layers = {k: _shifted(v, self.shape, shift, self._fill(k))
                        for k, v in self._layers.items()}
        return True

    @staticmethod
    def _fill(name: str) -> float:
        return {'min': np.inf, 'max': -np.inf}.get(name, 0.0)

    def cell_index(self, xy: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return (flat cell index, inside mask) of (N, 2) odom-frame positions.

        A non-finite or huge position is outside: cast to an integer it would be whatever the
        platform makes of it (x86: INT64_MIN; a NaN is 0 on ARM, a cell of the grid).
        """
        cells = np.floor(np.asarray(xy[:, :2], dtype=np.float64) / self.resolution)
        usable = (np.abs(cells) < 2.0 ** 52).all(axis=1)  # False for NaN and inf too
        cells = np.where(usable[:, None], cells, 0.0).astype(np.int64)
        ix, iy = cells[:, 0] - self.corner[0], cells[:, 1] - self.corner[1]
        inside = usable & (ix >= 0) & (iy >= 0) & (ix < self.shape[1]) & (iy < self.shape[0])
        return iy * self.shape[1] + ix, inside

    def update(self, points: np.ndarray, colours: Optional[np.ndarray] = None,
               index: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> int:
        """Add (N, 3) odom-frame points and optional (N, 3) colours (NaN = none).

        :param index: the points' ``cell_index`` when the caller has it already
        :return: the number of points that fell inside the grid
        """
        flat, inside = self.cell_index(points[:, :2]) if index is None else index
        flat, z = flat[inside], np.asarray(points[inside, 2], dtype=np.float64)
        n, layers = self.shape[0] * self.shape[1], self._layers
        layers['count'] += np.bincount(flat, minlength=n)
        layers['sum'] += np.bincount(flat, weights=z, minlength=n)
        layers['sumsq'] += np.bincount(flat, weights=z * z, minlength=n)
        np.minimum.at(layers['min'], flat, z)
        np.maximum.at(layers['max'], flat, z)
        if self._colour and colours is not None:
            c = colours[inside]
            ok = np.isfinite(c).all(axis=1)
            layers['rgb_count'] += np.bincount(flat[ok], minlength=n)
            for k in range(3):
                layers['rgb'][:, k] += np.bincount(flat[ok], weights=c[ok, k], minlength=n)
        return len(flat)

    def floor_with(self, points: np.ndarray,
                   index: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> np.ndarray:
        """Return the (H, W) min z the grid would hold with ``points`` added (NaN = empty)."""
        flat, inside = self.cell_index(points[:, :2]) if index is None else index
        low = self._layers['min'].copy()
        np.minimum.at(low, flat[inside], np.asarray(points[inside, 2], dtype=np.float64))
        low[~np.isfinite(low)] = np.nan
        return low.reshape(self.shape)

    def stats(self) -> GridStats:
        """Return the per-cell statistics as (H, W) arrays."""
        h, w = self.shape
        layers = self._layers
        count = layers['count']
        with np.errstate(invalid='ignore', divide='ignore'):
            mean = layers['sum'] / count
            var = np.maximum(layers['sumsq'] / count - mean * mean, 0.0)
        empty = count == 0
        lo, hi = layers['min'].copy(), layers['max'].copy()
        lo[empty] = hi[empty] = np.nan
        return GridStats(count.astype(np.int64).reshape(h, w), lo.reshape(h, w),
                         hi.reshape(h, w), mean.reshape(h, w), np.sqrt(var).reshape(h, w),
                         self.origin.astype(float), self.resolution)

    def raw(self) -> dict:
        """Return the raw flat accumulators (count, sum, sumsq, min, max[, rgb, rgb_count])."""
        return self._layers


class WindowedGrid:
    """Two :class:`HeightGrid` in turn: statistics over the last memory..2 memory seconds.

    Same interface as HeightGrid (``recentre``, ``update``, ``stats``, ``floor_with``,
    ``cell_index``, ``raw``); every point goes into both, reads come from the older one.
    """

    def __init__(self, config: GridConfig, colour: bool = False) -> None:
        self.config, self._colour = config, colour
        self.resolution, self.shape = config.resolution, (config.cells, config.cells)
        self.older, self.newer = HeightGrid(config, colour), HeightGrid(config, colour)
        self._since: Optional[float] = None

    @property
    def origin(self) -> np.ndarray:
        return self.older.origin

    def tick(self, stamp: float) -> None:
        """Start a fresh newer grid when it has ``memory`` s of history."""
        if self._since is None:
            self._since = stamp
        elif stamp - self._since >= self.config.memory:
            fresh = HeightGrid(self.config, self._colour)
            fresh.corner, fresh._placed = self.newer.corner.copy(), True
            self.older, self.newer, self._since = self.newer, fresh, stamp

    def recentre(self, x: float, y: float) -> bool:
        moved = self.older.recentre(x, y)
        self.newer.recentre(x, y)
        return moved

    def update(self, points: np.ndarray, colours: Optional[np.ndarray] = None,
               index: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> int:
        self.newer.update(points, colours, index)
        return self.older.update(points, colours, index)

    def stats(self) -> GridStats:
        return self.older.stats()

    def floor_with(self, points: np.ndarray,
                   index: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> np.ndarray:
        return self.older.floor_with(points, index)

    def cell_index(self, xy: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        return self.older.cell_index(xy)

    def raw(self) -> dict:
        return self.older.raw()


def make_grid(config: GridConfig, colour: bool = False):
    """Return a :class:`WindowedGrid` when ``config.memory`` > 0, else a :class:`HeightGrid`."""
    return WindowedGrid(config, colour) if config.memory > 0 else HeightGrid(config, colour)


def _shifted(layer: np.ndarray, shape: Tuple[int, int], shift: np.ndarray,
             fill: float) -> np.ndarray:
    """Return a flat (H*W[, C]) layer moved by ``shift`` = (dx, dy) cells, new cells filled."""
    h, w = shape
    grid = layer.reshape((h, w) + layer.shape[1:])
    out = np.full_like(grid, fill)
    dx, dy = int(shift[0]), int(shift[1])
    if abs(dx) < w and abs(dy) < h:
        # new[i, j] = old[i + dy, j + dx]
        out[max(0, -dy):h - max(0, dy), max(0, -dx):w - max(0, dx)] = \
            grid[max(0, dy):h - max(0, -dy), max(0, dx):w - max(0, -dx)]
    return out.reshape(layer.shape)
