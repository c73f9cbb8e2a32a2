"""Training on a tiny dataset: resume equals an uninterrupted run; export, card, CLI errors."""

import dataclasses
import json
import shutil
import subprocess
import sys

from helpers import tiny_bag
import pytest
import torch

from piaug_nav.core.dynamics.modelfile import load_model
from piaug_nav.core.training.train import train
from piaug_nav.tools import cli


@pytest.fixture(scope='module')
def data(tmp_path_factory):
    return tiny_bag.tiny_dataset(tmp_path_factory.mktemp('tiny'))


def _config(tmp_path, data, name, **values):
    return tiny_bag.train_config(tmp_path, data, name, 'piaug', **values)


def _weights(path):
    return torch.load(path, map_location='cpu', weights_only=False)['model']


def test_train_resume_train_equals_uninterrupted_training(tmp_path, data):
    whole = _config(tmp_path, data, 'whole')
    done = train(whole, show_progress=False)
    assert done['done'] and len(done['history']) == 2
    parts = _config(tmp_path, data, 'parts')
    first = train(parts, stop_after=1, show_progress=False)
    assert not first['done'] and not (tmp_path / 'parts.pt').exists()
    second = train(parts, resume=True, show_progress=False)
    assert second['done'] and [r['epoch'] for r in second['history']] == [1, 2]
    a, b = _weights(tmp_path / 'whole.ckpt'), _weights(tmp_path / 'parts.ckpt')
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key
    for x, y in zip(done['history'], second['history']):
        assert x['train_l_d'] == y['train_l_d'] and x['val_l_d'] == y['val_l_d']
    other = train(dataclasses.replace(whole, seed=1, out=str(tmp_path / 'seed1.pt'),
                                      checkpoint=str(tmp_path / 'seed1.ckpt')),
                  show_progress=False)
    assert other['history'][-1]['train_l_d'] != done['history'][-1]['train_l_d']


def test_exported_model_follows_the_contract_and_carries_its_training(tmp_path, data):
    cfg = _config(tmp_path, data, 'piaug')
    train(cfg, show_progress=False, command='piaug train ...')
    model = load_model(tmp_path / 'piaug.pt')
    meta = model.metadata
    assert model.method == 'piaug' and model.dt == 0.1
    assert meta['training']['lambda_pi'] == 0.5 and meta['training']['epochs'] == 2  # PIAug's
    assert meta['training']['augmentation'] == [2.5, 4.0]
    assert meta['data']['b_d_max_mean_speed'] == 3.0 and meta['data']['split'] == 'train'
    assert set(meta['metrics']) >= {'val_position', 'val_l_d', 'train_l_p', 'samples_per_s'}
    assert meta['normalisation']['state']['std'] != [1.0] * 16  # set from the training data
    assert meta['kbm']['source'].startswith('kbm.*')
    card = (tmp_path / 'piaug.md').read_text()
    assert 'PIAug' in card and 'piaug train ...' in card and 'SIMULATED' not in card
    state = torch.zeros(1, 16)
    state[0, 3] = state[0, 6] = 1.0
    out = model.rollout(model.encode(state, torch.zeros(1, 3, 128, 128),
                                     torch.zeros(1, 7, 64, 64)), state, torch.zeros(2, 5, 2))
    assert out.shape == (2, 5, 16) and torch.isfinite(out).all()


def test_vanilla_records_lambda_zero_and_no_kbm(tmp_path, data):
    cfg = dataclasses.replace(_config(tmp_path, data, 'vanilla', lambda_pi=3.0),
                              method='vanilla')
    summary = train(cfg, show_progress=False)
    assert all(row['train_l_p'] == 0.0 for row in summary['history'])
    meta = load_model(tmp_path / 'vanilla.pt').metadata
    assert meta['training']['lambda_pi'] == 0.0 and meta['kbm'] is None
    # the tiny bags drive at a constant 2 m/s: no spread in v_x without augmentation
    assert meta['normalisation']['state']['std'][9] == 1.0
    assert meta['normalisation']['state']['mean'][9] == pytest.approx(2.0)


def test_piaug_normalisation_covers_the_augmented_velocities(tmp_path, data):
    train(_config(tmp_path, data, 'piaug'), show_progress=False)
    state = load_model(tmp_path / 'piaug.pt').metadata['normalisation']['state']
    # half raw (2 m/s), half scaled by U(2.5, 4) (5..8 m/s): mean 4.25, std 2.33
    assert 3.8 < state['mean'][9] < 4.7 and 1.9 < state['std'][9] < 2.7


def test_resume_with_other_settings_is_refused(tmp_path, data):
    cfg = _config(tmp_path, data, 'r')
    train(cfg, stop_after=1, show_progress=False)
    with pytest.raises(Exception, match='other settings .*lr'):
        train(dataclasses.replace(cfg, lr=0.5), resume=True, show_progress=False)


def test_resume_may_change_patience_but_not_epochs(tmp_path, data):
    # patience only decides when to stop: a run stopped early may go on with more of it;
    # the epochs set the learning-rate schedule
    cfg = _config(tmp_path, data, 'p')
    train(cfg, stop_after=1, show_progress=False)
    with pytest.raises(Exception, match='other settings .*epochs'):
        train(dataclasses.replace(cfg, epochs=cfg.epochs + 1), resume=True, show_progress=False)
    summary = train(dataclasses.replace(cfg, patience=3), resume=True, show_progress=False)
    assert summary['done'] and len(summary['history']) == cfg.epochs


def test_cli_reports_the_validation_error_of_the_epoch_it_kept(tmp_path, data, capsys):
    params = tiny_bag.train_params(tmp_path / 'p.yaml')
    held_out = shutil.copytree(data, tmp_path / 'held_out')  # other worlds: the same bags here
    assert cli.main(['train', '--method', 'vanilla', '--config', str(params), '--quiet',
                     '--data', str(data), '--val-data', str(held_out), '--patience', '1',
                     '--out', str(tmp_path / 'v.pt'), '--checkpoint',
                     str(tmp_path / 'v.ckpt')]) == 0  # not in the repository's runs/
    meta = load_model(tmp_path / 'v.pt').metadata
    kept, val = meta['training']['best_epoch'], meta['metrics']['val_position']
    assert f'validation position error {val:.3f} m, epoch {kept})' in capsys.readouterr().out


def test_cli_user_mistakes_exit_2_without_traceback(tmp_path, data, capsys):
    params = tiny_bag.train_params(tmp_path / 'p.yaml')
    base = ['train', '--method', 'pinn', '--config', str(params), '--quiet']
    assert cli.main(base + ['--data', str(tmp_path / 'none')]) == 2
    assert 'not a dataset' in capsys.readouterr().err
    assert cli.main(base + ['--data', str(data), '--kbm-model', str(tmp_path / 'k.pt')]) == 2
    assert 'fit-kbm' in capsys.readouterr().err
    assert cli.main(base + ['--data', str(data), '--resume', '--checkpoint',
                            str(tmp_path / 'no.ckpt')]) == 2
    assert 'no checkpoint' in capsys.readouterr().err
    result = subprocess.run([sys.executable, '-m', 'piaug_nav', *base, '--data', str(data),
                             '--nproc', '3'], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and 'divide batch_size' in result.stderr
    assert 'Traceback' not in result.stderr


def test_fit_kbm_exports_a_kbm_model_file_with_its_fit_error(tmp_path, data):
    params = tmp_path / 'fit.yaml'
    params.write_text('fit_kbm:\n  ros__parameters:\n    horizon: 5\n    stride: 2\n'
                      '    iterations: 20\n    init_params: ""\n')
    assert cli.main(['fit-kbm', '--data', str(data), '--out', str(tmp_path / 'kbm.pt'),
                     '--config', str(params)]) == 0
    model = load_model(tmp_path / 'kbm.pt')
    meta = model.metadata
    assert model.method == 'kbm'
    assert set(meta['fit']['rmse_train']) == {'x', 'y', 'psi', 'v', 'delta'}
    assert meta['fit']['rmse_train']['x'] < 0.5 and meta['data']['split'] == 'train'
    assert 'Fit error' in (tmp_path / 'kbm.md').read_text()
    json.dumps(meta)  # plain JSON
    assert cli.main(['fit-kbm', '--data', str(tmp_path), '--config', str(params)]) == 2
