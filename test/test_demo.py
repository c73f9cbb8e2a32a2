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
