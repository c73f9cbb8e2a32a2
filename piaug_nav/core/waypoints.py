"""Mission waypoints in the lab's YAML format (TARTANDRIVE.md §3.2).

A waypoint file is a list of ``{frame_id: odom, pose: {x, y, z, yaw}, radius: 4.0}``; a
mapping with a ``waypoints:`` list of the same entries is accepted too.
"""

import dataclasses
import math
import pathlib
import re
from typing import Union

import numpy as np
import yaml

from piaug_nav.core.config import read_yaml
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import write_text_atomic
from piaug_nav.core.validation import DEFAULT_LIMITS


@dataclasses.dataclass(frozen=True)
class Waypoints:
    """A mission: positions (N, 3), yaw (N,) and goal radius (N,) in one frame."""

    positions: np.ndarray
    yaw: np.ndarray
    radius: np.ndarray
    frame_id: str = 'odom'

    def __len__(self) -> int:
        return len(self.positions)


# A YAML 1.2 float that PyYAML (YAML 1.1) leaves a string: ``2.0e5``, ``1e-3`` (no sign or
# no dot in the exponent form). Underscores (``1_0_0``), ``yes`` and the like are not numbers.
_YAML12_FLOAT = re.compile(r'[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?')


def _number(path: pathlib.Path, i: int, name: str, value: object) -> float:
    """Return a YAML number as float; a bool (``yes``), another string or null is refused."""
    if isinstance(value, str) and _YAML12_FLOAT.fullmatch(value.strip()):
        return float(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UserError(f'{path}: waypoint {i} {name} must be a number, got '
                        f'{type(value).__name__} {value!r}')
    return float(value)


def _entry(path: pathlib.Path, i: int, item: object, default_radius: float,
           max_position: float):
    if not isinstance(item, dict) or not isinstance(item.get('pose'), dict):
        raise UserError(f'{path}: waypoint {i} must be a mapping with a "pose" mapping')
    pose = item['pose']
    if 'x' not in pose or 'y' not in pose:
        raise UserError(f'{path}: waypoint {i} needs pose.x and pose.y')
    values = [_number(path, i, f'pose.{k}', pose.get(k, 0.0)) for k in ('x', 'y', 'z', 'yaw')]
    radius = _number(path, i, 'radius', item.get('radius', default_radius))
    if not all(math.isfinite(v) for v in values + [radius]) or radius <= 0:
        raise UserError(f'{path}: waypoint {i} must be finite with a positive radius')
    if max(abs(v) for v in values[:3] + [radius]) > max_position:
        raise UserError(f'{path}: waypoint {i} lies beyond {max_position:g} m of the origin '
                        '(limits.max_position): implausible')
    frame = item.get('frame_id', '')
    if not isinstance(frame, str):
        raise UserError(f'{path}: waypoint {i} frame_id must be a string, got '
                        f'{type(frame).__name__} {frame!r}')
    return values, radius, frame


def load_waypoints(path: Union[str, pathlib.Path], default_radius: float = 4.0,
                   max_position: float = DEFAULT_LIMITS.max_position) -> Waypoints:
    """Read a waypoint file; raise UserError with the reason if it is malformed.

    Numbers must be YAML numbers (not ``yes``, strings or null), positions and radii within
    ``max_position`` of the origin (the limit on odometry and waypoints from the topic),
    frame ids strings, and no key given twice.
    """
    path = pathlib.Path(path)
    data = read_yaml(path, 'waypoint file', UserError)
    if isinstance(data, dict):
        data = data.get('waypoints')
    if not isinstance(data, list) or not data:
        raise UserError(f'{path}: expected a non-empty list of waypoints')
    entries = [_entry(path, i, item, default_radius, max_position)
               for i, item in enumerate(data)]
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
