"""make demo: model choice with honest fallbacks, the plan it prints, the Makefile target."""

import pathlib
import subprocess

from piaug_nav.tools import demo

REPO = pathlib.Path(__file__).resolve().parent.parent


def test_shipped_models_are_used_when_present(tmp_path):
    for name in ('piaug.pt', 'kbm.pt', 'kbm_lab.pt'):
        (tmp_path / name).write_bytes(b'x')
    choices = demo.choose_models(tmp_path)
    assert [(c.label, c.path.name, c.note) for c in choices] == [
        ('PIAug', 'piaug.pt', ''), ('KBM', 'kbm.pt', '')]


def test_missing_models_fall_back_and_say_so(tmp_path):
    (tmp_path / 'kbm_lab.pt').write_bytes(b'x')
    piaug, kbm = demo.choose_models(tmp_path)
    assert piaug.path is None and 'missing' in piaug.note and 'not run' in piaug.note
    assert kbm.path.name == 'kbm_lab.pt' and 'lab-constant' in kbm.note
    (tmp_path / 'kbm_lab.pt').unlink()
    assert all(c.path is None for c in demo.choose_models(tmp_path))


def test_dry_run_prints_the_plan(capsys):
    assert demo.main(['--dry-run', '--runs', '3']) == 0
    out = capsys.readouterr().out
    assert 'figure-8' in out and 'SIMULATED' in out and '3 run(s)' in out
    assert 'KBM' in out and 'PIAug' in out and 'reports/demo' in out


def test_make_demo_runs_the_demo_module():
    result = subprocess.run(['make', '-n', 'demo', 'DEMO_RUNS=2'], cwd=REPO,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'DEMO_RUNS=2' in result.stdout and '-m piaug_nav.tools.demo' in result.stdout


def test_table_iii_of_the_paper_is_printed_beside_ours():
    from piaug_nav.tools.demo import beside_paper
    rows = [{'model': 'piaug', 'goal_radius': 1.0, 'successes': 2, 'runs': 3,
             'mean_speed': 4.25}, {'model': 'kbm', 'goal_radius': 1.0, 'successes': 0,
                                   'runs': 1, 'mean_speed': float('nan')}]
    text = beside_paper(rows, {'piaug': 'PIAug', 'kbm': 'KBM'})
    assert '| 1 | PIAug | 3 | 3.47 | 2/3 | 4.25 |' in text
    assert '| 1 | KBM | 0 | N/A | 0/1 | N/A |' in text


def test_a_run_that_did_not_complete_makes_the_demo_exit_1(tmp_path, monkeypatch, capsys):
    import numpy as np

    from piaug_nav.tools.experiments import figure8 as f8, metrics as mt
    wps = f8.course(f8.Figure8Config(waypoints=2))
    m = mt.run_metrics({'t': np.zeros(0), 'x': np.zeros(0), 'y': np.zeros(0),
                        'vx': np.zeros(0), 'collision': np.zeros(0)},
                       wps.positions, 1.0, f8.course_line(f8.Figure8Config()), 60.0)
    died = f8.RunResult('piaug', 1.0, 0, m, np.zeros((0, 2)), tmp_path / 'run1', 3.0, {},
                        'sim_node exited with code 1')
    monkeypatch.setattr(f8, 'run_experiment', lambda *a, **k: [died])
    monkeypatch.setattr(f8, 'plot_path', lambda out, model, radius: out / 'p.png')
    assert demo.main(['--out', str(tmp_path), '--runs', '1']) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f'make demo: {f8.run_errors([died])}'
    assert 'sim_node exited with code 1' in err[-1] and (tmp_path / 'figure8.md').is_file()
