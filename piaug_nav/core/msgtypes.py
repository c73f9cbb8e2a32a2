"""The ROS messages' contents as plain numpy data, without ROS (``ros.msgs`` converts them).

The core (the simulator, the pipelines) produces and consumes these; only the ROS edge turns
them into messages and back.
"""

from typing import NamedTuple

import numpy as np


class LocalMapsData(NamedTuple):
    """Local maps as arrays: rgb (H, W, 3) uint8, heights (4, H, W) float32, valid (H, W)."""

    rgb: np.ndarray
    heights: np.ndarray
    valid: np.ndarray
    resolution: float
    origin_position: np.ndarray  # (3,) corner of cell (0, 0)
    origin_quaternion: np.ndarray  # (4,) x, y, z, w
    frame_id: str = ''
    stamp: float = 0.0


# The velodyne_pointcloud layout (TartanDrive lidar): x y z intensity ring time.
VELODYNE_FIELDS = (('x', np.float32), ('y', np.float32), ('z', np.float32),
                   ('intensity', np.float32), ('ring', np.uint16), ('time', np.float32))


class OdometryData(NamedTuple):
    """Odometry as arrays: pose in the odom frame, twist in the child (body) frame."""

    stamp: float
    position: np.ndarray  # (3,)
    quaternion: np.ndarray  # (4,) x, y, z, w
    linear: np.ndarray  # (3,) m/s, child frame (REP 105)
    angular: np.ndarray  # (3,) rad/s, child frame
    frame_id: str = 'odom'
    child_frame_id: str = 'base_link'


class GridData(NamedTuple):
    """An occupancy grid: cells (H, W) int8 (-1 unknown, 0..100), row = y index."""

    cells: np.ndarray
    resolution: float
    origin_position: np.ndarray  # (3,) corner of cell (0, 0)
    origin_quaternion: np.ndarray  # (4,)
    frame_id: str = 'odom'
    stamp: float = 0.0
