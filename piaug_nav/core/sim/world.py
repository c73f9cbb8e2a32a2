"""The simulated world and its ground truth: terrain height, surfaces, obstacles.

Heights live on a square grid of nodes (row i <-> y, column j <-> x, node (0, 0) at the
south-west corner ``origin``) and are bilinearly interpolated; surfaces and colours are
nearest-node. Obstacles are trees (vertical trunk cylinder plus a spherical canopy) and rocks
(spheres sunk into the ground by 30 % of their radius). The same seed and ``WorldConfig``
always give the same world, so ``World.from_metadata`` rebuilds it from a run's metadata.
"""

import dataclasses
import pathlib
from typing import NamedTuple, Union

import numpy as np

from piaug_nav.core.sim import terrain
from piaug_nav.core.sim.config import SimConfig, SURFACES, WorldConfig

TREE, ROCK = 1, 2
ROCK_SINK = 0.3  # rock centres lie this fraction of the radius below the ground


class GridSpec(NamedTuple):
    """A raster in the odom frame: cell (row i, col j) has centre origin + ((j, i) + 0.5) res."""

    origin_x: float
    origin_y: float
    resolution: float
    width: int
    height: int

    def centres(self) -> np.ndarray:
        """Return the (height, width, 2) cell centres."""
        xs = self.origin_x + (np.arange(self.width) + 0.5) * self.resolution
        ys = self.origin_y + (np.arange(self.height) + 0.5) * self.resolution
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx, gy], axis=-1)


class Obstacles(NamedTuple):
    """Obstacles as arrays (N,): kind (TREE | ROCK), centre x, y, ground z at the centre.

    For trees ``radius`` is the trunk radius, ``height`` the trunk height above the ground and
    ``canopy`` the canopy sphere radius (centre at the trunk top); for rocks ``radius`` is the
    sphere radius, ``height`` its top above the ground and ``canopy`` 0.
    """

    kind: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    radius: np.ndarray
    height: np.ndarray
    canopy: np.ndarray

    @property
    def footprint(self) -> np.ndarray:
        """Return the radius (N,) of each obstacle's footprint on the ground."""
        rock = self.radius * np.sqrt(1.0 - ROCK_SINK ** 2)
        return np.where(self.kind == ROCK, rock, self.radius)

    def __len__(self) -> int:
        return len(self.kind)


@dataclasses.dataclass(frozen=True)
class World:
    """Terrain grid (heights, slopes, surfaces, colours) plus obstacles; see module doc."""

    config: WorldConfig
    seed: int
    origin: np.ndarray  # (2,) x, y of node (0, 0)
    heights: np.ndarray  # (n, n) float32, m
    grad: np.ndarray  # (2, n, n) float32: dh/dx, dh/dy
    surface: np.ndarray  # (n, n) uint8, index into SURFACES
    colors: np.ndarray  # (n, n, 3) uint8 albedo
    obstacles: Obstacles

    def __post_init__(self) -> None:
        object.__setattr__(self, '_origin_x', float(self.origin[0]))
        object.__setattr__(self, '_origin_y', float(self.origin[1]))

    @classmethod
    def generate(cls, config: WorldConfig = WorldConfig(), seed: int = 0) -> 'World':
        """Build the world of ``config`` and ``seed`` (deterministic)."""
        rng = np.random.default_rng(np.random.SeedSequence([seed, 7001]))
        n = int(round(config.size / config.resolution)) + 1
        origin = np.array([-0.5, -0.5]) * (n - 1) * config.resolution
        heights = terrain.heights(rng, n, config, origin)
        grad = np.stack(np.gradient(heights, config.resolution)[::-1]).astype(np.float32)
        surface = terrain.surfaces(rng, n, config, heights)
        colors = terrain.colors(rng, config, surface)
        world = cls(config, seed, origin, heights, grad, surface, colors, _empty_obstacles())
        obstacles = terrain.obstacles(rng, config, origin, n, world.height_at)
        return dataclasses.replace(world, obstacles=Obstacles(*obstacles))

    @classmethod
    def flat(cls, config: WorldConfig = WorldConfig(size=100.0), height: float = 0.0,
             surface: int = 1, seed: int = 0) -> 'World':
        """Return a flat world at ``height`` of one surface and no obstacles (experiments)."""
        n = int(round(config.size / config.resolution)) + 1
        origin = np.array([-0.5, -0.5]) * (n - 1) * config.resolution
        heights = np.full((n, n), height, dtype=np.float32)
        ids = np.full((n, n), surface, dtype=np.uint8)
        rng = np.random.default_rng(np.random.SeedSequence([seed, 7002]))
        return cls(config, seed, origin, heights, np.zeros((2, n, n), np.float32), ids,
                   terrain.colors(rng, config, ids), _empty_obstacles())

    def with_obstacles(self, kind: np.ndarray, xy: np.ndarray, radius: np.ndarray,
                       height: np.ndarray, canopy: np.ndarray) -> 'World':
        """Return this world with the given obstacles (ground z from the terrain)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        arrays = Obstacles(np.asarray(kind, np.int8), xy[:, 0], xy[:, 1], self.height_at(xy),
                           *(np.asarray(a, float).reshape(-1) for a in (radius, height, canopy)))
        return dataclasses.replace(self, obstacles=arrays)

    @classmethod
    def from_config(cls, config: SimConfig) -> 'World':
        """Build the world a simulator with ``config`` drives in."""
        return cls.generate(config.world, config.world_seed)

    @classmethod
    def from_metadata(cls, path: Union[str, pathlib.Path]) -> 'World':
        """Rebuild the world of a run from its metadata YAML (``piaug simulate`` writes it)."""
        from piaug_nav.core.sim.metadata import load_sim_config
        return cls.from_config(load_sim_config(path))

    # ------------------------------------------------------------ point queries
    @property
    def extent(self) -> np.ndarray:
        """Return [x_min, y_min, x_max, y_max] of the terrain grid."""
        span = (self.heights.shape[0] - 1) * self.config.resolution
        return np.array([*self.origin, *(self.origin + span)])

    def _cells(self, xy: np.ndarray):
        xy = np.asarray(xy, dtype=np.float64)
        n = self.heights.shape[0]
        u = np.clip((xy[..., 0] - self.origin[0]) / self.config.resolution, 0, n - 1.000001)
        v = np.clip((xy[..., 1] - self.origin[1]) / self.config.resolution, 0, n - 1.000001)
        j, i = u.astype(np.intp), v.astype(np.intp)
        return i, j, u - j, v - i

    def bilinear(self, grid: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Interpolate an (n, n) node grid of this world at ``xy`` (..., 2)."""
        xy = np.asarray(xy, dtype=np.float64)
        return self.interpolate(grid, xy[..., 0], xy[..., 1])

    def _corners(self, grid: np.ndarray, x: np.ndarray, y: np.ndarray):
        n = grid.shape[1]
        inv = 1.0 / self.config.resolution
        u = np.clip(np.asarray((x - self._origin_x) * inv), 0.0, n - 1.001)
        v = np.clip(np.asarray((y - self._origin_y) * inv), 0.0, n - 1.001)
        j, i = u.astype(np.intp), v.astype(np.intp)
        u -= j
        v -= i
        idx = i * n + j
        flat = grid.reshape(-1)
        return (u, v, flat.take(idx), flat.take(idx + 1), flat.take(idx + n),
                flat.take(idx + (n + 1)))

    def interpolate(self, grid: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinearly interpolate a node grid at coordinates ``x``, ``y`` (same shapes)."""
        u, v, h00, h01, h10, h11 = self._corners(grid, x, y)
        top = h00 + u * (h01 - h00)
        return top + v * (h10 + u * (h11 - h10) - top)

    def height_and_gradient(self, x: np.ndarray, y: np.ndarray):
        """Return the interpolated height and its exact gradient (dh/dx, dh/dy) at x, y."""
        u, v, h00, h01, h10, h11 = self._corners(self.heights, x, y)
        top = h00 + u * (h01 - h00)
        bottom = h10 + u * (h11 - h10)
        inv = 1.0 / self.config.resolution
        gx = ((h01 - h00) + v * (h11 - h10 - h01 + h00)) * inv
        return top + v * (bottom - top), gx, (bottom - top) * inv

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Return the terrain height (...,) at points ``xy`` (..., 2); clamped at the edge."""
        return self.bilinear(self.heights, xy)

    def _nearest(self, xy: np.ndarray):
        i, j, fu, fv = self._cells(xy)
        return i + (fv >= 0.5), j + (fu >= 0.5)

    def surface_at(self, xy: np.ndarray) -> np.ndarray:
        """Return the surface id (...,) at ``xy``: an index into ``SURFACES``."""
        return self.surface[self._nearest(xy)]

    def friction_at(self, xy: np.ndarray) -> np.ndarray:
        """Return the tyre-ground friction coefficient (...,) at ``xy``."""
        return np.asarray(self.config.friction)[self.surface_at(xy)]

    def color_at(self, xy: np.ndarray) -> np.ndarray:
        """Return the ground albedo colour (..., 3) uint8 at ``xy``."""
        return self.colors[self._nearest(xy)]

    def scalar_contact(self, x: float, y: float):
        """Return (height, surface id) at one point, fast for the dynamics' inner loop."""
        res, h = self.config.resolution, self.heights
        last = h.shape[0] - 1.000001
        u = min(max((x - self._origin_x) / res, 0.0), last)
        v = min(max((y - self._origin_y) / res, 0.0), last)
        j, i = int(u), int(v)
        fu, fv = u - j, v - i
        z = ((h.item(i, j) * (1 - fu) + h.item(i, j + 1) * fu) * (1 - fv)
             + (h.item(i + 1, j) * (1 - fu) + h.item(i + 1, j + 1) * fu) * fv)
        return z, self.surface.item(i + (fv >= 0.5), j + (fu >= 0.5))

    # ------------------------------------------------------------ obstacle queries
    def obstacle_distance(self, xy: np.ndarray) -> np.ndarray:
        """Return the distance (...,) from ``xy`` to the nearest obstacle footprint (<0 inside)."""
        xy = np.asarray(xy, dtype=np.float64)
        if len(self.obstacles) == 0:
            return np.full(xy.shape[:-1], np.inf)
        ob = self.obstacles
        flat = xy.reshape(-1, 2)
        out = np.full(len(flat), np.inf)
        for start in range(0, len(flat), 4096):
            p = flat[start:start + 4096, None, :]
            d = np.hypot(p[..., 0] - ob.x, p[..., 1] - ob.y) - ob.footprint
            out[start:start + 4096] = d.min(axis=1)
        return out.reshape(xy.shape[:-1])

    def obstacle_mask(self, spec: GridSpec, inflate: float = 0.0) -> np.ndarray:
        """Return (height, width) bool: True where a cell centre is inside an obstacle footprint.

        :param inflate: grow every footprint by this many metres (e.g. the vehicle's half width)
        """
        return self.obstacle_distance(spec.centres()) <= inflate

    def height_grid(self, spec: GridSpec, include_obstacles: bool = False) -> np.ndarray:
        """Return (height, width) terrain heights at the cell centres.

        With ``include_obstacles`` a cell inside a footprint holds the obstacle's top instead
        (trunk top for trees, rock top for rocks): the surface a height map should see.
        """
        centres = spec.centres()
        z = self.height_at(centres)
        if include_obstacles and len(self.obstacles):
            ob = self.obstacles
            for k in range(len(ob)):
                inside = np.hypot(centres[..., 0] - ob.x[k], centres[..., 1] - ob.y[k])
                inside = inside <= ob.footprint[k]
                z = np.where(inside, np.maximum(z, ob.z[k] + ob.height[k]), z)
        return z


def _empty_obstacles() -> Obstacles:
    return Obstacles(*(np.zeros(0) for _ in range(7)))


__all__ = ['World', 'GridSpec', 'Obstacles', 'TREE', 'ROCK', 'SURFACES']
