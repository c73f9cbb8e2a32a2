"""piaug evaluate end to end on a tiny dataset: the report files, and user mistakes."""

import json
import subprocess
import sys

from helpers import tiny_bag
from helpers.checks import assert_one_error_line
import pytest

from piaug_nav.tools import cli


@pytest.fixture(scope='module')
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp('eval')
    data = tiny_bag.tiny_dataset(root)
    for method in ('vanilla', 'piaug'):  # untrained networks: plumbing only
        assert cli.main(['export', 'network', '--method', method, '--out',
                         str(root / f'{method}.pt'), '--no-card']) == 0
    assert cli.main(['export', 'kbm', '--out', str(root / 'kbm.pt'), '--no-card']) == 0
    return root, data


def test_report_has_tables_figures_and_json_for_every_horizon(setup):
    root, data = setup
    out = root / 'report'
    models = [str(root / f'{m}.pt') for m in ('kbm', 'vanilla', 'piaug')]
    assert cli.main(['evaluate', '--data', str(data), '--models', *models, '--out', str(out),
                     '--horizon', '5', '10', '--stride', '1', '--quiet']) == 0
    for t in (5, 10):
        for name in (f'domains_T{t}.csv', f'subgroups_T{t}.csv', f'fig4_domains_T{t}.png',
                     f'fig5_kbm_vs_piaug_T{t}.png'):
            assert (out / name).stat().st_size > 0, name
        assert len((out / f'subgroups_T{t}.csv').read_text().splitlines()) == 28
    report = (out / 'report.md').read_text()
    assert 'SIMULATED' not in report  # the tiny bags have no simulator metadata
    assert '| V_low | 48 |' in report  # 2 bags x 24 sequences of 5 steps, all at 2 m/s
    assert 'Horizon T = 10' in report and 'KBM vs PIAug' in report
    summary = json.loads((out / 'results.json').read_text())
    assert summary['horizons']['5']['sequences'] == 48
    low = summary['horizons']['5']['domains'][0]
    assert all(0 <= low[m]['position'] < 100 for m in ('kbm', 'vanilla', 'piaug'))
    assert low['kbm']['position'] != low['piaug']['position']


def test_user_mistakes_exit_2_without_traceback(setup, tmp_path):
    root, data = setup
    (tmp_path / 'bad.pt').write_bytes(b'not a model')
    (tmp_path / 'copy').mkdir()
    (tmp_path / 'copy' / 'kbm.pt').write_bytes((root / 'kbm.pt').read_bytes())
    twice = [str(root / 'kbm.pt'), str(tmp_path / 'copy' / 'kbm.pt')]  # one name in both files
    for models, data_dir, message in (([str(root / 'kbm.pt')], tmp_path, 'not a dataset'),
                                      (twice, data, 'model names must differ, got kbm, kbm'),
                                      ([str(tmp_path / 'bad.pt')], data, 'not a TorchScript'),
                                      ([str(tmp_path / 'none.pt')], data, 'does not exist')):
        result = subprocess.run([sys.executable, '-m', 'piaug_nav', 'evaluate', '--data',
                                 str(data_dir), '--models', *models, '--out',
                                 str(tmp_path / 'r'), '--quiet'], capture_output=True,
                                text=True, timeout=120)
        assert_one_error_line(result.returncode, result.stderr, message)  # corrupt model too
        assert 'Traceback' not in result.stderr
