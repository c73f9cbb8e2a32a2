"""TartanDrive-format bags of simulator messages, written through rosbags (no ROS runtime).

ROS 1 ``.bag`` (TartanDrive's format, ``Stores.ROS1_NOETIC``) or a ROS 2 bag directory
(``Stores.ROS2_JAZZY``, sqlite3, version 9). Only standard types, plus the one custom type
TartanDrive uses (``racepak/rp_wheel_encoders``), declared in ``CUSTOM_TYPES``; readers
register it with ``register_custom_types`` (ROS 1 bags also embed its definition). A bag
record's time is when the message would be received: its header stamp, or the end of the
sweep for a lidar cloud (whose header stamp is the sweep's start).
"""

import pathlib
from typing import Dict, List, NamedTuple, Optional

import numpy as np
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

from piaug_nav.core.sim.config import SimConfig
from piaug_nav.core.sim.messages import (CameraImage, CmdData, ImuData, LidarScan, Message,
                                         OdometryData, SteerPosition, VELODYNE_DTYPE, WheelRpm)

WHEEL_ENCODERS = 'racepak/msg/rp_wheel_encoders'
CUSTOM_TYPES = {WHEEL_ENCODERS: 'float32 front_left\nfloat32 front_right\n'
                                'float32 rear_left\nfloat32 rear_right\n'}
_POINT_FIELD = {np.dtype(np.float32): 7, np.dtype(np.uint16): 4}  # PointField FLOAT32, UINT16


class Topic(NamedTuple):
    """A topic the simulator writes: name, rosbags type name, configured rate (Hz)."""

    name: str
    msgtype: str
    rate_hz: float


def topics(config: SimConfig) -> List[Topic]:
    """Return the topics of a run with ``config`` (enabled sensors only), in a fixed order."""
    c = config
    table = [(True, c.cmd_topic, 'geometry_msgs/msg/TwistStamped', c.control_rate_hz),
             (c.odom.enabled, c.odom.topic, 'nav_msgs/msg/Odometry', c.odom.rate_hz),
             (c.imu.enabled, c.imu.topic, 'sensor_msgs/msg/Imu', c.imu.rate_hz),
             (c.steer_feedback.enabled, c.steer_feedback.topic, 'std_msgs/msg/Float32',
              c.steer_feedback.rate_hz),
             (c.wheel_rpm.enabled, c.wheel_rpm.topic, WHEEL_ENCODERS, c.wheel_rpm.rate_hz),
             (c.lidar.enabled, c.lidar.topic, 'sensor_msgs/msg/PointCloud2',
              c.lidar_rig.rate_hz),
             (c.camera.enabled, c.camera.topic, 'sensor_msgs/msg/Image', c.camera.rate_hz)]
    return [Topic(name, msgtype, float(rate)) for on, name, msgtype, rate in table if on]


def register_custom_types(typestore) -> None:
    """Add the custom message types (``CUSTOM_TYPES``) to a rosbags typestore."""
    for name, text in CUSTOM_TYPES.items():
        typestore.register(get_types_from_msg(text, name))


def typestore_for(fmt: str):
    """Return a typestore (with the custom types) for 'ros1' or 'ros2'."""
    store = get_typestore(Stores.ROS1_NOETIC if fmt == 'ros1' else Stores.ROS2_JAZZY)
    register_custom_types(store)
    return store


class _Convert:
    """Plain data -> rosbags message objects of one typestore."""

    def __init__(self, store, ros1: bool, config: SimConfig) -> None:
        self.t, self.ros1, self.config = store.types, ros1, config
        self.seq: Dict[str, int] = {}

    def header(self, topic: str, stamp_ns: int, frame_id: str):
        stamp = self.t['builtin_interfaces/msg/Time'](sec=stamp_ns // 10 ** 9,
                                                      nanosec=stamp_ns % 10 ** 9)
        if not self.ros1:
            return self.t['std_msgs/msg/Header'](stamp=stamp, frame_id=frame_id)
        seq = self.seq.get(topic, 0)
        self.seq[topic] = seq + 1
        return self.t['std_msgs/msg/Header'](seq=seq, stamp=stamp, frame_id=frame_id)

    def vec(self, v):
        return self.t['geometry_msgs/msg/Vector3'](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def quat(self, q):
        return self.t['geometry_msgs/msg/Quaternion'](x=float(q[0]), y=float(q[1]),
                                                      z=float(q[2]), w=float(q[3]))

    def __call__(self, m: Message):
        d, t = m.data, self.t
        if isinstance(d, CmdData):
            twist = t['geometry_msgs/msg/Twist'](linear=self.vec((d.throttle, 0, 0)),
                                                 angular=self.vec((0, 0, d.steer)))
            return t['geometry_msgs/msg/TwistStamped'](header=self.header(m.topic, m.stamp_ns,
                                                                          ''), twist=twist)
        if isinstance(d, OdometryData):
            return self.odometry(m, d)
        if isinstance(d, LidarScan):
            return self.cloud(m, d)
        if isinstance(d, CameraImage):
            h, w, _ = d.image.shape
            return t['sensor_msgs/msg/Image'](
                header=self.header(m.topic, m.stamp_ns, d.frame_id), height=h, width=w,
                encoding='rgb8', is_bigendian=0, step=3 * w, data=d.image.reshape(-1))
        if isinstance(d, ImuData):
            return self.imu(m, d)
        if isinstance(d, SteerPosition):
            return t['std_msgs/msg/Float32'](data=float(d.position))
        if isinstance(d, WheelRpm):
            return t[WHEEL_ENCODERS](*(float(v) for v in d))
        raise TypeError(f'no bag conversion for {type(d).__name__}')

    def odometry(self, m: Message, d: OdometryData):
        t, c = self.t, self.config.odom
        pose_var = ([c.position_noise ** 2 + c.position_drift ** 2] * 3
                    + [c.attitude_noise ** 2] * 3)
        twist_var = [c.velocity_noise ** 2] * 3 + [c.rate_noise ** 2] * 3
        pose = t['geometry_msgs/msg/Pose'](
            position=t['geometry_msgs/msg/Point'](x=float(d.position[0]),
                                                  y=float(d.position[1]),
                                                  z=float(d.position[2])),
            orientation=self.quat(d.quaternion))
        twist = t['geometry_msgs/msg/Twist'](linear=self.vec(d.linear),
                                             angular=self.vec(d.angular))
        return t['nav_msgs/msg/Odometry'](
            header=self.header(m.topic, m.stamp_ns, d.frame_id), child_frame_id=d.child_frame_id,
            pose=t['geometry_msgs/msg/PoseWithCovariance'](pose=pose,
                                                           covariance=np.diag(pose_var).ravel()),
            twist=t['geometry_msgs/msg/TwistWithCovariance'](
                twist=twist, covariance=np.diag(twist_var).ravel()))

    def cloud(self, m: Message, d: LidarScan):
        t = self.t
        fields = [t['sensor_msgs/msg/PointField'](
            name=name, offset=VELODYNE_DTYPE.fields[name][1],
            datatype=_POINT_FIELD[VELODYNE_DTYPE.fields[name][0]], count=1)
            for name in VELODYNE_DTYPE.names]
        n, step = len(d.points), VELODYNE_DTYPE.itemsize
        return t['sensor_msgs/msg/PointCloud2'](
            header=self.header(m.topic, m.stamp_ns, d.frame_id), height=1, width=n,
            fields=fields, is_bigendian=False, point_step=step, row_step=step * n,
            data=np.frombuffer(d.points.tobytes(), np.uint8), is_dense=True)

    def imu(self, m: Message, d: ImuData):
        c = self.config.imu
        cov = [self.config.odom.attitude_noise ** 2, c.gyro_noise ** 2, c.accel_noise ** 2]
        return self.t['sensor_msgs/msg/Imu'](
            header=self.header(m.topic, m.stamp_ns, d.frame_id),
            orientation=self.quat(d.orientation),
            orientation_covariance=np.diag([cov[0]] * 3).ravel(),
            angular_velocity=self.vec(d.angular_velocity),
            angular_velocity_covariance=np.diag([cov[1]] * 3).ravel(),
            linear_acceleration=self.vec(d.linear_acceleration),
            linear_acceleration_covariance=np.diag([cov[2]] * 3).ravel())


class BagWriter:
    """Write simulator messages to a new bag at ``path`` ('ros1' file or 'ros2' directory)."""

    def __init__(self, path: pathlib.Path, fmt: str, config: SimConfig) -> None:
        if fmt not in ('ros1', 'ros2'):
            raise ValueError(f'unknown bag format {fmt!r}')
        self.fmt, self.store = fmt, typestore_for(fmt)
        if fmt == 'ros1':
            from rosbags.rosbag1 import Writer
            self.writer = Writer(path)
        else:
            from rosbags.rosbag2 import Writer
            self.writer = Writer(path, version=9)
        self.convert = _Convert(self.store, fmt == 'ros1', config)
        self.topics = {tp.name: tp for tp in topics(config)}
        self.lidar_period_ns = int(round(1e9 / config.lidar_rig.rate_hz))
        self.lidar_topic = config.lidar.topic
        self.connections: Dict[str, object] = {}
        self.counts: Dict[str, int] = dict.fromkeys(self.topics, 0)

    def __enter__(self) -> 'BagWriter':
        self.writer.open()
        for name, tp in self.topics.items():
            self.connections[name] = self.writer.add_connection(name, tp.msgtype,
                                                                typestore=self.store)
        return self

    def __exit__(self, *exc) -> Optional[bool]:
        self.writer.close()
        return None

    def write(self, message: Message) -> None:
        """Serialise and write one message (its topic must be one of ``topics(config)``)."""
        tp = self.topics[message.topic]
        msg = self.convert(message)
        if self.fmt == 'ros1':
            raw = self.store.serialize_ros1(msg, tp.msgtype)
        else:
            raw = self.store.serialize_cdr(msg, tp.msgtype)
        received = message.stamp_ns
        if message.topic == self.lidar_topic:
            received += self.lidar_period_ns
        self.writer.write(self.connections[message.topic], received, raw)
        self.counts[message.topic] += 1
