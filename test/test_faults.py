"""Fault injection on the running closed loop (real processes).

The controller stops on stale inputs (throttle 0, STALE_INPUT), the other processes stay
alive, and it is OK again when the input comes back: costmap_node killed and restarted, the
simulator's odometry withheld for a while. About a minute on two cores.
"""

import math

import pytest

from piaug_nav.tools.experiments.faults import FaultPlan, run_faults

pytestmark = pytest.mark.ros  # starts the node graph (real processes)


@pytest.fixture(scope='module')
def result(tmp_path_factory):
    # The restarted costmap_node takes seconds of wall time to start (imports, DDS
    # discovery), and in lockstep the simulated clock runs faster than real time while the
    # controller only answers STALE_INPUT: leave it plenty of simulated time.
    plan = FaultPlan(outage=(2.5, 3.5), kill_at=5.0, restart_at=7.0, duration=30.0,
                     wall_limit=300.0)
    return run_faults(plan, tmp_path_factory.mktemp('faults'), progress=print)


def test_no_other_process_died(result):
    assert result['error'] == '' and result['deaths'] == [], result


@pytest.mark.parametrize('fault, timeout', [('costmap_node killed', 1.0),
                                            ('odometry outage', 0.5)])
def test_throttle_zero_while_stale_then_ok_again(result, fault, timeout):
    f = result['faults'][fault]
    assert f['stale_after'] <= timeout + 0.3, f  # the watchdog of that input
    assert f['commands_while_stale'] > 0 and f['max_throttle_while_stale'] == 0.0, f
    # OK again after the input is back. The bound is loose: after a restart it includes the
    # new costmap_node's start-up (above), which depends on the machine's load, not on the
    # controller, which resumes on the first fresh costmap.
    assert math.isfinite(f['ok_after_recovery']) and f['ok_after_recovery'] < 20.0, f
