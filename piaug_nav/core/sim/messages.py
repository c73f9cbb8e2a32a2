"""Plain-data sensor messages the simulator emits (no ROS; ``bag`` and sim_node convert them).

Every ``Message`` carries its topic, the header stamp in integer nanoseconds (the time the
measurement refers to; for a lidar sweep its first firing) and one of the data types below.
Frames and units follow conventions.md and TARTANDRIVE.md.
"""

from typing import NamedTuple, Union

import numpy as np

from piaug_nav.core.msgtypes import OdometryData, VELODYNE_FIELDS

VELODYNE_DTYPE = np.dtype(list(VELODYNE_FIELDS))  # x y z intensity ring time, 22 bytes


class CmdData(NamedTuple):
    """The applied drive-by-wire command (/cmd TwistStamped: linear.x, angular.z)."""

    throttle: float  # [0, 1]
    steer: float  # [-1, 1]


class LidarScan(NamedTuple):
    """One sweep: points (N,) of VELODYNE_DTYPE in the lidar frame; time = s since stamp."""

    points: np.ndarray
    frame_id: str


class CameraImage(NamedTuple):
    """An rgb8 image (H, W, 3) uint8 and its 3x3 intrinsics."""

    image: np.ndarray
    frame_id: str
    intrinsics: np.ndarray


class ImuData(NamedTuple):
    """Orientation (x, y, z, w), angular velocity (rad/s), specific force (m/s^2)."""

    orientation: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray
    frame_id: str


class SteerPosition(NamedTuple):
    """Talon SRX steering feedback (std_msgs/Float32), Talon units."""

    position: float


class WheelRpm(NamedTuple):
    """Racepak wheel speeds (racepak/rp_wheel_encoders), rpm."""

    front_left: float
    front_right: float
    rear_left: float
    rear_right: float


Data = Union[CmdData, OdometryData, LidarScan, CameraImage, ImuData, SteerPosition, WheelRpm]


class Message(NamedTuple):
    """One message due: topic, header stamp (ns) and plain data."""

    topic: str
    stamp_ns: int
    data: Data


__all__ = ['Message', 'CmdData', 'OdometryData', 'LidarScan', 'CameraImage', 'ImuData',
           'SteerPosition', 'WheelRpm', 'VELODYNE_DTYPE']
