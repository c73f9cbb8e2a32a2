"""tools/from_rest_seeds.py runs the from-rest case and reports each run."""

import json

from helpers.scripts import load_tool

tool = load_tool('from_rest_seeds')


def test_it_reports_each_run_of_the_kbm(tmp_path, capsys):
    out = tmp_path / 'runs.json'
    assert tool.main(['--model', 'models/kbm.pt', '--samples', '64', '--seeds', '0', '1',
                      '--json', str(out)]) == 0
    rows = json.loads(out.read_text())
    assert [(r['samples'], r['seed']) for r in rows] == [(64, 0), (64, 1)]
    for r in rows:  # the KBM arrives (7.5-8 s at 256 and 2048 samples)
        assert r['status'] == 'DONE' and r['closest_m'] < 1.0 and r['sim_s'] < 15.0, r
    assert capsys.readouterr().out.count('models/kbm.pt K=64') == 2
    assert tool.main(['--model', 'models/kbm.pt', '--samples', '64', '--limit', '3',
                      '--json', str(out)]) == 0
    run, = json.loads(out.read_text())  # stopped at 3 s: on its way, not there yet
    assert run['sim_s'] == 3.0 and run['status'] == 'OK' and run['closest_m'] > 1.0, run


def test_it_traces_a_run_every_second(capsys):  # (--switch-fractions empty: parsed)
    assert tool.main(['--model', 'models/kbm.pt', '--samples', '64', '--limit', '2',
                      '--switch-fractions', '--trace']) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if 't=' in line]
    assert [line.split('s xy')[0].strip() for line in lines] == ['t=  0.0', 't=  1.0']
    assert 'plan at +1 s' in lines[0] and 'm apart' in lines[0]
    assert 'plan at +1 s' not in lines[1]  # no truth 1 s after the last second
