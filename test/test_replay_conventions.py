"""piaug replay finds a bag's conventions before it starts the nodes (replay/run.py)."""

import math

import numpy as np
import pytest

from piaug_nav.core.errors import UserError
from piaug_nav.tools.replay import report as rp
from piaug_nav.tools.replay.run import bag_conventions, odometry_topic, ReplayRun


def _odometry(offset, frame, speed=3.0):
    t = np.arange(0, 6, 0.02)
    heading = 0.4 + 0.2 * t
    p = np.cumsum(speed * 0.02 * np.stack([np.cos(heading), np.sin(heading), 0 * t], 1), 0)
    yaw = heading - offset
    q = np.stack([0 * t, 0 * t, np.sin(yaw / 2), np.cos(yaw / 2)], 1)
    world = speed * np.stack([np.cos(heading), np.sin(heading), 0 * t], 1)
    child = speed * np.tile([math.cos(offset), math.sin(offset), 0.0], (len(t), 1))
    return rp.RecordedOdometry(t, p, yaw, world if frame == 'world' else child), q


def test_a_tartandrive_bag_is_detected_with_the_default_conventions_file(tmp_path):
    odom, q = _odometry(math.pi / 2, 'world')
    run = ReplayRun(bag=str(tmp_path / 'td.bag'), model='m.pt')  # params/tartandrive.yaml
    resolved, detection = bag_conventions(run, tmp_path / 'td.bag', odom, q)
    assert (resolved.twist_frame, resolved.source) == ('world', 'detected')
    assert resolved.heading_offset == pytest.approx(math.pi / 2)
    assert detection.twist.residual_world < 0.1 < 1.0 < detection.twist.residual_child


def test_a_simulator_bag_takes_its_metadata_and_a_still_bag_is_refused(tmp_path):
    odom, q = _odometry(math.pi / 2, 'world')
    (tmp_path / 'sim.yaml').write_text('run:\n  heading_offset: 0.0\n')
    run = ReplayRun(bag=str(tmp_path / 'sim.bag'), model='m.pt')
    resolved, detection = bag_conventions(run, tmp_path / 'sim.bag', odom, q)
    assert resolved == ('child', 0.0, 'simulator metadata') and detection is None
    still = odom._replace(position=np.zeros_like(odom.position))
    with pytest.raises(UserError, match='conventions undecidable.*--conventions'):
        bag_conventions(run, tmp_path / 'other.bag', still, q)


def test_the_odometry_topic_is_the_conventions_files(tmp_path):
    assert odometry_topic(ReplayRun(bag='b.bag', model='m.pt')) == '/odometry/filtered_odom'
    assert odometry_topic(ReplayRun(bag='b.bag', model='m.pt', conventions='')) == \
        '/odometry/filtered_odom'
    own = tmp_path / 'conventions.yaml'
    own.write_text('mppi_node:\n  ros__parameters:\n    topics: {odometry: odom}\n')
    assert odometry_topic(ReplayRun(bag='b.bag', model='m.pt', conventions=str(own))) == '/odom'


def test_the_bags_own_tf_children_decide_whether_costmap_node_publishes_tf(tmp_path):
    """A bag's /tf of other frames keeps costmap_node's TF; one that moves `vehicle` ends it."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import get_typestore, Stores

    from piaug_nav.core.replay.bag import BagSource, ReplayConfig
    from piaug_nav.tools.replay.run import _window_counts, costmap_tf
    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types

    def write(path, child):
        tf = T['tf2_msgs/msg/TFMessage'](transforms=[T['geometry_msgs/msg/TransformStamped'](
            header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
                sec=1, nanosec=0), frame_id='odom'), child_frame_id=child,
            transform=T['geometry_msgs/msg/Transform'](
                translation=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
                rotation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))])
        with Writer(path, version=8) as writer:
            con = writer.add_connection('/tf', 'tf2_msgs/msg/TFMessage', typestore=store)
            for k in range(3):
                writer.write(con, 10 ** 9 * (1 + k),
                             store.serialize_cdr(tf, 'tf2_msgs/msg/TFMessage'))
    for child in ('base_link', 'vehicle'):
        write(tmp_path / child, child)
        source = BagSource(ReplayConfig(bag=str(tmp_path / child)))
        try:
            counts, children = _window_counts(source)
            assert counts == {'/tf': 3} and children == {child}
            assert costmap_tf(children) == (child != 'vehicle')
        finally:
            source.close()
