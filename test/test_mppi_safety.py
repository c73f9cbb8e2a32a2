"""mppi_node stops the vehicle on every exit and drops solves over their budget (real process)."""

import os
import signal
import time

from fuzz_env import MppiEnv, PARAMS, WAYPOINTS
from helpers import hostile
from nav_msgs.msg import Path
from piaug_msgs.msg import MPPIStatus
import pytest
import ros_harness
from std_msgs.msg import Float32

from piaug_nav.ros import msgs


def _driving(env):
    env.wait_ok()
    assert env.client.spin_until(
        lambda: env.cmds and env.cmds[-1].twist.linear.x > 0 or not env.node.alive(), 20), \
        env.tail()


@pytest.mark.parametrize('sig', ['SIGTERM', 'SIGINT', 'SIGHUP', 'SIGQUIT'])
def test_a_signal_publishes_throttle_0_and_stopped_before_the_node_goes(tmp_path, sig):
    env = MppiEnv(tmp_path)
    try:
        _driving(env)
        os.killpg(env.node.popen.pid, getattr(signal, sig))
        assert env.node.wait(30) == 0, env.tail()
        assert env.client.spin_until(
            lambda: env.statuses[-1].status == MPPIStatus.STOPPED, 10), env.tail()
        last = env.statuses[-1]
        assert sig in last.reason and 'exiting' in last.reason
        assert env.cmds[-1].twist.linear.x == 0.0  # the last word on /cmd is a stop
        env.check_commands()
        assert 'Traceback' not in env.node.output()
    finally:
        env.close()


def test_a_signal_while_the_node_is_built_ends_it_with_one_line(tmp_path):
    """A model that loads for long: SIGTERM ends the start-up at once and says so."""
    cmd = ros_harness.executable('test/helpers/faulty_mppi.py') + [
        '--slow-start', '60', '--ros-args', '--params-file', str(ros_harness.REPO / PARAMS)]
    node = ros_harness.NodeProcess(cmd, tmp_path / 'mppi_node.log')
    try:
        deadline = time.monotonic() + 30
        while 'injected fault: slow start' not in node.output() and node.alive() \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        assert 'injected fault: slow start' in node.output(), node.output()
        os.killpg(node.popen.pid, signal.SIGTERM)
        assert node.wait(10) == 0  # not the 60 s of the load
        out = node.output()
        assert 'SIGTERM received while starting: stopped before the first callback' in out
        assert 'Traceback' not in out
    finally:
        node.stop()


def _in_slow_callback(tmp_path, seconds: float) -> MppiEnv:
    """Return an MppiEnv whose node is inside a steering callback of ``seconds`` s of sleep."""
    env = MppiEnv(tmp_path, cmd=ros_harness.executable('test/helpers/faulty_mppi.py')
                  + ['--slow-steering', '0.375', '--slow-seconds', str(seconds)])
    try:
        _driving(env)
        env.pubs['steering'].publish(Float32(data=0.375))
        assert env.client.spin_until(
            lambda: 'slow steering callback started' in env.node.output(), 10), env.tail()
    except BaseException:
        env.close()
        raise
    return env


def test_a_signal_during_a_callback_lets_it_end_then_stops(tmp_path):
    """A signal never interrupts a callback half-way: it ends, then the stop is published.

    Until 2026-12-24 the handler raised inside whatever ran (a callback, rclpy's executor);
    once in CI a node then never exited after SIGHUP. test/helpers/faulty_mppi.py: the
    steering callback takes 2 s on the value 0.375.
    """
    with _in_slow_callback(tmp_path, 2) as env:
        os.killpg(env.node.popen.pid, signal.SIGTERM)
        assert env.node.wait(30) == 0, env.tail()
        out = env.node.output()
        ended, stopped = out.find('slow steering callback ended'), out.find('node exiting')
        assert 0 <= ended < stopped, out[-2000:]
        assert env.client.spin_until(
            lambda: env.statuses[-1].status == MPPIStatus.STOPPED, 10), env.tail()
        assert env.cmds[-1].twist.linear.x == 0.0
        assert 'Traceback' not in out


def test_the_watchdog_stops_the_vehicle_while_a_callback_holds_the_executor(tmp_path):
    """The executor busy in one callback (3 s here) also holds the watchdog's timer.

    Outside audit 2026-12-25: a 45 MB local map held it 0.8-1.0 s with throttle 0.84 in force.
    The watchdog's thread sees the odometry go stale (none is read meanwhile) and stops the
    vehicle before the callback ends.
    """
    with _in_slow_callback(tmp_path, 3) as env:
        first = len(env.cmds)
        assert env.client.spin_until(
            lambda: any(c.twist.linear.x == 0.0 for c in env.cmds[first:])
            or 'slow steering callback ended' in env.node.output(), 15), env.tail()
        assert 'slow steering callback ended' not in env.node.output(), \
            'no stop while the callback held the executor'
        env.more_statuses(1)
        held = [s for s in env.statuses if 'odometry' in s.reason
                and s.status == MPPIStatus.STALE_INPUT]
        assert held, [s.reason for s in env.statuses[-5:]]
        assert env.client.spin_until(
            lambda: 'slow steering callback ended' in env.node.output(), 15), env.tail()
        env.wait_ok()
        env.check_commands()


def test_a_second_signal_ends_a_callback_that_does_not_return_and_still_stops(tmp_path):
    """Ctrl-C twice: a callback that hangs (60 s here) does not keep the node from stopping."""
    with _in_slow_callback(tmp_path, 60) as env:
        os.killpg(env.node.popen.pid, signal.SIGINT)
        env.client.spin_for(1.0)
        assert env.node.alive()  # the first waits for the callback
        os.killpg(env.node.popen.pid, signal.SIGINT)
        assert env.node.wait(30) == 0, env.tail()
        assert env.client.spin_until(
            lambda: env.statuses[-1].status == MPPIStatus.STOPPED, 10), env.tail()
        assert 'SIGINT received again while a callback ran' in env.statuses[-1].reason
        assert env.cmds[-1].twist.linear.x == 0.0
        out = env.node.output()
        assert 'slow steering callback ended' not in out and 'Traceback' not in out


def test_a_callback_that_raises_stops_the_vehicle_and_the_node_drives_on(tmp_path):
    """An unforeseen exception in a callback: throttle 0 and STOPPED with the reason.

    Logged once, the node alive, driving again on the next tick (test/helpers/faulty_mppi.py:
    the steering callback raises RuntimeError on the value 0.625).
    """
    with MppiEnv(tmp_path, cmd=ros_harness.executable('test/helpers/faulty_mppi.py')
                 + ['--raise-on-steering', '0.625']) as env:
        _driving(env)
        first_cmd, first_status = len(env.cmds), len(env.statuses)
        env.pubs['steering'].publish(Float32(data=0.625))
        reason = 'steering callback raised RuntimeError'

        def stopped():
            return any(s.status == MPPIStatus.STOPPED and reason in s.reason
                       for s in env.statuses[first_status:])
        assert env.client.spin_until(stopped, 10), env.tail()
        at = next(i for i, s in enumerate(env.statuses[first_status:], first_status)
                  if s.status == MPPIStatus.STOPPED)
        stamp = env.statuses[at].header.stamp
        assert any(c.header.stamp == stamp and c.twist.linear.x == 0.0
                   for c in env.cmds[first_cmd:]), 'no throttle-0 /cmd with the STOPPED status'
        env.wait_ok()  # the next tick decides as before
        assert env.node.alive()
        errors = [line for line in env.node.output().splitlines() if '[ERROR]' in line]
        assert len(errors) == 1 and reason in errors[0] and 'contained' in errors[0], errors
        assert 'Traceback' not in env.node.output()
        env.check_commands()


def test_a_malformed_parameter_request_does_not_stop_the_vehicle(tmp_path):
    """A set_parameters request rclpy cannot read is logged, not a reason to stop.

    Parameter type 255 raises in rclpy's own service before any callback of ours; until
    2026-12-24 each such request stopped the vehicle for a tick.
    """
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import SetParameters
    with MppiEnv(tmp_path) as env:
        _driving(env)
        cli = env.client.node.create_client(SetParameters, '/mppi_node/set_parameters')
        assert cli.wait_for_service(timeout_sec=10)
        first = len(env.statuses)
        for _ in range(3):
            cli.call_async(SetParameters.Request(parameters=[
                Parameter(name='odom_timeout', value=ParameterValue(type=255))]))
            env.client.spin_for(0.3)
        assert env.client.spin_until(
            lambda: 'malformed parameter request' in env.node.output(), 10), env.tail()
        env.more_statuses()
        assert not any(s.status == MPPIStatus.STOPPED for s in env.statuses[first:]), \
            [s.reason for s in env.statuses[first:] if s.status == MPPIStatus.STOPPED]
        assert env.ok() and env.node.alive(), env.tail()
        env.check_commands()


def test_a_parameter_request_of_200000_names_is_refused_and_the_node_drives_on(tmp_path):
    """One huge request must not hold the executor (outside audit 2026-12-25: 5-8 s, no stop).

    Refused before rclpy reads the names: an empty answer and one warning; an ordinary request
    is answered as before.
    """
    from rcl_interfaces.srv import GetParameters
    with MppiEnv(tmp_path) as env:
        _driving(env)
        cli = env.client.node.create_client(GetParameters, '/mppi_node/get_parameters')
        assert cli.wait_for_service(timeout_sec=10)
        huge = cli.call_async(GetParameters.Request(names=['mppi.num_samples'] * 200000))
        assert env.client.spin_until(huge.done, 30), env.tail()
        assert list(huge.result().values) == []
        assert env.client.spin_until(
            lambda: 'a request of 200000 names refused (at most 1024)' in env.node.output(),
            10), env.tail()
        one = cli.call_async(GetParameters.Request(names=['mppi.num_samples'] * 1024))
        assert env.client.spin_until(one.done, 30), env.tail()
        assert [v.integer_value for v in one.result().values] == [
            128] * 1024  # test/params/mppi_test.yaml
        assert env.ok() and env.node.alive(), env.tail()
        env.check_commands()


def test_a_second_publisher_on_cmd_is_warned_about(tmp_path):
    """Another controller (or a second mppi_node of the same name) on /cmd: a warning."""
    from geometry_msgs.msg import TwistStamped
    with MppiEnv(tmp_path) as env:
        _driving(env)
        assert 'other publisher' not in env.node.output()
        env.client.node.create_publisher(TwistStamped, 'cmd', 10)
        assert env.client.spin_until(
            lambda: '1 other publisher(s) on /cmd' in env.node.output(), 10), env.tail()
        assert env.node.alive()


def test_a_republished_mission_keeps_its_progress_and_a_volatile_one_is_heard(tmp_path):
    """The same Path again keeps the mission's progress; a volatile publisher is heard.

    Every Path restarted the mission from its first waypoint, turning the vehicle back when
    the same mission came again (waypoint_publisher's republish_period, a planner that
    repeats it). A volatile publisher (`ros2 topic pub`'s default QoS) never matched the
    latched subscription alone.
    """
    with MppiEnv(tmp_path) as env:
        _driving(env)
        assert env.node.output().count('new mission') == 1, env.tail()  # both subscriptions
        env.waypoints.publish(msgs.numpy_to_path(WAYPOINTS, header=msgs.make_header(1.0, 'odom')))
        assert env.client.spin_until(
            lambda: 'the same 2 waypoints again: progress kept' in env.node.output(), 10)
        assert env.node.output().count('new mission') == 1
        volatile = env.client.node.create_publisher(Path, 'waypoints', 10)
        other = WAYPOINTS + [[0.0, 5.0], [0.0, 5.0]]

        def heard():
            return env.node.output().count('new mission') == 2
        for _ in range(50):  # until the volatile publisher has matched
            volatile.publish(msgs.numpy_to_path(other, header=msgs.make_header(2.0, 'odom')))
            if env.client.spin_until(heard, 0.2):
                break
        assert heard(), env.tail()
        env.wait_ok()
        env.check_commands()


def test_a_solve_over_budget_is_dropped_and_never_drives(tmp_path):
    env = MppiEnv(tmp_path, ros_args=['-p', 'solve_budget:=0.0001'])  # every solve is late
    try:
        assert env.client.spin_until(
            lambda: sum('over' in s.reason and 'budget' in s.reason for s in env.statuses) >= 5
            or not env.node.alive(), 30), env.tail()
        assert env.node.alive()
        assert env.cmds, 'the watchdog and the dropped solves publish throttle 0'
        assert max(c.twist.linear.x for c in env.cmds) == 0.0
        assert not any(s.status == MPPIStatus.OK for s in env.statuses)
        env.check_commands()
    finally:
        env.close()


@pytest.mark.parametrize('poison', ['frame', 'jump'])
def test_stray_first_odometry_does_not_lock_the_controller_out(tmp_path, poison):
    """Stray odometry before the real feed (another frame, 9e4 m away) is not kept for good.

    It became the reference that every valid message was measured against: the frame held
    until a restart, the jump check for 2250 s. Now a stale frame gives way and a
    relocation that holds for 1 s is taken; status is OK again, the node says why.
    """
    env = MppiEnv(tmp_path)
    try:
        env.feeding.discard('odometry')
        pub = env.pubs['odometry']

        def taken() -> bool:  # a status after a stray message: it waits no more for odometry
            if not env.statuses:
                return False
            return 'odometry' not in env.statuses[-1].reason.partition('waiting for ')[2]

        sent = 0
        while not taken() and sent < 400:  # until the node has taken one (discovery)
            stray = (hostile.odometry(time.time(), frame='map') if poison == 'frame' else
                     hostile.odometry(time.time(), position=(9e4, 0.0, 0.0)))
            pub.publish(stray)
            sent += 1
            env.client.spin_until(lambda: False, 0.05)
        assert taken(), env.tail()
        env.feeding.add('odometry')  # the valid feed: frame odom, at the origin
        said = 'odometry frame changed to' if poison == 'frame' else 'odometry relocated'
        assert env.client.spin_until(lambda: said in env.node.output(), 30), env.tail()
        rejected = 'odometry frame changed:' if poison == 'frame' else 'odometry position jump'
        assert rejected in env.node.output()  # the stray ones were the reference at first
        start = len(env.statuses)
        assert env.client.spin_until(lambda: len(env.statuses) > start + 5, 10), env.tail()
        assert env.ok(), env.tail()  # on the valid feed now
        env.check_commands()
    finally:
        env.close()


def test_waypoints_of_another_frame_are_not_driven_to(tmp_path):
    """A mission in 'map' while the odometry is in 'odom': throttle 0 with the reason."""
    env = MppiEnv(tmp_path)
    try:
        _driving(env)
        env.waypoints.publish(msgs.numpy_to_path(WAYPOINTS, header=msgs.make_header(0, 'map')))
        first = len(env.cmds)
        assert env.client.spin_until(lambda: any(
            "waypoints in frame 'map', odometry in 'odom'" in s.reason
            for s in env.statuses[-3:]), 20), env.tail()
        assert env.statuses[-1].status == MPPIStatus.STALE_INPUT
        start = len(env.cmds)
        assert env.client.spin_until(lambda: len(env.cmds) > start + 3, 10), env.tail()
        assert all(c.twist.linear.x == 0.0 for c in env.cmds[start:])
        env.waypoints.publish(msgs.numpy_to_path(WAYPOINTS, header=msgs.make_header(0, 'odom')))
        env.wait_ok()
        env.check_commands(first)
    finally:
        env.close()
