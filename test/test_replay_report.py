"""The replay report's measures on hand-made records (rates, latency, misses, plan error)."""

import math

import numpy as np
import pytest

from piaug_nav.core.records import TopicRecord
from piaug_nav.tools.replay import report as rp
from piaug_nav.tools.replay.markdown import replay_markdown
from piaug_nav.tools.replay.run import path_waypoints


def record(msgtype, stamp, clock=None, wall=None, values=None, xy=None):
    stamp = np.asarray(stamp, dtype=float)
    clock = stamp if clock is None else np.asarray(clock, dtype=float)
    wall = clock + 100.0 if wall is None else np.asarray(wall, dtype=float)
    values = np.zeros((len(stamp), 0)) if values is None else np.asarray(values, dtype=float)
    return TopicRecord(msgtype, wall, clock, stamp, values,
                       np.zeros((0, 0, 2)) if xy is None else xy)


def test_rates_against_the_bag():
    rec = {'/a': record('x/msg/A', np.arange(0, 10, 0.1)), '/b': record('x/msg/B', [1.0])}
    rates = rp.topic_rates(rec, {'/a': 200}, bag_seconds=10.0)
    assert rates['/a']['received'] == 100 and rates['/a']['delivered'] == 0.5
    assert rates['/a']['rate_bag'] == 10.0 and rates['/a']['rate_wall'] == pytest.approx(10.0)
    assert math.isnan(rates['/b']['rate_wall']) and math.isnan(rates['/b']['delivered'])


def test_latency_from_sensor_stamp_to_command():
    odom = record('nav_msgs/msg/Odometry', np.arange(0, 5, 0.02))
    cloud = record('sensor_msgs/msg/PointCloud2', np.arange(0, 5, 0.1),
                   clock=np.arange(0, 5, 0.1) + 0.1)  # a sweep arrives when complete
    costmap = record('nav_msgs/msg/OccupancyGrid', np.arange(0, 5, 0.1) + 0.05,
                     clock=np.arange(0, 5, 0.1) + 0.35)  # mid-sweep stamp, 0.25 s to map
    ticks = np.arange(1.0, 4.0, 0.1)
    cmd = record('geometry_msgs/msg/TwistStamped', ticks, clock=ticks + 0.04)
    lat = rp.latency(cmd, odom, costmap, cloud)
    assert lat['odometry_to_cmd']['median'] == pytest.approx(0.04, abs=0.021)
    # the costmap available at tick t is the one of the sweep that started at t - 0.4 or so
    assert 0.3 < lat['lidar_to_cmd']['median'] < 0.5
    assert lat['pipeline_wall']['n'] == len(ticks)
    assert 0.2 < lat['pipeline_wall']['median'] < 0.45


def test_control_misses_count_gaps_and_slow_solves():
    stamps = np.concatenate([np.arange(0, 2, 0.1), np.arange(2.5, 3, 0.1)])  # 2.0..2.4 lost
    values = np.zeros((len(stamps), 7))
    values[:, 1] = 50.0  # ms
    values[:3, 1] = 150.0
    status = record('piaug_msgs/msg/MPPIStatus', stamps, values=values)
    c = rp.control_misses(status, rate_hz=10.0, playback_rate=1.0, bag_seconds=3.0)
    assert c['expected_ticks'] == 30 and c['statuses'] == 25 and c['missed_ticks'] == 5
    assert c['over_budget_solves'] == 3
    fast = rp.control_misses(status, rate_hz=10.0, playback_rate=2.0, bag_seconds=3.0)
    assert fast['over_budget_solves'] == 3 and fast['wall_budget_s'] == 0.05


def test_prediction_error_of_a_perfect_and_a_wrong_plan():
    t = np.arange(0, 20, 0.02)
    odom = rp.RecordedOdometry(t, np.column_stack([2.0 * t, 0 * t, 0 * t]), 0 * t,
                               np.column_stack([2.0 + 0 * t, 0 * t, 0 * t]))
    stamps = np.arange(1.0, 10.0, 0.5)
    k = np.arange(1, 51) * 0.1
    perfect = np.stack([np.column_stack([2.0 * (s + k), 0 * k]) for s in stamps])
    plan = record('nav_msgs/msg/Path', stamps, xy=perfect)
    err = rp.prediction_error(plan, odom)
    assert err['1s']['plan']['max'] < 1e-6 and err['5s']['constant_velocity']['max'] < 1e-6
    off = record('nav_msgs/msg/Path', stamps, xy=perfect + np.array([0.0, 1.5]))
    assert rp.prediction_error(off, odom)['2s']['plan']['median'] == pytest.approx(1.5)


def test_waypoints_every_10_m_along_the_recorded_path():
    t = np.arange(0, 30, 0.02)
    odom = rp.RecordedOdometry(t, np.column_stack([t, 0 * t, 0 * t]), 0 * t, np.zeros((len(t), 3)))
    wps = path_waypoints(odom, 10.0, 4.0)
    assert np.allclose(wps.positions[:, 0], [10.0, 20.0, 29.98], atol=0.03)
    assert (wps.radius == 4.0).all()


def test_markdown_mentions_every_section():
    data = {'bag': 'b.bag', 'model': 'm.pt', 'rate': 2.0, 'start': 0.0, 'bag_seconds': 30.0,
            'wall_seconds': 16.0, 'label': 'replay', 'heading_offset': 0.0, 'waypoints': 'w',
            'error': '', 'cpu_seconds': {'mppi_node': 3.0},
            'topics': {'/local_costmap': {'received': 150, 'in_bag': 300, 'delivered': 0.5,
                                          'rate_bag': 5.0, 'rate_wall': 9.0}},
            'latency': {'odometry_to_cmd': {'n': 3, 'median': 0.1, 'p90': 0.2, 'max': 0.3}},
            'control': {}, 'prediction_error': {},
            'replay_node': {'late': 2, 'published': 10, 'skipped': {'/w': 'no type'},
                            'topics': {'/x': {'late': 2, 'published': 10, 'max_late': 0.2}}}}
    text = replay_markdown(data)
    for needle in ('Topic rates', 'latency', '/local_costmap`: 150 of 300 (50 %)',
                   'published `/x` late 2 times', 'not played: `/w`', 'mppi_node 3.0'):
        assert needle in text, needle


def test_replay_and_figure8_user_mistakes_are_one_line_exit_2(tmp_path, capsys):
    from piaug_nav.tools import cli
    assert cli.main(['replay', str(tmp_path / 'nope.bag'), '--model', 'models/kbm_lab.pt',
                     '--out', str(tmp_path / 'out')]) == 2
    assert 'does not exist' in capsys.readouterr().err
    assert cli.main(['replay', str(tmp_path), '--model', 'models/none.pt']) == 2
    assert 'model file' in capsys.readouterr().err
    assert cli.main(['figure8', '--model', 'models/none.pt', '--out', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert 'does not exist' in err and len(err.strip().splitlines()) == 1
    assert cli.main(['figure8', '--model', 'models/kbm_lab.pt', '--waypoints', '1']) == 2
