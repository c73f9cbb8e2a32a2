"""TF and /diagnostics from real node processes, received by a real rclpy subscriber."""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from test_costmap_node import _feed, _feed_ins, _publisher, HERE, INS, LIDAR, SIM
from test_mppi_node import Feeder, PARAMS
from tf2_msgs.msg import TFMessage

from piaug_nav.core.mapping import transforms as tf
from piaug_nav.core.rig import CameraConfig
from piaug_nav.ros import msgs

LATCHED = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
OK, WARN, ERROR = (DiagnosticStatus.OK[0], DiagnosticStatus.WARN[0], DiagnosticStatus.ERROR[0])


def transforms(messages):
    return {(t.header.frame_id, t.child_frame_id): t for m in messages for t in m.transforms}


def pose_of(t) -> np.ndarray:
    p, q = t.transform.translation, t.transform.rotation
    return tf.arrays_to_pose(np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w]))


ODOM_COUNT = 'odometry/filtered_odom count'


def value(status, key):
    return float({kv.key: kv.value for kv in status.values}[key])


def settled(stamped):
    """Return the (status, stamp) pairs since the odometry count stopped growing."""
    final = max(value(s, ODOM_COUNT) for s, _ in stamped) if stamped else None
    return [(s, t) for s, t in stamped if value(s, ODOM_COUNT) == final]


def last_arrival(settled_pairs) -> float:
    status, stamp = settled_pairs[0]
    return stamp - value(status, 'odometry/filtered_odom age s')


def node_status(arrays, name):
    return [s for a in arrays for s in a.status if s.name == name]


@pytest.mark.parametrize('lidar_frame', ['', 'velodyne_1'])
def test_the_mounts_are_on_tf_static_before_any_sweep(launch, ros_client, lidar_frame):
    """No input at all: the camera's mount at once, the lidar's too when its frame is set."""
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml',
                  ros_args=[*SIM] + (['-p', f'lidar_frame:={lidar_frame}'] if lidar_frame
                                     else []))  # '' is the default
    static = ros_client.subscribe(TFMessage, '/tf_static', LATCHED)
    assert ros_client.spin_until(lambda: len(static) >= 1, 10.0), node.output()
    want = {('vehicle', 'multisense/left_camera_optical_frame')}
    assert set(transforms(static)) == (want | {('vehicle', 'velodyne_1')} if lidar_frame
                                       else want)


def test_costmap_node_publishes_tf_and_static_tf(launch, ros_client):
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml',
                  ros_args=SIM)  # the standing INS's conventions are given
    dynamic = ros_client.subscribe(TFMessage, '/tf', 100)
    grids = ros_client.subscribe(OccupancyGrid, 'local_costmap')
    pub, ins_pub = _publisher(ros_client), _publisher(ros_client, Odometry, INS, 10)
    for k in range(2):
        _feed_ins(ros_client, ins_pub, 100.0 + 0.1 * k)
        _feed(ros_client, pub, grids, 100.0 + 0.1 * k, node)
    assert ros_client.spin_until(lambda: len(dynamic) >= 2, 10.0), node.output()
    odom = transforms(dynamic)[('odom', 'vehicle')]
    np.testing.assert_allclose(pose_of(odom), HERE, atol=1e-6)
    assert msgs.stamp_to_sec(odom.header.stamp) == grids[-1].header.stamp.sec + \
        grids[-1].header.stamp.nanosec * 1e-9
    # /tf_static is latched: a subscriber that joins after it was sent still gets it
    static = ros_client.subscribe(TFMessage, '/tf_static', LATCHED)
    assert ros_client.spin_until(lambda: len(static) >= 1, 10.0), node.output()
    got = transforms(static)
    assert set(got) == {('vehicle', 'velodyne_1'),
                        ('vehicle', 'multisense/left_camera_optical_frame')}
    np.testing.assert_allclose(pose_of(got[('vehicle', 'velodyne_1')])[:3, 3], [1.2, 0.0, 2.0])
    cam = pose_of(got[('vehicle', 'multisense/left_camera_optical_frame')])
    np.testing.assert_allclose(cam[:3, 3], [1.6, 0.0, 1.773], atol=1e-9)
    # the optical z axis looks forward and 0.15 rad down (rig.CameraConfig.pitch_down)
    np.testing.assert_allclose(cam[:3, 2], [np.cos(0.15), 0.0, -np.sin(0.15)], atol=1e-6)
    np.testing.assert_allclose(cam[:3, :3], CameraConfig().rotation_vehicle_from_optical(),
                               atol=1e-6)
    assert 'tf2_msgs is not installed' not in node.output()


def test_costmap_node_diagnostics_wait_count_and_drop(launch, ros_client):
    diags = ros_client.subscribe(DiagnosticArray, '/diagnostics')
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml')
    assert ros_client.spin_until(lambda: len(node_status(diags, 'costmap_node')) >= 1, 10.0)
    first = node_status(diags, 'costmap_node')[0]
    assert first.level[0] == WARN
    assert first.message == f'waiting for {LIDAR}; waiting for {INS}'
    pub = _publisher(ros_client, PointCloud2, LIDAR)
    bad = msgs.arrays_to_pointcloud2({'x': np.ones(10), 'y': np.ones(10)},
                                     layout=(('x', np.float32), ('y', np.float32)))
    for _ in range(3):
        pub.publish(bad)
    n = len(node_status(diags, 'costmap_node'))
    assert ros_client.spin_until(lambda: len(node_status(diags, 'costmap_node')) >= n + 2, 10.0)
    values = {kv.key: kv.value for kv in node_status(diags, 'costmap_node')[-1].values}
    assert values[f'{LIDAR} count'] == '3' and values['dropped total'] == '3', values
    assert values['dropped: skipped a malformed cloud'] == '3'
    # the matched endpoint counts (core.discovery): the client's publisher and its
    # /diagnostics reader are the only peers; the costmap has no subscriber here
    assert values[f'/{LIDAR} publishers matched'] == '1', values
    assert values['/local_costmap subscribers matched'] == '0', values
    assert not any(k.startswith(('/diagnostics', '/rosout')) for k in values), values
    assert node.alive()


def test_mppi_diagnostics_error_while_odometry_is_withheld_then_ok(launch, ros_client):
    node = launch('mppi_node', 'mppi_node', params=PARAMS)
    diags = ros_client.subscribe(DiagnosticArray, '/diagnostics')
    mine = lambda: node_status(diags, 'mppi_node')  # noqa: E731
    stamped = lambda: [(s, msgs.stamp_to_sec(a.header.stamp))  # noqa: E731
                       for a in diags for s in a.status if s.name == 'mppi_node']
    feeder = Feeder(ros_client)
    assert ros_client.spin_until(lambda: mine() and mine()[-1].level[0] == OK, 30.0), \
        node.output()
    ok = {kv.key: kv.value for kv in mine()[-1].values}
    assert ok['controller status'] == 'OK' and float(ok['solve ms']) > 0
    assert float(ok['odometry/filtered_odom rate Hz']) > 0  # fed at 20 Hz (load: no bound)
    assert ok['odometry/filtered_odom count'] != '0' and ok['dropped total'] == '0'

    # The fault: odometry withheld. On a loaded machine the node still drains queued
    # messages after the publisher stopped, so the fault starts at the last odometry the node
    # received (its status stamp minus the odometry's age, both the node's clock). The first
    # status stamped one period (1 s) plus the odometry timeout (0.5 s) after it is not OK,
    # and the controller's ERROR with its reason is among the next ones.
    feeder.stop_odometry()
    n = len(mine())
    assert ros_client.spin_until(lambda: len(settled(stamped()[n:])) >= 4, 30.0), \
        [s.message for s in mine()[n:]]
    last = last_arrival(settled(stamped()[n:]))
    fault = [s for s, stamp in stamped()[n:] if stamp >= last + 1.5]
    assert fault[0].level[0] in (WARN, ERROR), (fault[0].level, fault[0].message)
    assert any(s.level[0] == ERROR and s.message.startswith('STALE_INPUT: stale input: '
                                                            'odometry') for s in fault[:3]), \
        [s.message for s in fault]

    feeder.resume_odometry()
    n = len(mine())
    assert ros_client.spin_until(lambda: any(s.level[0] == OK for s in mine()[n:]), 30.0)
    back = [s for s in mine()[n:] if value(s, ODOM_COUNT) > value(fault[-1], ODOM_COUNT)]
    assert OK in [s.level[0] for s in back[:3]], [(s.level, s.message) for s in back]

    bad = Odometry()
    bad.pose.pose.position.x = float('nan')
    bad.pose.pose.orientation.w = 1.0
    dropped = lambda: mine() and value(mine()[-1], 'dropped total') > 0  # noqa: E731
    for _ in range(10):  # best effort (sensor QoS) behind a busy node: resend until counted
        feeder.odom.publish(bad)
        if ros_client.spin_until(dropped, 2.0):
            break
    values = {kv.key: kv.value for kv in mine()[-1].values}
    assert 1 <= int(values.get('dropped: dropped odometry', 0)) <= 10, values
    assert values['dropped: dropped odometry'] == values['dropped total']
    assert node.alive() and 'Traceback' not in node.output()


def test_every_status_has_a_stamp_and_arrives_once_a_second(launch, ros_client):
    """waypoint_publisher: the simplest node; 1 Hz counted against its own stamps."""
    diags = ros_client.subscribe(DiagnosticArray, '/diagnostics')
    node = launch('waypoint_publisher', 'waypoint_publisher',
                  params='params/waypoint_publisher.yaml')
    mine = lambda: node_status(diags, 'waypoint_publisher')  # noqa: E731
    assert ros_client.spin_until(lambda: len(mine()) >= 4, 15.0), node.output()
    stamps = [msgs.stamp_to_sec(a.header.stamp) for a in diags
              if any(s.name == 'waypoint_publisher' for s in a.status)]
    np.testing.assert_allclose(np.diff(stamps), 1.0, atol=0.3)
    assert mine()[-1].level[0] == OK and mine()[-1].message == 'OK'
    assert time.time() > 0 and node.alive()
