"""Issue 14: train-vs-eval coverage, the targets of the evaluation report, the scaling study."""

import json
import math
import shutil

from helpers import tiny_bag
import numpy as np
import pytest

from piaug_nav.core.data.dataset import Dataset
from piaug_nav.core.evaluation import coverage
from piaug_nav.core.evaluation.report import targets
from piaug_nav.tools import cli
from piaug_nav.tools.experiments import scaling


@pytest.fixture(scope='module')
def data(tmp_path_factory):
    return tiny_bag.tiny_dataset(tmp_path_factory.mktemp('tiny'))


def _rot(yaw, pitch_up, roll):
    cz, sz, cy, sy = math.cos(yaw), math.sin(yaw), math.cos(-pitch_up), math.sin(-pitch_up)
    cx, sx = math.cos(roll), math.sin(roll)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return rz @ ry @ rx


def test_frame_values_by_hand():
    state = np.zeros((1, 16))
    state[0, 3:9] = _rot(0.7, 0.2, -0.1)[:, :2].reshape(-1)  # r6, row-major (conventions.md)
    state[0, 9], state[0, 14] = -1.5, 0.3
    values = coverage.frame_values(state, np.array([[0.12, -0.4]]))
    assert values['speed'][0] == pytest.approx(1.5)
    assert values['pitch'][0] == pytest.approx(0.2)  # nose up > 0 (Eq. 2c)
    assert values['roll'][0] == pytest.approx(-0.1)
    assert values['yaw_rate'][0] == pytest.approx(0.3)
    assert values['throttle'][0] == pytest.approx(0.12)


def test_coverage_of_a_set_against_itself_and_the_surface_share(data, tmp_path):
    ds = Dataset(data)
    result = coverage.coverage(ds, [ds])
    frames = sum(int(np.asarray(a['valid']).sum()) for a in ds.arrays)
    for entry in result['quantities'].values():
        assert sum(entry['hist']['train']) == frames == entry['stats']['ds']['frames']
        assert entry['stats']['ds']['outside_train'] <= 0.02  # only the 0.5 % tails
    assert result['surfaces']['train'] is None  # the tiny bags have no simulator truth
    for bag in ds.ids:  # give them one: 3 ticks grass, 1 gravel each
        source = json.loads((data / 'bags' / bag / 'meta.json').read_text())['source']['path']
        np.savez(f'{source.rsplit("/", 1)[0]}/{bag}_truth.npz',
                 surface_front=np.array([0, 0, 0, 3]))
    assert coverage.surface_share(ds).tolist() == [0.75, 0.0, 0.0, 0.25]
    text = coverage.markdown(coverage.coverage(ds, [ds]), 'piaug coverage ...')
    assert '| train | 75.0 % | 0.0 % | 0.0 % | 25.0 % |' in text
    # a damaged sidecar or a meta.json without its source: no truth, not a traceback
    np.savez(f'{source.rsplit("/", 1)[0]}/{bag}_truth.npz', other=np.zeros(1))
    assert coverage.surface_share(ds) is None
    meta = data / 'bags' / bag / 'meta.json'
    saved = meta.read_text()
    try:
        meta.write_text('{}')
        assert coverage.surface_share(ds) is None
    finally:
        meta.write_text(saved)


def test_coverage_cli_writes_png_table_json(data, tmp_path):
    out = tmp_path / 'cov'
    assert cli.main(['coverage', '--train', str(data), '--eval', str(data), '--out',
                     str(out)]) == 0
    assert (out / 'coverage.png').read_bytes()[:4] == b'\x89PNG'
    assert 'speed (m/s)' in (out / 'coverage.md').read_text()
    assert set(json.loads((out / 'coverage.json').read_text())['quantities']) == set(
        coverage.QUANTITIES)
    assert cli.main(['coverage', '--train', str(data), '--eval', str(tmp_path), '--out',
                     str(out)]) == 2


def _domain(name, **position):
    return {'domain': name, 'n': 10, **{m: {'position': v} for m, v in position.items()}}


def test_targets_by_hand():
    names = {'kbm': 'kbm', 'vanilla': 'vanilla', 'pinn': 'pinn', 'piaug': 'piaug'}
    domains = [_domain('V_low', kbm=1.0, vanilla=1.0, pinn=1.0, piaug=1.0),
               _domain('V_med', kbm=1.0, vanilla=2.0, pinn=1.0, piaug=1.05),
               _domain('V_high', kbm=1.0, vanilla=2.0, pinn=2.0, piaug=1.2)]
    groups = [{'V': 'low', 'Theta': 'high', 'Psi': 'low', 'n': 4,
               'kbm': {'position': 0.2}, 'piaug': {'position': 0.4}},
              {'V': 'med', 'Theta': 'low', 'Psi': 'low', 'n': 0,
               'kbm': {'position': float('nan')}, 'piaug': {'position': float('nan')}}]
    rows = {r['target'].split(' (')[0]: r for r in targets(domains, groups, names)}
    assert rows['V_low: PIAug / kbm position <= 1']['met']  # equal is enough
    assert rows['V_med: PIAug / kbm position <= 1.1']['met']
    assert not rows['V_high: PIAug / kbm position <= 1.1']['met']
    assert rows['V_med: PIAug / vanilla position < 1']['met']
    assert not rows['V_med: PIAug / pinn position < 1']['met']  # 1.05 against 1.0
    worst = rows['every subgroup: PIAug / kbm position <= 1.5']
    assert worst['value'] == pytest.approx(2.0) and not worst['met']
    assert targets(domains, groups, {'kbm': 'kbm'}) == []


def test_scaling_table_and_study_cli_errors(data, tmp_path, capsys):
    point = {'minutes': 5, 'n': {'V_low': 3, 'V_high': 0},
             **{m: {'V_low': 0.5, 'V_high': float('nan')} for m in scaling.METHODS}}
    text = scaling.markdown([point], 'piaug study scaling ...', 20)
    assert '| 5 | V_low | 3 | 0.500 | 0.500 | 0.500 | 0.500 |' in text
    assert '| 5 | V_high | 0 | - | - | - | - |' in text
    held_out = shutil.copytree(data, tmp_path / 'held_out')  # other worlds: the same bags here
    base = ['study', 'scaling', '--data', str(data), '--val-data', str(held_out), '--eval-data',
            str(data), '--out', str(tmp_path / 's'), '--work', str(tmp_path / 'w')]
    assert cli.main(base + ['--minutes', '60']) == 2
    assert 'fewer than 60' in capsys.readouterr().err
    assert cli.main(base + ['--minutes', '0']) == 2


def test_scaling_study_end_to_end_and_resumes(data, tmp_path):
    params = tiny_bag.train_params(tmp_path / 'train.yaml', epochs=2, patience=1)
    with open(params, 'a') as f:  # the fit of the same file (node fit_kbm)
        f.write('fit_kbm:\n  ros__parameters:\n    horizon: 5\n    stride: 2\n'
                '    iterations: 5\n    init_params: ""\n')
    out, work = tmp_path / 's', tmp_path / 'w'
    held_out = shutil.copytree(data, tmp_path / 'held_out')  # other worlds: the same bags here
    argv = ['study', 'scaling', '--data', str(data), '--val-data', str(held_out), '--eval-data',
            str(data), '--out', str(out), '--work', str(work), '--config', str(params),
            '--minutes', '0.04', '0.08', '--epochs', '2', '--horizon', '5']
    assert cli.main(argv) == 0
    result = json.loads((out / 'scaling.json').read_text())
    assert [p['minutes'] for p in result['points']] == [0.04, 0.08]
    small, large = result['points']
    assert small['b_d_sequences']['piaug'] < large['b_d_sequences']['piaug']
    assert set(small) >= set(scaling.METHODS) and small['n']['V_low'] > 0
    assert (out / 'scaling.png').read_bytes()[:4] == b'\x89PNG'
    stamp = (work / 'min0.04' / 'piaug.pt').stat().st_mtime_ns
    assert cli.main(argv) == 0  # resumed: nothing is trained again
    assert (work / 'min0.04' / 'piaug.pt').stat().st_mtime_ns == stamp
