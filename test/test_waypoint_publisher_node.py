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


def test_ros2_param_set_is_refused_with_the_reason(launch, ros_client):
    """Parameters are read at start-up: a runtime set must fail, not be accepted and ignored.

    Every node declares its parameters through ``ros.params.declare_config``; this node
    stands for all of them. A change of ``use_sim_time`` is refused too (a node switched to a
    /clock nobody publishes stopped its watchdog with the last command in force); setting the
    value it has is accepted.
    """
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters
    launch('waypoint_publisher', 'waypoint_publisher', params='params/waypoint_publisher.yaml')
    node = ros_client.node
    setter = node.create_client(SetParameters, '/waypoint_publisher/set_parameters')
    getter = node.create_client(GetParameters, '/waypoint_publisher/get_parameters')
    assert ros_client.spin_until(lambda: setter.service_is_ready() and getter.service_is_ready(),
                                 30.0)

    def call(client, request):
        future = client.call_async(request)
        assert ros_client.spin_until(future.done, 15.0)
        return future.result()
    before = call(getter, GetParameters.Request(names=['waypoint_file'])).values[0].string_value
    value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value='/elsewhere.yaml')
    result, = call(setter, SetParameters.Request(
        parameters=[Parameter(name='waypoint_file', value=value)])).results
    assert not result.successful
    assert 'waypoint_file: read at start-up only; restart waypoint_publisher' in result.reason
    after = call(getter, GetParameters.Request(names=['waypoint_file'])).values[0].string_value
    assert after == before != '/elsewhere.yaml'
    sim_time = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True)
    result, = call(setter, SetParameters.Request(
        parameters=[Parameter(name='use_sim_time', value=sim_time)])).results
    assert not result.successful and 'use_sim_time: read at start-up only' in result.reason
    sim_time = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=False)
    result, = call(setter, SetParameters.Request(
        parameters=[Parameter(name='use_sim_time', value=sim_time)])).results
    assert result.successful
