"""Fault injection on the running closed loop (real processes).

The controller stops on stale inputs (throttle 0, STALE_INPUT), the other processes stay
alive, and it is OK again when the input comes back: costmap_node killed and restarted, the
simulator's odometry withheld for a while. About a minute on two cores.
"""

import math

import pytest

from piaug_nav.tools.experiments.faults import FaultPlan, run_faults

# The experiment bounds itself (wall_limit 300 s below); pytest-timeout (300 s per test in
# setup.cfg, fixture set-up included) must not cut it short: its 300 s plus 120 s to start
# and stop the processes. Measured 2026-12-17 at load ~1.5 (2 cores): 242 s, 180 s of it the
# simulator waiting out figure8.yaml's 30 s barrier timeout three times per fault; 114 s
# since the experiment takes a silenced party as absent after one missed wait; 44 s since it
# waits sim_node's default 3 s (FaultPlan.barrier_timeout) instead of 30 s.
pytestmark = [pytest.mark.ros,  # starts the node graph (real processes)
              pytest.mark.timeout(420)]


@pytest.fixture(scope='module')
def result(tmp_path_factory):
    # sim_node holds the simulated clock at the restart until the restarted costmap_node is
    # heard on /diagnostics (hold_at), so its start-up costs no simulated time; the kill is
    # landed by the supervisor while the clock runs (recorded 0.1-1.0 s after kill_at, the
    # later on a fast idle machine, where the simulated clock outruns the experiment's
    # polling), so the restart comes 5 s after it: the costmap is stale (1.0 s) before the
    # hold whenever the kill lands within 3.9 s. 14 s after the restart for the recovery
    # (measured 5.6 s after the window, 2026-12-24).
    plan = FaultPlan(outage=(2.5, 3.5), kill_at=5.0, restart_at=10.0, duration=24.0,
                     wall_limit=300.0)
    return run_faults(plan, tmp_path_factory.mktemp('faults'), progress=print)


def test_no_other_process_died(result):
    assert result['error'] == '' and result['deaths'] == [], result


def test_the_cpu_of_every_process_is_reported(result):
    cpu = result['cpu_seconds']  # sim_node's own count, the others' as they were stopped
    assert set(cpu) == {'sim_node', 'costmap_node', 'map_node', 'mppi_node', 'monitor_node'}
    assert all(s > 0 for s in cpu.values()), cpu


# Per fault, in simulated time (lockstep), each bound = the measured value + a stated margin.
# The latencies are measured from the inputs' own messages (piaug_nav/tools/experiments/
# faults.py): ``stale_after`` from the stamp of the silenced input's last message,
# ``ok_after_inputs`` from the arrival of the first message that made every input fresh
# again. The times from the fault window also hold how long the supervisor takes to land the
# kill (the killed costmap_node published a costmap stamped 0.1 s after the sim time the
# kill was recorded at, 2026-12-17) and the restarted node's start-up; they are reported,
# and bounded only by the test that the controller is OK again at all.
BOUNDS = {
    # costmap timeout 1.0 s + one control tick 0.1 s (the watchdog is checked per tick;
    # measured 1.00 in two runs on 2026-12-17, 1.10 and 1.20 from the recorded kill time)
    # + 0.05 s margin (one simulator step).
    'costmap_node killed': {'stale_after': 1.0 + 0.1 + 0.05},
    # odometry timeout 0.5 s + one tick 0.1 s (measured 0.52: the last odometry is stamped
    # 0.02 s before the outage, the watchdog fires on the tick at its start + 0.5) + 0.05 s.
    'odometry outage': {'stale_after': 0.5 + 0.1 + 0.05},
}
# OK again after the odometry outage: on the first control tick after every input is fresh
# (measured 0.05 s after the first fresh costmap's arrival at the monitor); bound: one tick
# 0.1 s + one simulator step 0.05 s (mppi_node's executor runs a ready timer before a ready
# subscription). With INS poses (params/figure8.yaml) costmap_node has no pose during an
# outage, so the costmap is fresh again only 0.25 s after it (measured): that, not the
# controller, made the 0.2-0.3 s from the window's end of the runs before. After the restart
# the arrival at the monitor does not say when mppi_node has the new costmap_node's costmap:
# each subscriber discovers the new publisher on its own, in wall time, while the lockstep
# clock runs (measured: OK 0.10 s after the monitor's first costmap in one run, 1.90 s in
# another, where mppi_node's log still said "costmap stale" meanwhile), so that fault is
# bounded only by being OK again within the run.
OK_AFTER_INPUTS = {'odometry outage': 0.1 + 0.05}


@pytest.mark.parametrize('fault', sorted(BOUNDS))
def test_throttle_zero_while_stale_then_ok_again(result, fault):
    f, bound = result['faults'][fault], BOUNDS[fault]
    assert f['stale_after'] <= bound['stale_after'], f  # the watchdog of that input
    assert f['commands_while_stale'] > 0 and f['max_throttle_while_stale'] == 0.0, f
    assert math.isfinite(f['ok_after_recovery']), f  # OK again after the fault's window
    assert f['ok_after_inputs'] <= OK_AFTER_INPUTS.get(fault, math.inf), f
