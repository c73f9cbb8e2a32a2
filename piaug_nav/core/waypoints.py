"""Mission waypoints in the lab's YAML format (TARTANDRIVE.md §3.2).

A waypoint file is a list of ``{frame_id: odom, pose: {x, y, z, yaw}, radius: 4.0}``; a
mapping with a ``waypoints:`` list of the same entries is accepted too.
"""

import dataclasses
import math
import pathlib
from typing import Union

import numpy as np
import yaml

from piaug_nav.core.config import read_yaml
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import write_text_atomic


@dataclasses.dataclass(frozen=True)
class Waypoints:
    """A mission: positions (N, 3), yaw (N,) and goal radius (N,) in one frame."""

    positions: np.ndarray
    yaw: np.ndarray
    radius: np.ndarray
    frame_id: str = 'odom'

    def __len__(self) -> int:
        return len(self.positions)


def _entry(path: pathlib.Path, i: int, item: object, default_radius: float):
    if not isinstance(item, dict) or not isinstance(item.get('pose'), dict):
        raise UserError(f'{path}: waypoint {i} must be a mapping with a "pose" mapping')
    pose = item['pose']
    try:
        values = [float(pose.get(k, 0.0)) for k in ('x', 'y', 'z', 'yaw')]
        radius = float(item.get('radius', default_radius))
    except (TypeError, ValueError):
        raise UserError(f'{path}: waypoint {i} has a non-numeric pose or radius') from None
    if 'x' not in pose or 'y' not in pose:
        raise UserError(f'{path}: waypoint {i} needs pose.x and pose.y')
    if not all(math.isfinite(v) for v in values + [radius]) or radius <= 0:
        raise UserError(f'{path}: waypoint {i} must be finite with a positive radius')
    return values, radius, str(item.get('frame_id', ''))


def load_waypoints(path: Union[str, pathlib.Path], default_radius: float = 4.0) -> Waypoints:
    """Read a waypoint file; raise UserError with the reason if it is malformed."""
    path = pathlib.Path(path)
    data = read_yaml(path, 'waypoint file', UserError)
    if isinstance(data, dict):
        data = data.get('waypoints')
    if not isinstance(data, list) or not data:
        raise UserError(f'{path}: expected a non-empty list of waypoints')
    entries = [_entry(path, i, item, default_radius) for i, item in enumerate(data)]
    frames = {frame for _, _, frame in entries if frame}
    if len(frames) > 1:
        raise UserError(f'{path}: waypoints use several frames {sorted(frames)}')
    values = np.array([v for v, _, _ in entries])
    return Waypoints(positions=values[:, :3], yaw=values[:, 3],
                     radius=np.array([r for _, r, _ in entries]),
                     frame_id=frames.pop() if frames else 'odom')


def save_waypoints(path: Union[str, pathlib.Path], waypoints: Waypoints) -> None:
    """Write waypoints in the lab's format, atomically."""
    items = [{'frame_id': waypoints.frame_id,
              'pose': {'x': float(p[0]), 'y': float(p[1]), 'z': float(p[2]), 'yaw': float(y)},
              'radius': float(r)}
             for p, y, r in zip(waypoints.positions, waypoints.yaw, waypoints.radius)]
    write_text_atomic(path, yaml.safe_dump(items, sort_keys=False))
