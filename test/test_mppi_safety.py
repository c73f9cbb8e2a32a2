"""mppi_node stops the vehicle on every exit and drops solves over their budget (real process)."""

import os
import signal

from fuzz_env import MppiEnv
from piaug_msgs.msg import MPPIStatus
import pytest


def _driving(env):
    env.wait_ok()
    assert env.client.spin_until(
        lambda: env.cmds and env.cmds[-1].twist.linear.x > 0 or not env.node.alive(), 20), \
        env.tail()


@pytest.mark.parametrize('sig', ['SIGTERM', 'SIGINT'])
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
