"""Local RGB and 4-channel height maps for the network (paper III-B, IV; TartanDrive §4.3).

Registered points are coloured by projecting them into the FPV image taken closest to their
sweep, then accumulated into a fine rolling grid in the odom frame (``gridmap.HeightGrid``,
count / sum / sum of squares / min / max / colour sums per cell). Each local map is the
aggregation of those fine cells into the vehicle-centred window (docs/conventions.md):
yaw-aligned and gravity-aligned, x in [x_min, x_max) forward, y in [y_min, y_max) left,
``height`` rows (y) by ``width`` columns (x), row 0 at y_min, column 0 at x_min. A window cell
takes every fine cell whose centre falls in it, so min, max, mean and std are exact over
their points (count-weighted), up to the fine resolution at the window's cell borders.

Heights are z relative to the vehicle origin's z. Fill policy: a cell with no point is 0 in
every channel (rgb, min, max, mean, std) and ``valid`` = 0; a cell with points but no coloured
point has rgb 0 and valid = 1; one point gives std 0. The network tensor [7, 64, 64] is
``piaug_nav.core.dynamics.observations.maps_to_tensor(rgb, heights, valid)`` (heights are already
relative to the vehicle, so z_offset = 0).
"""

import dataclasses
from typing import NamedTuple, Optional

import numpy as np

from piaug_nav.core.mapping import transforms as tf
from piaug_nav.core.mapping.costmap import insert
from piaug_nav.core.mapping.gridmap import GridConfig, make_grid
from piaug_nav.core.rig import CameraConfig


@dataclasses.dataclass(frozen=True)
class LocalMapConfig:
    """Window of the local maps and the fine accumulation grid behind it."""

    x_min: float = -2.0  # m, vehicle frame, forward
    x_max: float = 10.0
    y_min: float = -6.0  # m, left
    y_max: float = 6.0
    width: int = 64  # columns along x
    height: int = 64  # rows along y
    fine_resolution: float = 0.09375  # m, accumulation cells (half a window cell by default)
    fine_size: float = 32.0  # m, side of the rolling accumulation grid
    # Points higher than this above the ground (opening of the lowest points over
    # ``ground_window``) are left out: canopies and branches. 0 = keep all.
    overhang_height: float = 2.5
    ground_window: float = 2.0
    memory: float = 0.0  # s of history per cell (gridmap.GridConfig.memory); 0 = all

    def __post_init__(self) -> None:
        if self.x_max <= self.x_min or self.y_max <= self.y_min:
            raise ValueError('the window needs x_max > x_min and y_max > y_min')
        if self.width < 1 or self.height < 1:
            raise ValueError('width and height must be >= 1')
        if self.fine_size < 2 * self.reach + 2:
            raise ValueError(f'fine_size must be >= {2 * self.reach + 2:.1f} m to hold the '
                             'window')

    @property
    def reach(self) -> float:
        """Distance (m) from the vehicle origin to the farthest window corner."""
        return float(np.hypot(max(abs(self.x_min), abs(self.x_max)),
                              max(abs(self.y_min), abs(self.y_max))))

    @property
    def resolution(self) -> float:
        """Cell size (m) along x; TartanDrive's window has square cells of 0.1875 m."""
        return (self.x_max - self.x_min) / self.width


class LocalMaps(NamedTuple):
    """One set of local maps (layout of piaug_msgs/LocalMaps)."""

    rgb: np.ndarray  # (H, W, 3) uint8
    heights: np.ndarray  # (4, H, W) float32: min, max, mean, std, m above the vehicle origin
    valid: np.ndarray  # (H, W) uint8, 1 = at least one point
    resolution: float
    origin_pose: np.ndarray  # (4, 4) odom pose of the corner of cell (0, 0), yaw-only rotation
    stamp: float


def colour_points(points_vehicle: np.ndarray, image: np.ndarray,
                  camera: CameraConfig = CameraConfig()) -> np.ndarray:
    """Return (N, 3) float colours of vehicle-frame points seen in an (h, w, 3) RGB image.

    The intrinsics are the camera's at full resolution scaled to the image width; points
    behind the camera or outside the image get NaN. Occlusion is not modelled.
    """
    h, w = image.shape[:2]
    k = camera.intrinsics_at(w / camera.width)
    r_vo = camera.rotation_vehicle_from_optical()
    optical = (np.asarray(points_vehicle, np.float64) - camera.position()) @ r_vo
    colours = np.full((len(optical), 3), np.nan)
    front = optical[:, 2] > 0.1
    uvw = optical[front] @ k.T
    u = np.floor(uvw[:, 0] / uvw[:, 2] + 0.5).astype(np.int64)  # pixel centres at integers
    v = np.floor(uvw[:, 1] / uvw[:, 2] + 0.5).astype(np.int64)
    seen = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    idx = np.flatnonzero(front)[seen]
    colours[idx] = image[v[seen], u[seen], :3]
    return colours


class LocalMapper:
    """Accumulates coloured registered points and cuts the vehicle-centred local maps."""

    def __init__(self, config: LocalMapConfig = LocalMapConfig(),
                 camera: CameraConfig = CameraConfig()) -> None:
        self.config = config
        self.camera = camera
        margin = config.fine_size / 2 - config.reach  # roll before the window leaves the grid
        self.grid = make_grid(GridConfig(size=config.fine_size,
                                         resolution=config.fine_resolution,
                                         recentre_distance=margin / 2, memory=config.memory),
                              colour=True)
        self._window = self._window_cells()

    def update(self, points_odom: np.ndarray, vehicle_pose: np.ndarray,
               image: Optional[np.ndarray] = None, stamp: float = 0.0) -> None:
        """Add one registered sweep (odom frame), coloured with ``image`` when given."""
        if self.config.memory > 0:
            self.grid.tick(stamp)
        self.grid.recentre(vehicle_pose[0, 3], vehicle_pose[1, 3])
        colours = None
        if image is not None:
            colours = colour_points(tf.transform_points(tf.invert(vehicle_pose), points_odom),
                                    image, self.camera)
        insert(self.grid, points_odom, colours, self.config.ground_window,
               self.config.overhang_height)

    def _window_cells(self):
        """Return fine-cell centre offsets (K, 2) covering a circle around the window."""
        f = self.config.fine_resolution
        n = int(np.ceil(self.config.reach / f)) + 1
        offsets = np.arange(-n, n + 1) * f
        return np.stack(np.meshgrid(offsets, offsets), axis=-1).reshape(-1, 2)

    def extract(self, vehicle_pose: np.ndarray, stamp: float = 0.0) -> LocalMaps:
        """Return the local maps around ``vehicle_pose`` (T_odom_vehicle)."""
        c, f = self.config, self.config.fine_resolution
        yaw, origin = tf.yaw_of(vehicle_pose), vehicle_pose[:3, 3]
        # Fine cells near the vehicle, by centre; shifting by the vehicle's cell keeps the
        # offsets on the lattice.
        base = (np.floor(origin[:2] / f) + 0.5) * f
        centres = base + self._window
        rot = tf.rot_z(yaw)[:2, :2]
        local = (centres - origin[:2]) @ rot  # odom -> yaw-aligned vehicle frame
        col = np.floor((local[:, 0] - c.x_min) / c.resolution).astype(np.int64)
        row = np.floor((local[:, 1] - c.y_min) / ((c.y_max - c.y_min) / c.height))
        row = row.astype(np.int64)
        flat, inside = self.grid.cell_index(centres)
        keep = inside & (col >= 0) & (col < c.width) & (row >= 0) & (row < c.height)
        return self._aggregate(flat[keep], row[keep] * c.width + col[keep], origin, yaw, stamp)

    def _aggregate(self, fine: np.ndarray, cell: np.ndarray, origin: np.ndarray, yaw: float,
                   stamp: float) -> LocalMaps:
        c, raw = self.config, self.grid.raw()
        n = c.width * c.height
        count = np.bincount(cell, weights=raw['count'][fine], minlength=n)
        total = np.bincount(cell, weights=raw['sum'][fine], minlength=n)
        sumsq = np.bincount(cell, weights=raw['sumsq'][fine], minlength=n)
        lo, hi = np.full(n, np.inf), np.full(n, -np.inf)
        np.minimum.at(lo, cell, raw['min'][fine])
        np.maximum.at(hi, cell, raw['max'][fine])
        rgb_n = np.bincount(cell, weights=raw['rgb_count'][fine], minlength=n)
        rgb = np.stack([np.bincount(cell, weights=raw['rgb'][fine, k], minlength=n)
                        for k in range(3)], axis=-1)
        valid = count > 0
        safe = np.where(valid, count, 1.0)
        mean = total / safe
        std = np.sqrt(np.maximum(sumsq / safe - mean * mean, 0.0))
        z0 = origin[2]
        heights = np.where(valid, np.stack([lo - z0, hi - z0, mean - z0, std]), 0.0)
        rgb = np.where(rgb_n[:, None] > 0, rgb / np.maximum(rgb_n, 1.0)[:, None], 0.0)
        corner = tf.make_pose(tf.rot_z(yaw), origin)
        corner[:3, 3] = corner[:3, :3] @ [c.x_min, c.y_min, 0.0] + origin
        rgb8 = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
        return LocalMaps(rgb8.reshape(c.height, c.width, 3),
                         heights.astype(np.float32).reshape(4, c.height, c.width),
                         valid.astype(np.uint8).reshape(c.height, c.width),
                         c.resolution, corner, stamp)
