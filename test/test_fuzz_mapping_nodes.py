"""Fuzz costmap_node and map_node (both input modes) with hostile messages on every topic.

After each hypothesis-drawn batch the node must still be alive and must answer valid input
again (a costmap, local maps); the log must hold no traceback.
"""

import itertools

from helpers import hostile
from helpers import mapping_scenes as ms
from hypothesis import given, HealthCheck, settings, strategies as st
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
from piaug_msgs.msg import LocalMaps
import pytest
from rclpy.qos import qos_profile_sensor_data
import ros_harness
from sensor_msgs.msg import Image, PointCloud2
from test_costmap_node import ins_message, MOUNT, SCENE, sweep_message

from piaug_nav.core.mapping import transforms as tf
from piaug_nav.ros import msgs

MAX_POINTS = 20000  # lowered so that an over-large cloud is a small message
LIMIT = ['-p', f'limits.max_points:={MAX_POINTS}']
SENSOR = qos_profile_sensor_data


def fuzz(examples: int):
    return settings(max_examples=examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))


class Env:
    """A node process, its client, publishers by topic, the output received."""

    def __init__(self, log_dir, exe, params, ros_args, inputs, output):
        self.client = ros_harness.RosClient('fuzz_mapping_client')
        self.node = ros_harness.start_node(self.client, log_dir, exe, exe, params=params,
                                           ros_args=ros_args, timeout=120.0)
        self.got = self.client.subscribe(*output)
        self.pubs = {topic: self.client.node.create_publisher(tp, topic, qos)
                     for topic, (tp, qos) in inputs.items()}
        assert self.client.spin_until(
            lambda: all(p.get_subscription_count() > 0 for p in self.pubs.values()), 20)
        self.client.spin_for(0.5)
        self.stamps = itertools.count(100)

    def send(self, topic, messages):
        for msg in messages:
            self.pubs[topic].publish(msg)
            self.client.spin_for(0.02)
        assert self.node.alive(), self.node.output()[-3000:]

    def answers(self, feed) -> None:
        """Feed valid input (``feed(stamp)``) until an output comes: the node recovered."""
        before = len(self.got)
        for _ in range(5):
            feed(float(next(self.stamps)))
            if self.client.spin_until(lambda: len(self.got) > before, 4.0):
                break
        assert len(self.got) > before and self.node.alive(), self.node.output()[-3000:]

    def close(self):
        code = self.node.stop()
        out = self.node.output()
        self.client.close()
        assert code == 0 and 'Traceback' not in out, out[-3000:]


@pytest.fixture(scope='module')
def costmap(tmp_path_factory):
    env = Env(tmp_path_factory.mktemp('fuzz_costmap'), 'costmap_node',
              'params/costmap_node.yaml',
              # the standing INS gives nothing to detect the conventions from: given
              LIMIT + ['--params-file', 'params/simulator.yaml'],
              {'velodyne_1/velodyne_points': (PointCloud2, SENSOR),
               'odometry/filtered_odom': (Odometry, 10)},
              (OccupancyGrid, 'local_costmap'))
    yield env
    env.close()


def _costmap_feed(env):
    def feed(stamp):
        for t in np.arange(stamp - 0.1, stamp + 0.13, 0.02):
            env.pubs['odometry/filtered_odom'].publish(ins_message(t))
        env.client.spin_for(0.2)
        env.pubs['velodyne_1/velodyne_points'].publish(sweep_message(stamp))
    return feed


@fuzz(5)
@given(clouds=st.lists(hostile.hostile_cloud(MAX_POINTS), min_size=1, max_size=5))
def test_costmap_node_survives_hostile_clouds(costmap, clouds):
    costmap.send('velodyne_1/velodyne_points', clouds)
    costmap.answers(_costmap_feed(costmap))


@fuzz(5)
@given(data=st.data())
def test_costmap_node_survives_hostile_ins(costmap, data):
    base = float(next(costmap.stamps))
    messages = data.draw(st.lists(hostile.hostile_odometry(base, 0.5), min_size=1, max_size=5))
    costmap.send('odometry/filtered_odom', messages)
    costmap.answers(_costmap_feed(costmap))


@pytest.fixture(scope='module')
def raw_maps(tmp_path_factory):
    env = Env(tmp_path_factory.mktemp('fuzz_map_raw'), 'map_node', 'params/map_node.yaml',
              LIMIT, {'velodyne_1/velodyne_points': (PointCloud2, SENSOR),
                      'multisense/left/image_rect_color': (Image, SENSOR)},
              (LocalMaps, 'local_maps'))
    yield env
    env.close()


def _raw_feed(env):
    def feed(stamp):
        env.pubs['velodyne_1/velodyne_points'].publish(sweep_message(stamp))
    return feed


@fuzz(5)
@given(data=st.data())
def test_map_node_survives_hostile_images(raw_maps, data):
    now = float(next(raw_maps.stamps))
    images = data.draw(st.lists(st.one_of(hostile.hostile_image(now, 0.2),
                                          hostile.valid_image(now)), min_size=1, max_size=4))
    raw_maps.send('multisense/left/image_rect_color', images)
    raw_maps.answers(_raw_feed(raw_maps))


@fuzz(5)
@given(clouds=st.lists(hostile.hostile_cloud(MAX_POINTS), min_size=1, max_size=5))
def test_map_node_survives_hostile_clouds(raw_maps, clouds):
    raw_maps.send('velodyne_1/velodyne_points', clouds)
    raw_maps.answers(_raw_feed(raw_maps))


@pytest.fixture(scope='module')
def registered_maps(tmp_path_factory):
    env = Env(tmp_path_factory.mktemp('fuzz_map_registered'), 'map_node',
              'params/map_node.yaml', LIMIT + ['-p', 'use_registered_points:=true'],
              {'kiss/registered_points': (PointCloud2, SENSOR),
               'kiss/odometry': (Odometry, 10)},
              (LocalMaps, 'local_maps'))
    yield env
    env.close()


def _registered_feed(env):
    points, _ = ms.static_scan(SCENE, MOUNT, azimuths=300)
    world = ms.sensor_to_world(points.astype(float), MOUNT).astype(np.float32)
    position, quaternion = tf.pose_to_arrays(np.eye(4))

    def feed(stamp):
        env.pubs['kiss/odometry'].publish(msgs.numpy_to_odometry(msgs.OdometryData(
            stamp, position, quaternion, np.zeros(3), np.zeros(3), 'odom', 'vehicle')))
        env.pubs['kiss/registered_points'].publish(msgs.arrays_to_pointcloud2(
            {'x': world[:, 0], 'y': world[:, 1], 'z': world[:, 2]},
            msgs.make_header(stamp, 'odom'), layout=msgs.VELODYNE_FIELDS[:3]))
    return feed


@fuzz(4)
@given(clouds=st.lists(hostile.hostile_cloud(MAX_POINTS), min_size=1, max_size=5))
def test_map_node_survives_hostile_registered_clouds(registered_maps, clouds):
    registered_maps.send('kiss/registered_points', clouds)
    registered_maps.answers(_registered_feed(registered_maps))


@fuzz(4)
@given(data=st.data())
def test_map_node_survives_hostile_kiss_odometry(registered_maps, data):
    base = float(next(registered_maps.stamps))
    messages = data.draw(st.lists(hostile.hostile_odometry(base, 0.5), min_size=1, max_size=5))
    registered_maps.send('kiss/odometry', messages)
    registered_maps.answers(_registered_feed(registered_maps))
