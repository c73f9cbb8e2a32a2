"""What the outside audit of the train-your-own-bags flow (2026-12-24) saw go wrong silently.

A dataset on another grid step, --val-data equal to --data, a checkpoint of another run, a
checkpoint damaged in place, a non-finite batch, settings spelt differently, fit-kbm's
--out checked only after the fit: each is now refused in one line, before any work is lost.
"""

import dataclasses
import json
import os
import pathlib
import shutil

from helpers import tiny_bag
import numpy as np
import pytest
import torch

from piaug_nav.core.data.dataset import check_dt, Dataset
from piaug_nav.core.errors import UserError
from piaug_nav.core.training import checkpoint
from piaug_nav.core.training.train import train
from piaug_nav.tools import cli


@pytest.fixture(scope='module')
def data(tmp_path_factory):
    return tiny_bag.tiny_dataset(tmp_path_factory.mktemp('tiny'))


def _config(tmp_path, data, name, **values):
    return tiny_bag.train_config(tmp_path, data, name, 'vanilla', **values)


def _copy(data, tmp_path, name, edit=None):
    """Return a copy of the dataset; ``edit(folder)`` changes it."""
    folder = tmp_path / name
    shutil.copytree(data, folder)
    if edit:
        edit(folder)
    return folder


def _regrid(folder, dt=0.2):
    index = json.loads((folder / 'dataset.json').read_text())
    index['params']['extract']['dt'] = dt
    (folder / 'dataset.json').write_text(json.dumps(index))


def test_a_dataset_on_another_grid_step_is_refused_by_train_fit_and_evaluate(
        tmp_path, data, capsys):
    coarse = _copy(data, tmp_path, 'dt02', _regrid)
    assert Dataset(coarse).dt == 0.2
    with pytest.raises(UserError, match=r'on a 0.2 s grid .* but the network \(network.dt\) '
                       r'steps 0.1 s'):
        train(dataclasses.replace(_config(tmp_path, data, 'a'), data=str(coarse)),
              show_progress=False)
    with pytest.raises(UserError, match='0.2 s grid'):  # the validation worlds too
        train(dataclasses.replace(_config(tmp_path, data, 'b'), val_data=str(coarse)),
              show_progress=False)
    check_dt(Dataset(data), 0.1, 'x')  # the same step: fine
    code = cli.main(['fit-kbm', '--data', str(coarse), '--out', str(tmp_path / 'k.pt')])
    assert code == 2 and '0.2 s grid' in capsys.readouterr().err
    assert not (tmp_path / 'k.pt').exists()
    code = cli.main(['evaluate', '--data', str(coarse), '--models', 'models/kbm_lab.pt',
                     '--out', str(tmp_path / 'eval')])
    assert code == 2 and 'model models/kbm_lab.pt steps 0.1 s' in capsys.readouterr().err


def test_val_data_that_is_the_training_data_is_refused(tmp_path, data, capsys):
    spelt = str(data) + '/'  # however spelt
    with pytest.raises(UserError, match='--val-data .* is the training dataset --data'):
        train(dataclasses.replace(_config(tmp_path, data, 'v'), val_data=spelt),
              show_progress=False)
    message = f'--val-data {spelt} is the training dataset --data: give held-out worlds'
    code = cli.main(['fit-kbm', '--data', str(data), '--val-data', spelt, '--split', 'all',
                     '--out', str(tmp_path / 'k.pt')])
    err = capsys.readouterr().err
    assert code == 2 and message + ', or leave it out' in err and len(err.splitlines()) == 1
    code = cli.main(['study', 'scaling', '--data', str(data), '--val-data', spelt,
                     '--eval-data', str(data), '--out', str(tmp_path / 's'),
                     '--work', str(tmp_path / 'w'), '--minutes', '0.04'])  # needs held-out worlds
    assert code == 2 and capsys.readouterr().err.strip().endswith(message)
    assert not (tmp_path / 'k.pt').exists() and not (tmp_path / 'w').exists()


def test_lambda_pi_flag_sets_the_weight_of_the_method_it_trains(tmp_path, data, capsys):
    from piaug_nav.tools.commands.train import config_from_args
    parser = cli.build_parser()
    for method, want in (('piaug', (1.0, 0.25)), ('pinn', (0.25, 0.5))):
        args = parser.parse_args(['train', '--method', method, '--data', str(data),
                                  '--lambda-pi', '0.25'])
        cfg = config_from_args(args)
        assert (cfg.lambda_pi, cfg.lambda_pi_piaug, cfg.lambda_used) == (*want, 0.25)
    code = cli.main(['train', '--method', 'vanilla', '--data', str(data), '--lambda-pi', '1',
                     '--out', str(tmp_path / 'v.pt')])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1, err
    assert 'vanilla has no physics loss' in err and not (tmp_path / 'v.pt').exists()


def test_resume_compares_the_physics_weight_the_method_uses():
    from piaug_nav.core.config import flatten
    from piaug_nav.core.training.config import TrainConfig
    for method in ('vanilla', 'pinn', 'piaug'):
        cfg = TrainConfig(method=method)
        made = flatten(cfg)
        # a checkpoint from before lambda_pi_piaug existed: PIAug trained at lambda_pi
        del made['lambda_pi_piaug']
        changed = checkpoint.changed_settings(made, cfg)
        assert changed == (['lambda_PI: 1.0 -> 0.5'] if method == 'piaug' else []), changed
        # the other method's weight does not block a resume; its own does
        other = dataclasses.replace(cfg, lambda_pi=2.0, lambda_pi_piaug=3.0)
        want = {'vanilla': [], 'pinn': ['lambda_PI: 1.0 -> 2.0'],
                'piaug': ['lambda_PI: 0.5 -> 3.0']}[method]
        assert checkpoint.changed_settings(flatten(cfg), other) == want


def test_a_fresh_run_does_not_overwrite_another_runs_checkpoint(tmp_path, data):
    a = _config(tmp_path, data, 'a')
    train(a, stop_after=1, show_progress=False)  # stopped after epoch 1: resumable
    before = (tmp_path / 'a.ckpt').read_bytes()
    b = dataclasses.replace(a, out=str(tmp_path / 'other' / 'b.pt'))  # the same checkpoint
    with pytest.raises(UserError, match=r'a.ckpt is the checkpoint of another run \(--out '):
        train(b, show_progress=False)
    assert (tmp_path / 'a.ckpt').read_bytes() == before
    again = train(a, show_progress=False)  # its own run again: replaces it, as before
    assert again['done']


def test_resume_compares_paths_as_files_and_names_what_changed(tmp_path, data):
    a = _config(tmp_path, data, 'r')
    train(a, stop_after=1, show_progress=False)
    spelt = dataclasses.replace(a, data=str(data) + '/.')  # the same folder
    assert train(spelt, resume=True, show_progress=False)['done']
    train(a, stop_after=1, show_progress=False)
    with pytest.raises(UserError, match=r'seed: 0 -> 5'):
        train(dataclasses.replace(a, seed=5), resume=True, show_progress=False)


def test_a_checkpoint_damaged_in_place_is_refused_on_resume(tmp_path, data):
    a = _config(tmp_path, data, 'd')
    train(a, stop_after=1, show_progress=False)
    state = torch.load(tmp_path / 'd.ckpt', map_location='cpu', weights_only=True)
    name = max(state['model'], key=lambda k: state['model'][k].numel())
    state['model'][name].view(-1)[:1024] = float('nan')  # what a flipped block gives
    torch.save(state, tmp_path / 'd.ckpt')
    with pytest.raises(UserError, match=f'd.ckpt is damaged: non-finite weights in {name}'):
        train(a, resume=True, show_progress=False)
    assert checkpoint.owner(tmp_path / 'nothing.ckpt') == {}


def test_non_finite_heights_are_refused_by_train_and_evaluate(tmp_path, data, capsys):
    def poison(folder):
        for bag in (folder / 'bags').iterdir():
            heights = np.load(bag / 'maps_height.npy')
            heights[:] = np.inf
            np.save(bag / 'maps_height.npy', heights)
    bad = _copy(data, tmp_path, 'inf_maps', poison)
    cfg = dataclasses.replace(_config(tmp_path, data, 'n'), data=str(bad), method='piaug')
    with pytest.raises(UserError, match=r'inf_maps/bags/\S+ is damaged: maps_height.npy holds '
                       r'non-finite heights at step \d+'):
        train(cfg, show_progress=False)
    assert not (tmp_path / 'n.pt').exists()
    out = tmp_path / 'eval'  # evaluate said nothing and reported nan
    code = cli.main(['evaluate', '--data', str(bad), '--models', 'models/kbm_lab.pt',
                     '--horizon', '5', '--quiet', '--out', str(out)])
    err = capsys.readouterr().err
    assert code == 2 and list(out.iterdir()) == [], err  # no report (the folder: checked early)
    assert err.startswith('piaug evaluate: error: dataset bag ') and \
        'maps_height.npy holds non-finite heights at step' in err, err


def test_a_non_finite_loss_stops_training_before_the_weights_go_nan(tmp_path, data, monkeypatch):
    from piaug_nav.core.training import train as training
    real = training.batch_loss

    def nan_loss(*args):
        loss, l_d, l_p = real(*args)
        return loss * float('nan'), l_d, l_p
    monkeypatch.setattr(training, 'batch_loss', nan_loss)
    cfg = dataclasses.replace(_config(tmp_path, data, 'n'), method='piaug')
    with pytest.raises(UserError, match=r'non-finite loss .* at epoch 1, step 1'):
        train(cfg, show_progress=False)
    assert not (tmp_path / 'n.pt').exists()


def test_fit_kbm_checks_its_out_before_fitting(tmp_path, data, capsys):
    (tmp_path / 'afile').write_text('x')
    code = cli.main(['fit-kbm', '--data', str(data), '--out', str(tmp_path / 'afile' / 'k.pt')])
    err = capsys.readouterr().err
    assert code == 2 and 'afile exists and is not a directory' in err
    assert 'fitting the KBM' not in err


def test_cards_and_reports_name_no_directory_of_this_machine(tmp_path, data, capsys):
    """Given absolute paths outside the working directory, cards and reports say <tmp>/."""
    import tempfile
    tmp = str(pathlib.Path(tempfile.gettempdir()).resolve())
    cfg = _config(tmp_path, data, 'card')
    train(cfg, show_progress=False, command=f'piaug train --data {data} --out {cfg.out}')
    assert tmp not in (tmp_path / 'card.md').read_text()
    assert '<tmp>/' in (tmp_path / 'card.md').read_text()
    assert cli.main(['evaluate', '--data', str(data), '--models', 'models/kbm_lab.pt',
                     '--out', str(tmp_path / 'eval'), '--horizon', '5', '--quiet']) == 0
    for name in ('report.md', 'results.json'):
        text = (tmp_path / 'eval' / name).read_text()
        assert tmp not in text and '<tmp>/' in text, name
    assert cli.main(['export', 'kbm', '--out', str(tmp_path / 'k.pt')]) == 0
    assert tmp not in (tmp_path / 'k.md').read_text()


def test_piaug_train_says_once_what_it_drops(tmp_path, data, capsys):
    """The dataset was opened by the command's check and by the training: two warnings."""
    def nan_state(folder):
        bag = sorted((folder / 'bags').iterdir())[0]
        states = np.load(bag / 'states.npy')
        states[5, 3] = np.nan
        np.save(bag / 'states.npy', states)
    bad = _copy(data, tmp_path, 'nan_state', nan_state)
    params = tiny_bag.train_params(tmp_path / 'p.yaml')
    assert cli.main(['train', '--method', 'vanilla', '--config', str(params), '--quiet',
                     '--data', str(bad), '--epochs', '1', '--out', str(tmp_path / 'w.pt'),
                     '--checkpoint', str(tmp_path / 'w.ckpt')]) == 0
    err = capsys.readouterr().err
    assert err.count('1 step(s) marked valid have a non-finite state or action') == 1, err


def test_a_second_run_writing_the_same_model_is_refused_and_loses_nothing(
        tmp_path, data, capsys):
    """Two runs with one --out (or one --checkpoint) would interleave their epochs."""
    from piaug_nav.core.fileio import exclusive
    params = tiny_bag.train_params(tmp_path / 'p.yaml')
    out, ckpt = tmp_path / 'same.pt', tmp_path / 'same.ckpt'
    argv = ['train', '--method', 'vanilla', '--config', str(params), '--quiet', '--data',
            str(data), '--epochs', '1', '--out', str(out), '--checkpoint', str(ckpt)]
    for held, flag in ((out, '--out'), (ckpt, '--checkpoint')):  # the first run holds it
        with exclusive(held, 'first'):
            assert cli.main(argv) == 2
            err = capsys.readouterr().err
            assert err.strip() == (f'piaug train: error: another run (pid {os.getpid()}) is '
                                   f'writing {flag} {held}: wait for it or give this run its '
                                   f'own (lock file {held}.lock)'), err
        assert not out.exists() and not ckpt.exists()
    assert cli.main(argv) == 0 and out.is_file()  # alone: it trains, and leaves no lock
    assert sorted(p.name for p in tmp_path.glob('*.lock')) == []
