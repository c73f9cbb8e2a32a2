"""``piaug bench sim``: a table on stdout and the same rows in a JSON file (no timing checks)."""

import json

from piaug_nav.tools import cli
from piaug_nav.tools.bench import sim


def test_bench_sim_prints_a_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / 'sim.json'
    assert cli.main(['bench', 'sim', '--quick', '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    data = json.loads(out.read_text())
    assert [r['row'] for r in data['rows']] == [name for name, _, _ in sim.ROWS]
    for row in data['rows']:
        assert row['sim_s'] == 1.0 and row['wall_s'] > 0 and row['rtf'] > 0
        assert f'| {row["row"]} |' in printed
    counts = {r['row']: r['messages'] for r in data['rows']}
    assert counts['dynamics'] == 20  # only /cmd at 20 Hz
    assert counts['all sensors'] == counts['all sensors + bag'] > counts['lidar'] > 20
    assert {t['target'].split(' real')[0] for t in data['targets']} == set(sim.TARGETS)
    assert 'load_average_1min' in data['environment']


def test_bench_sim_rejects_a_bad_duration(capsys):
    assert cli.main(['bench', 'sim', '--duration', '0']) == 2
    assert '--duration' in capsys.readouterr().err
