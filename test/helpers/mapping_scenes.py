"""Small synthetic lidar scenes with exact ground truth, for the mapping tests.

A scene is a ground plane ``z = slope_x * x + slope_y * y + ground_z`` plus axis-aligned boxes
standing on z = ``ground_z`` (their tops at ``top``). A 32-beam spinning lidar is ray cast
analytically against them (no noise unless asked), one azimuth column after the other, so a
moving sensor gives a skewed scan with per-point times, like a Velodyne.
"""

import dataclasses
from typing import Callable, Optional, Tuple

import numpy as np


@dataclasses.dataclass(frozen=True)
class Box:
    """An axis-aligned box from the ground up to ``top`` (world frame, metres)."""

    x0: float
    x1: float
    y0: float
    y1: float
    top: float


@dataclasses.dataclass(frozen=True)
class Scene:
    ground_z: float = 0.0
    slope_x: float = 0.0
    slope_y: float = 0.0
    boxes: Tuple[Box, ...] = ()

    def ground(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.slope_x * np.asarray(x) + self.slope_y * np.asarray(y) + self.ground_z


def pose(x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    """Return a 4x4 pose with yaw about z."""
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.eye(4)
    out[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    out[:3, 3] = [x, y, z]
    return out


def ring_of_boxes(n: int = 12, radius: float = 14.0, size: float = 1.5, top: float = 1.5,
                  seed: int = 0) -> Tuple[Box, ...]:
    """Return ``n`` boxes scattered on a ring (enough structure for ICP in x, y and yaw)."""
    rng = np.random.default_rng(seed)
    boxes = []
    for k in range(n):
        a = 2 * np.pi * k / n + rng.uniform(-0.15, 0.15)
        r = radius * rng.uniform(0.7, 1.3)
        w = size * rng.uniform(0.6, 1.4)
        cx, cy = r * np.cos(a), r * np.sin(a)
        boxes.append(Box(cx - w / 2, cx + w / 2, cy - w / 2, cy + w / 2,
                         top * rng.uniform(0.6, 1.6)))
    return tuple(boxes)


def _ray_box(o: np.ndarray, d: np.ndarray, box: Box, ground_z: float) -> np.ndarray:
    """Return the entry distance of rays (o (N,3), d (N,3)) into a box, inf where missed."""
    lo = np.array([box.x0, box.y0, ground_z])
    hi = np.array([box.x1, box.y1, box.top])
    with np.errstate(divide='ignore', invalid='ignore'):
        t1, t2 = (lo - o) / d, (hi - o) / d
    t_near = np.nanmax(np.minimum(t1, t2), axis=1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=1)
    hit = (t_far >= t_near) & (t_near > 0)
    return np.where(hit, t_near, np.inf)


def beam_directions(beams: int = 32, azimuths: int = 1800, vmin_deg: float = -25.0,
                    vmax_deg: float = 15.0) -> Tuple[np.ndarray, np.ndarray]:
    """Return unit directions (azimuths, beams, 3) and each column's fraction of the turn."""
    elev = np.deg2rad(np.linspace(vmin_deg, vmax_deg, beams))
    az = np.linspace(-np.pi, np.pi, azimuths, endpoint=False)
    ce = np.cos(elev)[None, :]
    d = np.stack([ce * np.cos(az)[:, None], ce * np.sin(az)[:, None],
                  np.broadcast_to(np.sin(elev)[None, :], (azimuths, beams))], axis=-1)
    return d, np.arange(azimuths) / azimuths


def scan(scene: Scene, sensor_pose: Callable[[float], np.ndarray], period: float = 0.1,
         beams: int = 32, azimuths: int = 1800, max_range: float = 60.0,
         noise: float = 0.0, seed: int = 0) -> Tuple[np.ndarray, np.ndarray]:
    """Ray cast one sweep; return points (N, 3) and their times (N,).

    Points are in the sensor frame at each point's time, times in [0, period) after the start
    of the sweep; ``sensor_pose(t)`` gives the 4x4 world pose of the sensor at time t.
    """
    d_sensor, frac = beam_directions(beams, azimuths)
    times = np.repeat(frac * period, beams)
    poses = np.stack([sensor_pose(t) for t in frac * period])  # (A, 4, 4)
    d_world = np.einsum('aij,abj->abi', poses[:, :3, :3], d_sensor).reshape(-1, 3)
    o = np.repeat(poses[:, :3, 3], beams, axis=0)
    with np.errstate(divide='ignore', invalid='ignore'):
        # Plane z = sx x + sy y + g: (o + t d) . n = g with n = (-sx, -sy, 1).
        n = np.array([-scene.slope_x, -scene.slope_y, 1.0])
        t_ground = (scene.ground_z - o @ n) / (d_world @ n)
    t = np.where(t_ground > 0, t_ground, np.inf)
    for box in scene.boxes:
        t = np.minimum(t, _ray_box(o, d_world, box, scene.ground_z - 5.0))
    keep = t < max_range
    rng = np.random.default_rng(seed)
    r = t[keep] + (rng.normal(0.0, noise, keep.sum()) if noise > 0 else 0.0)
    points = r[:, None] * d_sensor.reshape(-1, 3)[keep]
    return points.astype(np.float32), times[keep].astype(np.float32)


def static_scan(scene: Scene, sensor_pose: np.ndarray, **kwargs) -> Tuple[np.ndarray, np.ndarray]:
    """Return a sweep from a sensor standing still at ``sensor_pose``."""
    return scan(scene, lambda t: sensor_pose, **kwargs)


def sensor_to_world(points: np.ndarray, sensor_pose: np.ndarray,
                    dtype: Optional[type] = None) -> np.ndarray:
    """Return sensor-frame points (N, 3) in the world frame."""
    out = points @ sensor_pose[:3, :3].T + sensor_pose[:3, 3]
    return out.astype(dtype) if dtype else out
