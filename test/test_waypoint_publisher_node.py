"""waypoint_publisher as a real process: latched Path out; a bad file stops it cleanly."""

from helpers.checks import assert_one_error_line
from nav_msgs.msg import Path
import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
import ros_harness

from piaug_nav.core.geometry import quaternion_to_yaw
from piaug_nav.core.waypoints import load_waypoints
from piaug_nav.ros import msgs

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)


def test_publishes_the_waypoint_file_latched(launch, ros_client):
    node = launch('waypoint_publisher', 'waypoint_publisher',
                  params='params/waypoint_publisher.yaml')
    ros_client.spin_for(0.5)  # subscribe late: transient local must still deliver
    got = ros_client.wait_for_messages(Path, 'waypoints', qos=LATCHED)
    assert got, node.output()
    positions, quaternions = msgs.path_to_numpy(got[0])
    want = load_waypoints(ros_harness.REPO / 'params/waypoints/example.yaml')
    np.testing.assert_allclose(positions, want.positions)
    np.testing.assert_allclose(quaternion_to_yaw(quaternions), want.yaw, atol=1e-12)
    assert got[0].header.frame_id == 'odom'


def test_bad_waypoint_file_exits_2_with_one_line(tmp_path, ros_client):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('- {pose: {x: 1}}\n')
    proc = ros_harness.start_node(
        ros_client, tmp_path, 'waypoint_publisher', 'waypoint_publisher', wait=False,
        ros_args=['-p', f'waypoint_file:={bad}'])
    code = proc.wait(timeout=30)
    line = assert_one_error_line(code, proc.output(), 'needs pose.x and pose.y')
    assert line.startswith('[FATAL]') and 'Traceback' not in line
