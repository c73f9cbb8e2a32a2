"""Recorded bags open with plain rosbags and look like TartanDrive's (core.sim.record)."""

import dataclasses

import numpy as np
import pytest
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag2 import Reader as Reader2
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

from piaug_nav.core.msgtypes import VELODYNE_FIELDS
from piaug_nav.core.sim import bag
from piaug_nav.core.sim.config import DriverConfig, SimConfig, WorldConfig
from piaug_nav.core.sim.metadata import load_sim_config, read_run
from piaug_nav.core.sim.record import record
from piaug_nav.core.sim.world import World

# TartanDrive topic names and types (TARTANDRIVE.md, docs/conventions.md).
TARTANDRIVE = {
    '/cmd': 'geometry_msgs/msg/TwistStamped',
    '/odometry/filtered_odom': 'nav_msgs/msg/Odometry',
    '/multisense/imu/imu_data': 'sensor_msgs/msg/Imu',
    '/ros_talon/current_position': 'std_msgs/msg/Float32',
    '/wheel_rpm': 'racepak/msg/rp_wheel_encoders',
    '/velodyne_1/velodyne_points': 'sensor_msgs/msg/PointCloud2',
    '/multisense/left/image_rect_color': 'sensor_msgs/msg/Image',
}
DURATION = 1.5
CONFIG = SimConfig(world=WorldConfig(size=60.0, clear_radius=8.0), seed=2,
                   driver=DriverConfig(profile='balanced'))


def _plain_typestore(store):
    """Return a stock rosbags typestore plus only the custom types the simulator declares."""
    typestore = get_typestore(store)
    for name, text in bag.CUSTOM_TYPES.items():
        typestore.register(get_types_from_msg(text, name))
    return typestore


def _read(reader, typestore, ros1):
    out = {}
    with reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, received, raw in reader.messages():
            msg = (typestore.deserialize_ros1 if ros1 else typestore.deserialize_cdr)(
                raw, conn.msgtype)
            out.setdefault(conn.topic, []).append((received, msg))
    return types, out


@pytest.fixture(scope='module')
def ros1_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('ros1')
    files = record(CONFIG, DURATION, out, 'ros1')
    types, messages = _read(Reader1(files.bag), _plain_typestore(Stores.ROS1_NOETIC), True)
    return files, types, messages


def test_bag_has_exactly_the_tartandrive_topics_and_types(ros1_run):
    files, types, _ = ros1_run
    assert types == TARTANDRIVE
    with Reader1(files.bag) as reader:  # ROS 1 bags also embed the custom definition
        rpm = [c for c in reader.connections if c.topic == '/wheel_rpm'][0]
        assert 'float32 front_left' in rpm.msgdef.data


def _stamp(msg):
    return msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec


def test_rates_and_header_stamps_match_the_configuration(ros1_run):
    _, _, messages = ros1_run
    start = int(CONFIG.start_time * 1e9)
    for tp in bag.topics(CONFIG):
        got = messages[tp.name]
        assert len(got) == round(tp.rate_hz * DURATION), tp.name
        headerless = tp.name in (CONFIG.steer_feedback.topic, CONFIG.wheel_rpm.topic)
        stamps = np.array([t if headerless else _stamp(m) for t, m in got])
        period = round(1e9 / tp.rate_hz)
        first = start if tp.name in (CONFIG.cmd_topic, CONFIG.lidar.topic) else start + period
        assert np.array_equal(stamps, first + period * np.arange(len(got))), tp.name
    received = np.array([t for t, _ in messages[CONFIG.lidar.topic]])
    assert np.array_equal(received - [_stamp(m) for _, m in messages[CONFIG.lidar.topic]],
                          np.full(len(received), 100_000_000))  # sent when the sweep ends


def test_message_contents_follow_the_conventions(ros1_run):
    files, _, messages = ros1_run
    cloud = messages[CONFIG.lidar.topic][-1][1]
    layout = [(f.name, f.offset, f.datatype) for f in cloud.fields]
    dtype = np.dtype(list(VELODYNE_FIELDS))
    assert layout == [(n, dtype.fields[n][1], 7 if dtype.fields[n][0] == np.float32 else 4)
                      for n in dtype.names]
    points = np.frombuffer(cloud.data.tobytes(), dtype)
    assert cloud.width == len(points) > 10000 and cloud.header.frame_id == 'velodyne_1'
    image = messages[CONFIG.camera.topic][-1][1]
    assert (image.encoding, image.width, image.height, image.step) == ('rgb8', 256, 136, 768)
    odom = messages[CONFIG.odom.topic][-1][1]
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'vehicle')
    truth = np.load(files.truth)
    at = np.searchsorted(truth['stamp_ns'], _stamp(odom))
    p = odom.pose.pose.position
    assert np.hypot(p.x - truth['x'][at], p.y - truth['y'][at]) < 0.3
    assert truth['vx'].max() > 0.5  # the driver drove
    cmd = messages[CONFIG.cmd_topic]
    throttle = np.array([m.twist.linear.x for _, m in cmd])
    steer = np.array([m.twist.angular.z for _, m in cmd])
    assert throttle.min() >= 0 and throttle.max() <= 1 and np.abs(steer).max() <= 1
    assert messages['/wheel_rpm'][-1][1].rear_left > 0


def test_metadata_holds_every_parameter_and_the_seed(ros1_run):
    files, _, messages = ros1_run
    assert load_sim_config(files.metadata) == CONFIG
    run = read_run(files.metadata)
    assert run['seed'] == 2 and run['profile'] == 'balanced' and 'SIMULATED' in run['label']
    assert {t['name']: t['count'] for t in run['topics']} == \
        {name: len(got) for name, got in messages.items()}
    assert np.array_equal(World.from_metadata(files.metadata).heights,
                          World.from_config(CONFIG).heights)


def test_same_seed_same_bag_other_seed_other_bag(ros1_run, tmp_path):
    files = ros1_run[0]
    again = record(CONFIG, DURATION, tmp_path / 'again', 'ros1')
    assert again.bag.read_bytes() == files.bag.read_bytes()
    other = record(dataclasses.replace(CONFIG, seed=3), 0.5, tmp_path / 'other', 'ros1')
    _, first = _read(Reader1(files.bag), _plain_typestore(Stores.ROS1_NOETIC), True)
    _, second = _read(Reader1(other.bag), _plain_typestore(Stores.ROS1_NOETIC), True)
    odom = [(m.pose.pose.position.x, m.pose.pose.position.y) for _, m in
            first['/odometry/filtered_odom'][:25]]
    assert odom != [(m.pose.pose.position.x, m.pose.pose.position.y)
                    for _, m in second['/odometry/filtered_odom'][:25]]


def test_ros2_bag_opens_with_the_jazzy_typestore(ros1_run, tmp_path):
    files = record(CONFIG, 0.5, tmp_path, 'ros2')
    assert files.bag.is_dir() and (files.bag / 'metadata.yaml').exists()
    # the storage file is named after the bag, not a hidden temporary name
    assert sorted(f.name for f in files.bag.iterdir()) == [f'{files.bag.name}.db3',
                                                           'metadata.yaml']
    assert sorted(f.name for f in tmp_path.iterdir()) == sorted(
        f.name for f in (files.bag, files.truth, files.metadata))
    types, messages = _read(Reader2(files.bag), _plain_typestore(Stores.ROS2_JAZZY), False)
    assert types == TARTANDRIVE
    for tp in bag.topics(CONFIG):
        assert len(messages[tp.name]) == round(tp.rate_hz * 0.5)
    ros1 = ros1_run[2]  # the same seed drives the same way in either format
    first = messages['/odometry/filtered_odom'][0][1].pose.pose.position
    again = ros1['/odometry/filtered_odom'][0][1].pose.pose.position
    assert (first.x, first.y, first.z) == (again.x, again.y, again.z)


def test_an_interrupted_run_leaves_no_files(tmp_path):
    def stop(done):
        if done > 0.3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        record(CONFIG, DURATION, tmp_path, 'ros1', progress=stop)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(KeyboardInterrupt):
        record(CONFIG, DURATION, tmp_path, 'ros2', progress=stop)
    assert list(tmp_path.iterdir()) == []
