"""End to end: the real processes in lockstep drive the first figure-8 waypoints (KBM).

sim_node, costmap_node, map_node, mppi_node and monitor_node run as supervised processes
(``piaug_nav.tools.experiments.figure8.run_once``); the shortened course is Start, Goal 1, Goal 2,
Goal 3 (10 m apart). About a minute on two cores.
"""

import numpy as np
import pytest

from piaug_nav.core import records
from piaug_nav.tools.experiments import figure8 as f8

pytestmark = pytest.mark.ros  # starts the node graph (real processes)


CFG = f8.Figure8Config(waypoints=4, goal_radius=4.0, time_limit=25.0, num_samples=256,
                       wall_limit=300.0)


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    return CFG, f8.run_once('models/kbm_lab.pt', CFG, tmp_path_factory.mktemp('f8'), 0,
                            'params/figure8.yaml', progress=print)


def test_reaches_the_first_waypoints_in_order_without_leaving_the_course(run):
    cfg, r = run
    assert r.error == '', r.error
    m = r.metrics
    assert m.goals_reached == 4 and m.success, m
    assert m.max_deviation <= cfg.corridor, f'{m.max_deviation:.1f} m off the course'
    assert not m.collision and m.mean_speed > 1.0
    assert r.info['finished'] == 'mission done'


def test_ran_in_lockstep_through_the_whole_graph(run):
    _, r = run
    assert r.info['mode'] == 'lockstep'
    assert r.info['gates']['controller']['timeouts'] == 0, r.info['gates']
    statuses = f8.status_counts(r.run_dir)
    assert statuses.get('OK', 0) > 20 and statuses.get('DONE', 0) > 0, statuses
    assert statuses['stalls'] == 0 and r.metrics.stand_stills == 0  # monitor's column
    assert statuses['misses'] == 0  # the monitor's column 'missed': 4 m goals, none passed
    for name in ('sim_node', 'costmap_node', 'map_node', 'mppi_node', 'monitor_node'):
        assert (r.run_dir / 'logs' / f'{name}.log').is_file()
    assert set(r.info['cpu_seconds']) >= {'sim_node', 'costmap_node', 'map_node', 'mppi_node'}


def test_the_same_run_again_repeats_exactly(run, tmp_path):
    """Lockstep: the same seeds give the same commands and the same true path, bit for bit.

    Before costmap_node waited for the INS after each sweep (``ins.interpolate``) a sweep's
    poses depended on whether its cloud or the odometry of the same moment came first: the
    first costmap of the same run differed in 62 cells and the path drifted apart.
    """
    _, first = run
    again = f8.run_once('models/kbm_lab.pt', CFG, tmp_path, 0, 'params/figure8.yaml',
                        progress=print)
    assert first.error == again.error == ''
    a, b = (np.load(r.run_dir / 'truth.npz') for r in (first, again))
    for key in ('t', 'x', 'y', 'yaw', 'vx', 'throttle_cmd', 'steer_cmd'):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    # the monitor's records of /cmd (its subscription may match a message later in one run)
    cmds = [records.load_records(r.run_dir / 'records.npz')['/cmd'] for r in (first, again)]
    common, i, j = np.intersect1d(cmds[0].stamp, cmds[1].stamp, return_indices=True)
    assert len(common) > 50 and len(common) >= 0.95 * max(len(c) for c in cmds)
    np.testing.assert_array_equal(cmds[0].values[i], cmds[1].values[j])
