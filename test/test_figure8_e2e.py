"""End to end: the real processes in lockstep drive the first figure-8 waypoints (KBM).

sim_node, costmap_node, map_node, mppi_node and monitor_node run as supervised processes
(``piaug_nav.tools.experiments.figure8.run_once``); the shortened course is Start, Goal 1, Goal 2,
Goal 3 (10 m apart). About a minute on two cores.
"""

import pytest

from piaug_nav.tools.experiments import figure8 as f8

pytestmark = pytest.mark.ros  # starts the node graph (real processes)


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    cfg = f8.Figure8Config(waypoints=4, goal_radius=4.0, time_limit=25.0, num_samples=256,
                           wall_limit=300.0)
    return cfg, f8.run_once('models/kbm_lab.pt', cfg, tmp_path_factory.mktemp('f8'), 0,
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
    for name in ('sim_node', 'costmap_node', 'map_node', 'mppi_node', 'monitor_node'):
        assert (r.run_dir / 'logs' / f'{name}.log').is_file()
    assert set(r.info['cpu_seconds']) >= {'sim_node', 'costmap_node', 'map_node', 'mppi_node'}
