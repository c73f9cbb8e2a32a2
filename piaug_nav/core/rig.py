"""The Viking's sensor rig: camera intrinsics and sensor mounts, shared by sim and mapping.

Intrinsics are the MultiSense S21 left camera at 1024 x 544 (TARTANDRIVE.md, TD2
``assets/multisense_intrinsics.txt``). No source gives the mount poses on the Viking; the
values below are stated assumptions: the camera height is the lab's ground calibration
(T_z = 1.773 m, TARTANDRIVE.md §4.3), the lidar sits on the roof above it.
Poses are in the vehicle frame (docs/conventions.md: x forward, y left, z up, origin at the
rear axle centre on the ground); angles in rad.
"""

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class CameraConfig:
    """A pinhole camera; intrinsics given at the full 1024 x 544 resolution."""

    width: int = 1024
    height: int = 544
    fx: float = 477.605
    fy: float = 477.605
    cx: float = 499.5
    cy: float = 252.0
    # Resolution actually rendered/used = full resolution * scale (intrinsics scale with it).
    scale: float = 0.25
    x: float = 1.6
    y: float = 0.0
    z: float = 1.773
    pitch_down: float = 0.15  # optical axis below the horizon

    def __post_init__(self) -> None:
        if not 0 < self.scale <= 1:
            raise ValueError('camera scale must be in (0, 1]')
        if min(self.width, self.height) < 1 or not min(self.fx, self.fy) > 0:
            raise ValueError(f'camera width, height (>= 1 px) and fx, fy (> 0) are required, '
                             f'got {self.width}x{self.height}, fx {self.fx}, fy {self.fy}')
        if min(self.size) < 1:
            raise ValueError(f'camera {self.width}x{self.height} at scale {self.scale} '
                             'renders no pixel')

    @property
    def size(self) -> tuple:
        """(width, height) in pixels at the used scale."""
        return (int(round(self.width * self.scale)), int(round(self.height * self.scale)))

    def intrinsics(self) -> np.ndarray:
        """Return the 3x3 K matrix at the used scale."""
        return self.intrinsics_at(self.scale)

    def intrinsics_at(self, s: float) -> np.ndarray:
        """Return the 3x3 K matrix of an image ``s`` times the full resolution (any s > 0).

        A received image may be wider than the rig's full resolution (a 2048 px camera):
        its intrinsics scale the same way, only the rendering scale is limited to (0, 1].
        """
        return np.array([[self.fx * s, 0.0, (self.cx + 0.5) * s - 0.5],
                         [0.0, self.fy * s, (self.cy + 0.5) * s - 0.5],
                         [0.0, 0.0, 1.0]])

    def rotation_vehicle_from_optical(self) -> np.ndarray:
        """Return R mapping optical-frame vectors (z forward, x right, y down) to vehicle."""
        base = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
        c, s = math.cos(self.pitch_down), math.sin(self.pitch_down)
        pitch = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # nose down about y
        return pitch @ base

    def position(self) -> np.ndarray:
        """Return the optical centre in the vehicle frame."""
        return np.array([self.x, self.y, self.z])


@dataclasses.dataclass(frozen=True)
class LidarConfig:
    """A spinning lidar like the Velodyne UltraPuck (32 beams)."""

    x: float = 1.2
    y: float = 0.0
    z: float = 2.0
    beams: int = 32
    vertical_min_deg: float = -25.0
    vertical_max_deg: float = 15.0
    rate_hz: float = 10.0
    max_range: float = 100.0

    def position(self) -> np.ndarray:
        """Return the lidar origin in the vehicle frame (axes aligned with the vehicle)."""
        return np.array([self.x, self.y, self.z])
