"""mppi_node as a real process, fed by a real client: commands, watchdog, mission end."""

import time

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import OccupancyGrid, Odometry, Path
import numpy as np
from piaug_msgs.msg import MPPIStatus
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
import ros_harness
from std_msgs.msg import Float32

from piaug_nav.ros import msgs

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
PARAMS = 'test/params/mppi_test.yaml'
WAYPOINTS = np.array([[15.0, 0.0], [30.0, 5.0]])


class Feeder:
    """Publishes odometry + steering at 20 Hz, a free costmap at 5 Hz and latched waypoints."""

    def __init__(self, client, xy=(0.0, 0.0), waypoints=WAYPOINTS) -> None:
        node = client.node
        self.xy = xy
        self.odom = node.create_publisher(Odometry, 'odometry/filtered_odom', 10)
        self.steer = node.create_publisher(Float32, 'ros_talon/current_position', 10)
        self.costmap = node.create_publisher(OccupancyGrid, 'local_costmap', 10)
        self.waypoints = node.create_publisher(Path, 'waypoints', LATCHED)
        self.waypoints.publish(msgs.numpy_to_path(waypoints, header=msgs.make_header(0, 'odom')))
        self.timers = [node.create_timer(0.05, self.send_odom),
                       node.create_timer(0.2, self.send_costmap)]

    def send_odom(self) -> None:
        data = msgs.OdometryData(time.time(), np.array([*self.xy, 0.0]),
                                 np.array([0.0, 0.0, 0.0, 1.0]), np.array([1.0, 0, 0]),
                                 np.zeros(3), 'odom', 'vehicle')
        self.odom.publish(msgs.numpy_to_odometry(data))
        self.steer.publish(Float32(data=0.0))

    def send_costmap(self) -> None:
        grid = msgs.GridData(np.zeros((200, 200), np.int8), 0.5, np.array([-50.0, -50, 0]),
                             np.array([0.0, 0, 0, 1]), 'odom', time.time())
        self.costmap.publish(msgs.numpy_to_occupancy_grid(grid))

    def stop_odometry(self) -> None:
        self.timers[0].cancel()


def test_commands_at_rate_then_stale_input_then_resume(launch, ros_client):
    node = launch('mppi_node', 'mppi_node', params=PARAMS)
    cmds = ros_client.subscribe(TwistStamped, 'cmd')
    statuses = ros_client.subscribe(MPPIStatus, 'mppi/status')
    ros_client.spin_until(lambda: len(statuses) >= 5, 20)
    assert not cmds, 'a command before all required inputs arrived'
    assert statuses[-1].status == MPPIStatus.STALE_INPUT and 'waiting for' in statuses[-1].reason

    feeder = Feeder(ros_client)
    assert ros_client.spin_until(lambda: len(cmds) >= 3, 20), node.output()
    start = len(cmds)
    t0 = time.monotonic()
    ros_client.spin_for(3.0)
    rate = (len(cmds) - start) / (time.monotonic() - t0)
    assert 5.0 <= rate <= 15.0, f'{rate:.1f} Hz at a configured 10 Hz'
    values = np.array([(c.twist.linear.x, c.twist.angular.z) for c in cmds])
    assert np.isfinite(values).all()
    assert values[:, 0].min() >= 0 and values[:, 0].max() <= 1 and np.abs(values[:, 1]).max() <= 1
    assert values[-5:, 0].max() > 0, 'never asked for throttle towards a waypoint 15 m ahead'
    assert statuses[-1].status == MPPIStatus.OK and statuses[-1].num_samples == 128

    feeder.stop_odometry()
    stopped = time.monotonic()
    assert ros_client.spin_until(
        lambda: statuses[-1].status == MPPIStatus.STALE_INPUT and 'stale' in statuses[-1].reason,
        10)
    elapsed = time.monotonic() - stopped
    assert elapsed < 0.5 + 0.1 + 0.5, f'STALE_INPUT {elapsed:.2f} s after odometry stopped'
    n = len(cmds)
    ros_client.spin_until(lambda: len(cmds) > n, 5)
    assert cmds[-1].twist.linear.x == 0.0

    feeder.timers[0].reset()  # odometry comes back: the controller resumes
    assert ros_client.spin_until(lambda: statuses[-1].status == MPPIStatus.OK, 10)
    assert node.alive()


def test_done_at_the_last_waypoint(launch, ros_client):
    launch('mppi_node', 'mppi_node', params=PARAMS)
    cmds = ros_client.subscribe(TwistStamped, 'cmd')
    statuses = ros_client.subscribe(MPPIStatus, 'mppi/status')
    Feeder(ros_client, xy=(29.0, 5.0), waypoints=WAYPOINTS[1:])  # 1 m from the only waypoint
    assert ros_client.spin_until(
        lambda: statuses and statuses[-1].status == MPPIStatus.DONE and len(cmds) >= 3, 20)
    assert statuses[-1].waypoint_index == 1 and 'last waypoint' in statuses[-1].reason
    assert all(c.twist.linear.x == 0.0 for c in cmds[-3:])


@pytest.mark.parametrize('content,match', [
    (None, 'does not exist'),
    (b'not a model', 'is not a TorchScript model file'),
])
def test_bad_model_file_stops_at_start_up_with_one_line(tmp_path, ros_client, content, match):
    path = tmp_path / 'model.pt'
    if content is not None:
        path.write_bytes(content)
    proc = ros_harness.start_node(ros_client, tmp_path, 'mppi_node', 'mppi_node', wait=False,
                                  params=PARAMS, ros_args=['-p', f'model_path:={path}'])
    assert proc.wait(timeout=60) == 2
    out = proc.output()
    assert match in out and 'Traceback' not in out, out


def test_model_dt_that_disagrees_with_control_rate_stops_at_start_up(tmp_path, ros_client):
    proc = ros_harness.start_node(ros_client, tmp_path, 'mppi_node', 'mppi_node', wait=False,
                                  params=PARAMS, ros_args=['-p', 'control_rate:=20.0'])
    assert proc.wait(timeout=60) == 2
    out = proc.output()
    assert 'has dt 0.1 s but control_rate is 20.0 Hz' in out and 'Traceback' not in out, out
