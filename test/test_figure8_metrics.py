"""Figure-8 metrics, config, course and plot, on synthetic trajectories (no ROS)."""

import dataclasses
import math

import numpy as np
import pytest

from piaug_nav.tools.experiments import figure8 as f8, metrics as mt
from piaug_nav.tools.experiments.plot import plot_runs


def circle_drive(speed=4.0, radius=10.0, dt=0.01, laps=1.0, collision_at=None):
    """Return the truth of a drive on the left lobe of the figure-8 (centre (0, R))."""
    t = np.arange(0.0, laps * 2 * math.pi * radius / speed, dt)
    phi = -math.pi / 2 + speed * t / radius
    truth = {'t': t, 'x': radius * np.cos(phi), 'y': radius + radius * np.sin(phi),
             'vx': np.full(len(t), speed), 'collision': np.zeros(len(t))}
    if collision_at is not None:
        truth['collision'][int(collision_at / dt):] = 1.0
    return truth


def lobe_waypoints(radius=10.0, n=6):
    phi = -math.pi / 2 + 2 * math.pi * np.arange(n + 1) / n
    return np.column_stack([radius * np.cos(phi), radius + radius * np.sin(phi), 0 * phi])


def test_a_clean_lap_is_a_success_with_the_mean_speed_between_goal_1_and_the_last_goal():
    wps = lobe_waypoints()
    course = f8.course_line(f8.Figure8Config())
    m = mt.run_metrics(circle_drive(), wps, 1.0, course, time_limit=60.0)
    assert m.success and m.reason == '' and m.goals_reached == len(wps)
    assert m.mean_speed == pytest.approx(4.0) and m.max_deviation < 0.05
    times = np.array(m.goal_times)
    assert times[0] == 0.0 and (np.diff(times) > 0).all()
    assert m.lap_time == pytest.approx(times[-2] - times[1])


def test_mean_speed_excludes_acceleration_and_deceleration():
    truth = circle_drive()
    t = truth['t']
    truth['vx'] = np.where(t < 2.0, 1.0, np.where(t > 13.5, 0.5, 6.0))  # slow start and end
    wps = lobe_waypoints()
    times = mt.goal_times(t, np.column_stack([truth['x'], truth['y']]), wps, np.ones(7))
    assert times[1] > 2.0 and times[-2] < 13.5
    m = mt.run_metrics(truth, wps, 1.0, f8.course_line(f8.Figure8Config()), 60.0)
    assert m.mean_speed == pytest.approx(6.0)


def test_failures_are_named():
    wps = lobe_waypoints()
    course = f8.course_line(f8.Figure8Config())
    half = mt.run_metrics(circle_drive(laps=0.5), wps, 1.0, course, 60.0)
    assert not half.success and 'not reached' in half.reason and half.goals_reached == 4
    late = mt.run_metrics(circle_drive(), wps, 1.0, course, time_limit=5.0)
    assert not late.success and 'limit' in late.reason
    crash = mt.run_metrics(circle_drive(collision_at=2.0), wps, 1.0, course, 60.0)
    assert not crash.success and crash.collision and 'collision' in crash.reason
    out_of_order = wps[[0, 2, 1, 3, 4, 5, 6]]
    assert not mt.run_metrics(circle_drive(), out_of_order, 1.0, course, 60.0).success


def test_deviation_from_the_course_line():
    course = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    d = mt.course_distance(np.array([[5.0, 1.0], [5.0, 5.0], [-3.0, 0.0]]), course)
    assert d == pytest.approx([1.0, 5.0, 3.0])


def test_course_is_the_paper_figure8_and_can_be_shortened():
    full = f8.course(f8.Figure8Config())
    assert len(full) == 13 and np.allclose(full.positions[0], 0) and np.allclose(
        full.positions[-1], 0, atol=1e-9)
    steps = np.linalg.norm(np.diff(full.positions[:, :2], axis=0), axis=1)
    assert steps == pytest.approx(np.full(12, 10.0))
    short = f8.course(f8.Figure8Config(waypoints=4, goal_radius=1.0))
    assert len(short) == 4 and (short.radius == 1.0).all()
    with pytest.raises(ValueError):
        f8.Figure8Config(waypoints=1)
    with pytest.raises(ValueError):
        f8.Figure8Config(goal_radius=0.0)


def test_summary_counts_successes_and_averages_only_successful_speeds(tmp_path):
    wps = lobe_waypoints()
    course = f8.course_line(f8.Figure8Config())
    good = mt.run_metrics(circle_drive(speed=4.0), wps, 1.0, course, 60.0)
    bad = mt.run_metrics(circle_drive(speed=2.0, laps=0.5), wps, 1.0, course, 60.0)
    results = [f8.RunResult('kbm', 4.0, k, m, np.zeros((0, 2)), tmp_path, 10.0, {}, '')
               for k, m in enumerate([good, bad, good])]
    row, = f8.summarise(results)
    assert row['successes'] == 2 and row['runs'] == 3 and row['mean_speed'] == pytest.approx(4.0)


def test_plot_is_a_png(tmp_path):
    cfg = f8.Figure8Config()
    wps = f8.course(cfg)
    truth = circle_drive()
    path = plot_runs(tmp_path / 'p.png', 'test', f8.course_line(cfg), wps.positions,
                     wps.radius, [np.column_stack([truth['x'], truth['y']])], ['run 1'])
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and path.stat().st_size > 10_000


def test_stand_stills_with_goals_left_are_counted_and_a_final_one_is_flagged():
    t = np.arange(0.0, 20.0, 0.01)
    speed = np.full(len(t), 3.0)
    speed[(t >= 2.0) & (t < 4.0)] = 0.1  # 2 s: too short
    speed[(t >= 6.0) & (t < 10.0)] = 0.0  # 4 s: one
    assert mt.stand_stills(t, speed, until=np.inf) == (1, False)
    speed[t >= 15.0] = 0.05  # to the end: 5 s, ends standing still
    assert mt.stand_stills(t, speed, until=np.inf) == (2, True)
    assert mt.stand_stills(t, speed, until=8.0) == (0, False)  # goals done at 8 s: none
    assert mt.stand_stills(t[:0], speed[:0], until=np.inf) == (0, False)


def test_a_finished_run_is_read_back_instead_of_run_again(tmp_path, monkeypatch):
    import json
    cfg = f8.Figure8Config(waypoints=3, goal_radius=4.0, runs=1)
    wps = f8.course(cfg)
    t = np.linspace(0.0, 10.0, 1001)  # a straight line through the three waypoints
    p = wps.positions[:, :2]
    x = np.interp(t, [0.0, 5.0, 10.0], p[:, 0])
    y = np.interp(t, [0.0, 5.0, 10.0], p[:, 1])
    run_dir = tmp_path / 'kbm_r4' / 'run1'
    run_dir.mkdir(parents=True)
    np.savez(run_dir / 'truth.npz', t=t, x=x, y=y, vx=np.full(len(t), 2.0),
             collision=np.zeros(len(t)), info=json.dumps({'mode': 'lockstep'}))
    assert f8.finished('models/kbm.pt', cfg, run_dir, 0) is None  # no result file yet
    (run_dir / f8.RESULT_FILE).write_text(json.dumps(
        {'wall_seconds': 12.5, 'error': '', 'info': {'mode': 'lockstep'},
         'settings': f8.run_settings('models/kbm.pt', cfg)}))

    def never(*args, **kwargs):
        raise AssertionError('a finished run was run again')
    monkeypatch.setattr(f8, 'run_once', never)
    monkeypatch.setattr(f8, 'plot_runs', lambda path, *a, **k: path)
    r, = f8.run_experiment(['models/kbm.pt'], [4.0], cfg, tmp_path, resume=True,
                           progress=lambda line: None)
    assert r.metrics.success and r.wall_seconds == 12.5 and r.info == {'mode': 'lockstep'}
    assert r.run_dir == run_dir.resolve() and r.metrics.goals_reached == 3

    # saved with its settings: read back only under the same ones (--resume never mixes a
    # run of another --max-speed, model file or params file into the table)
    settings = f8.run_settings('models/kbm.pt', cfg, 'params/figure8.yaml')
    (run_dir / f8.RESULT_FILE).write_text(json.dumps(
        {'wall_seconds': 12.5, 'error': '', 'info': {}, 'settings': settings}))
    lines = []
    assert f8.finished('models/kbm.pt', cfg, run_dir, 0, settings, lines.append) is not None
    for other in (f8.run_settings('models/kbm.pt', dataclasses.replace(cfg, max_speed=2.0),
                                  'params/figure8.yaml'),
                  f8.run_settings('models/piaug.pt', cfg, 'params/figure8.yaml'),
                  f8.run_settings('models/kbm.pt', cfg, 'params/figure8_turn.yaml')):
        assert f8.finished('models/kbm.pt', cfg, run_dir, 0, other, lines.append) is None
    assert len(lines) == 3 and all('made with other settings' in line for line in lines)
    assert '(config)' in lines[0] and 'model' in lines[1] and '(params)' in lines[2]
    (run_dir / f8.RESULT_FILE).write_text(json.dumps(  # an older version's: no settings
        {'wall_seconds': 12.5, 'error': '', 'info': {}}))
    assert f8.finished('models/kbm.pt', cfg, run_dir, 0, settings, lines.append) is None
    assert 'saved without its settings' in lines[-1]
    (run_dir / f8.RESULT_FILE).write_text('{"wall_seconds": 12')  # cut short
    assert f8.finished('models/kbm.pt', cfg, run_dir, 0, settings, lines.append) is None
    assert 'unreadable (JSONDecodeError)' in lines[-1]


def test_a_run_that_did_not_complete_makes_figure8_exit_1(tmp_path, monkeypatch, capsys):
    import argparse

    from piaug_nav.tools.commands import figure8 as command
    wps = lobe_waypoints()
    m = mt.run_metrics(circle_drive(speed=4.0), wps, 1.0, f8.course_line(f8.Figure8Config()),
                       60.0)
    ok = f8.RunResult('kbm', 1.0, 0, m, np.zeros((0, 2)), tmp_path / 'run1', 10.0, {}, '')
    died = ok._replace(index=1, run_dir=tmp_path / 'run2',
                       error='mppi_node died (exit 1)')
    assert f8.run_errors([ok, ok]) == ''
    line = f8.run_errors([ok, died])
    assert line.startswith('1 of 2 runs did not complete') and 'kbm r=1 m run 2' in line
    assert 'mppi_node died (exit 1)' in line and str(tmp_path / 'run2') in line
    assert 'and 1 more' in f8.run_errors([died, died._replace(index=2)])

    for results, code in (([ok, ok], 0), ([ok, died], 1)):
        monkeypatch.setattr(f8, 'run_experiment', lambda *a, results=results, **k: results)
        args = argparse.Namespace(
            model=['models/kbm.pt'], goal_radius=[1.0], max_speed=None, runs=2, out=tmp_path,
            params=['params/figure8.yaml'], waypoints=None, samples=None, time_limit=None,
            seed=None, resume=False, record=False, quiet=True)
        assert command.run(args) == code
        out, err = capsys.readouterr()
        assert (tmp_path / 'figure8.md').is_file() and 'report:' in out
        assert err.strip().splitlines() == ([] if code == 0 else [f'piaug figure8: {line}'])
