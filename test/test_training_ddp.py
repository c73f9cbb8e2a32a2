"""Data-parallel training: 2 CPU processes (torchrun, gloo) take the same steps as one."""

import json
import os
import pathlib
import re
import subprocess
import sys

from helpers import tiny_bag
import numpy as np
import torch

from piaug_nav.core.dynamics.modelfile import load_model


def _train(tmp_path, data, params, name, *extra):
    env = {k: v for k, v in os.environ.items() if k not in ('RANK', 'WORLD_SIZE')}
    env['OMP_NUM_THREADS'] = '1'
    return subprocess.run(
        [sys.executable, '-m', 'piaug_nav', 'train', '--method', 'piaug', '--data', str(data),
         '--config', str(params), '--out', str(tmp_path / f'{name}.pt'), '--checkpoint',
         str(tmp_path / f'{name}.ckpt'), '--quiet', *extra],
        capture_output=True, text=True, timeout=240, env=env)


def test_two_processes_equal_one_process_for_the_same_seed_and_global_batch(tmp_path):
    data = tiny_bag.tiny_dataset(tmp_path)
    params = tiny_bag.train_params(tmp_path / 'train.yaml', epochs=1, steps_per_epoch=4)
    one = _train(tmp_path, data, params, 'one')
    assert one.returncode == 0, one.stderr[-2000:]
    two = _train(tmp_path, data, params, 'two', '--nproc', '2')  # relaunches via torchrun
    assert two.returncode == 0, two.stderr[-2000:]
    a = torch.load(tmp_path / 'one.ckpt', weights_only=False)
    b = torch.load(tmp_path / 'two.ckpt', weights_only=False)
    for key, value in a['model'].items():
        torch.testing.assert_close(b['model'][key], value, rtol=1e-4, atol=1e-6)
    initial = _initial_parameters(params)
    moved = max((a['model'][k] - v).abs().max().item() for k, v in initial.items())
    assert moved > 1e-3  # the steps did change the weights (so equality means something)
    assert abs(a['history'][0]['train_l_d'] - b['history'][0]['train_l_d']) < 1e-4
    meta = load_model(tmp_path / 'two.pt').metadata
    assert meta['training']['processes'] == 2 and meta['training']['batch_size'] == 4
    assert json.loads(json.dumps(meta))['method'] == 'piaug'


def _initial_parameters(params):
    """Return the weights before any step (same seed and config)."""
    from piaug_nav.core.config import load_config
    from piaug_nav.core.dynamics.network import PIAugNet
    from piaug_nav.core.training.config import TrainConfig
    cfg = load_config(params, 'train', TrainConfig)
    torch.manual_seed(cfg.seed)
    return {k: v.detach().clone() for k, v in PIAugNet(cfg.network).named_parameters()}


def _poison_heights(folder):
    for bag in (folder / 'bags').iterdir():
        heights = np.load(bag / 'maps_height.npy')
        heights[:] = np.inf
        np.save(bag / 'maps_height.npy', heights)


def test_a_failure_in_the_processes_is_one_line_each_and_one_from_piaug(tmp_path):
    """A damaged dataset found after the relaunch: no gloo or torchrun traceback, exit 2.

    Before: the processes' lines, torchrun's ChildFailedError traceback and table, exit 1.
    """
    data = tiny_bag.tiny_dataset(tmp_path)
    _poison_heights(data)
    params = tiny_bag.train_params(tmp_path / 'train.yaml', epochs=1, steps_per_epoch=4)
    two = _train(tmp_path, data, params, 'two', '--nproc', '2')
    assert two.returncode == 2, two.stderr[-3000:]
    lines = two.stderr.strip().splitlines()
    assert 'Traceback' not in two.stderr and 'ChildFailedError' not in two.stderr, two.stderr
    assert 'exitcode' not in two.stderr, two.stderr  # torchrun's own ERROR log line
    assert re.fullmatch(r'piaug train: error: [12] of 2 training processes failed \(rank \d exit '
                        r'2(, rank \d (exit 2|ended by torchrun \(SIGTERM\)))?\): '
                        r'their error is above',
                        lines[-1]), lines[-1]
    assert 'maps_height.npy holds non-finite heights' in two.stderr
    assert not (tmp_path / 'two.pt').exists()


def test_a_loss_that_diverges_in_one_process_stops_every_process_with_one_line(tmp_path):
    """Rank 1's loss is NaN, rank 0's finite: both stop at the same step, each says why.

    Before (ddp.raise_together): rank 0 went on to backward() and died in gloo ("Connection
    closed by peer", a RuntimeError traceback).
    """
    data = tiny_bag.tiny_dataset(tmp_path)
    params = tiny_bag.train_params(tmp_path / 'train.yaml', epochs=1, steps_per_epoch=4)
    env = {k: v for k, v in os.environ.items() if k not in ('RANK', 'WORLD_SIZE')}
    env['OMP_NUM_THREADS'] = '1'
    result = subprocess.run(
        [sys.executable, '-m', 'torch.distributed.run', '--standalone', '--nproc_per_node=2',
         str(pathlib.Path(__file__).parent / 'helpers' / 'faulty_train.py'), '--nan-rank', '1',
         'train', '--method', 'piaug',
         '--data', str(data), '--config', str(params), '--out', str(tmp_path / 'n.pt'),
         '--checkpoint', str(tmp_path / 'n.ckpt'), '--quiet'],
        capture_output=True, text=True, timeout=240, env=env)
    assert result.returncode != 0
    assert 'piaug train: error: non-finite loss' in result.stderr and \
        'at epoch 1, step 1' in result.stderr, result.stderr[-3000:]
    assert '[rank' not in result.stderr and 'gloo' not in result.stderr, result.stderr[-3000:]


def test_torchrun_inside_piaug_train_leaves_signals_and_environment_as_it_found_them(
        tmp_path, monkeypatch):
    """`piaug study` runs `train --nproc N` in its own process, one model after another.

    torchrun (run inside `piaug train` since its failure report became one line) installs
    its own SIGINT/SIGTERM handlers and leaves them, and sets TORCHELASTIC_SIGNALS_TO_HANDLE:
    a Ctrl-C in the rest of the study would have raised its SignalException.
    """
    from piaug_nav.tools import cli
    import signal
    for key in ('RANK', 'WORLD_SIZE'):
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setenv('OMP_NUM_THREADS', '1')
    data = tiny_bag.tiny_dataset(tmp_path)
    params = tiny_bag.train_params(tmp_path / 'train.yaml', epochs=1, steps_per_epoch=2)
    signals = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)
    handlers = [signal.getsignal(s) for s in signals]
    environment = dict(os.environ)
    for name in ('a', 'b'):  # twice in one process, as the study does
        argv = ['train', '--method', 'vanilla', '--data', str(data), '--config', str(params),
                '--out', str(tmp_path / f'{name}.pt'), '--checkpoint',
                str(tmp_path / f'{name}.ckpt'), '--quiet', '--nproc', '2']
        assert cli.main(argv) == 0
        assert (tmp_path / f'{name}.pt').is_file()
        assert [signal.getsignal(s) for s in signals] == handlers
        assert dict(os.environ) == environment


def test_a_resume_with_other_settings_is_refused_once_before_the_processes_start(tmp_path):
    """Refused in piaug train itself: one line, not one per process plus torchrun's."""
    data = tiny_bag.tiny_dataset(tmp_path)
    first = tiny_bag.train_params(tmp_path / 'a.yaml', epochs=1, steps_per_epoch=2)
    assert _train(tmp_path, data, first, 'r').returncode == 0
    other = tiny_bag.train_params(tmp_path / 'b.yaml', epochs=1, steps_per_epoch=4)
    again = _train(tmp_path, data, other, 'r', '--resume', '--nproc', '2')
    assert again.returncode == 2
    assert again.stderr.splitlines() == [
        'piaug train: error: --resume: the checkpoint was made with other settings '
        '(steps_per_epoch: 2 -> 4)'], again.stderr
