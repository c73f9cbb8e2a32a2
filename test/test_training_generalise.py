"""Issue 14: validation on held-out worlds, early stopping, the card's gap, minutes.

Also the loss curve and fit-kbm on all of a dataset.
"""

import dataclasses

from helpers import tiny_bag
import numpy as np
import pytest
import torch

from piaug_nav.core.config import load_config
from piaug_nav.core.data.dataset import Dataset
from piaug_nav.core.dynamics.modelfile import load_model
from piaug_nav.core.training import checkpoint
from piaug_nav.core.training.config import TrainConfig
from piaug_nav.core.training.train import best_epoch, stopped, train
from piaug_nav.tools import cli


@pytest.fixture(scope='module')
def data(tmp_path_factory):
    return tiny_bag.tiny_dataset(tmp_path_factory.mktemp('tiny'))


@pytest.fixture(scope='module')
def other(tmp_path_factory):
    return tiny_bag.tiny_dataset(tmp_path_factory.mktemp('other'), duration=2.0)


def _config(tmp_path, data, name, **values):
    cfg = load_config(tiny_bag.train_params(tmp_path / f'{name}.yaml', **values), 'train',
                      TrainConfig)
    return dataclasses.replace(cfg, method='piaug', data=str(data),
                               out=str(tmp_path / f'{name}.pt'),
                               checkpoint=str(tmp_path / name / 'checkpoint.pt'))


def _rows(*values):
    return [{'epoch': i + 1, 'val_position': v} for i, v in enumerate(values)]


def test_best_epoch_and_early_stopping_by_hand():
    cfg = TrainConfig(patience=2)
    assert best_epoch([], cfg) == 0 and not stopped([], cfg)
    assert best_epoch(_rows(3.0, 1.0, 2.0), cfg) == 2
    assert not stopped(_rows(3.0, 1.0, 2.0), cfg)  # one epoch since the best
    assert stopped(_rows(3.0, 1.0, 2.0, 1.5), cfg)  # two
    assert not stopped(_rows(3.0, 1.0, 2.0, 1.5), TrainConfig(patience=0))  # off
    with pytest.raises(ValueError, match='select'):
        TrainConfig(select='train_l_d')
    with pytest.raises(ValueError, match='patience'):
        TrainConfig(patience=-1)


def test_minutes_keep_the_first_share_of_every_bag(data):
    ds = Dataset(data)
    every = ds.windows(5, 'all', 1)
    per_bag = 0.1 * 60.0 / len(ds.ids)  # 0.1 min spread over 2 bags: 3 s = 30 steps each
    part = ds.windows(5, 'all', 1, minutes=0.1)
    assert len(part) <= len(every)
    assert np.all(part.start + 5 < per_bag / ds.dt)
    assert set(part.bag) == set(every.bag)  # every world contributes
    short = ds.windows(5, 'all', 1, minutes=0.02)  # 0.6 s per bag: 6 steps, no T=5 window
    assert np.all(short.start + 5 < 6)
    assert ds.minutes() == pytest.approx(sum(b['duration_s'] for b in ds.index['bags']) / 60)


def test_held_out_validation_early_stopping_keeps_the_best_epoch(tmp_path, data, other):
    cfg = dataclasses.replace(_config(tmp_path, data, 'h', epochs=6, lr=0.05, patience=1),
                              val_data=str(other))
    summary = train(cfg, show_progress=False, command='piaug train ...')
    history = summary['history']
    assert summary['done'] and summary['windows']['val'] == len(
        Dataset(other).windows(5, 'all', 1))  # validation = every sequence of the other data
    best = best_epoch(history, cfg)
    assert len(history) == 6 or len(history) - best == 1  # ran out or stopped after 1 epoch
    assert [r['best'] for r in history] == [r['epoch'] == min(
        (q for q in history[:i + 1]), key=lambda q: q['val_position'])['epoch']
        for i, r in enumerate(history)]
    kept = torch.load(checkpoint.best_path(tmp_path / 'h' / 'checkpoint.pt'),
                      weights_only=False)
    assert kept['epoch'] == best
    meta = load_model(tmp_path / 'h.pt').metadata
    assert meta['training']['best_epoch'] == best and meta['data']['split'] == 'all'
    assert meta['metrics']['val_position'] == pytest.approx(
        history[best - 1]['val_position'], rel=1e-5)
    assert 'held-out worlds' in meta['data']['validation']
    card = (tmp_path / 'h.md').read_text()
    assert 'gap x' in card and '(best)' in card and 'h_loss.png' in card
    assert (tmp_path / 'h_loss.png').read_bytes()[:4] == b'\x89PNG'
    # a resumed run after the stop changes nothing and exports the same best epoch
    again = train(cfg, resume=True, show_progress=False)
    assert again['history'] == history and again['best_epoch'] == best


def test_fit_kbm_on_all_sequences_with_held_out_validation(tmp_path, data, other):
    params = tmp_path / 'fit.yaml'
    params.write_text('fit_kbm:\n  ros__parameters:\n    horizon: 5\n    stride: 2\n'
                      '    iterations: 10\n    init_params: ""\n')
    out = tmp_path / 'kbm.pt'
    assert cli.main(['fit-kbm', '--data', str(data), '--out', str(out), '--config',
                     str(params), '--split', 'all', '--val-data', str(other)]) == 0
    meta = load_model(out).metadata
    assert meta['data']['split'] == 'all'
    assert meta['data']['sequences'] == len(Dataset(data).windows(5, 'all', 2))
    assert meta['data']['val_sequences'] == len(Dataset(other).windows(5, 'all', 2))
    assert set(meta['fit']['rmse_val']) == {'x', 'y', 'psi', 'v', 'delta'}
