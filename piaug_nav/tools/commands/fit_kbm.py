"""Fit the extended KBM (paper Eq. 1) to a dataset's training split and export models/kbm.pt.

Sequences of the training split (every ``stride`` steps, ``horizon`` long) give measured KBM
states [x, y, psi, v, delta] (Eq. 2c of the 16-d states), pitch and the /cmd actions;
``dynamics.identify.fit_kbm`` fits the constants by multi-step least squares (midpoint
rollouts with the first state's pitch held, as the model file, evaluate and MPPI do; both
steering signs). The model file (``KBMModelFile``, the model-file contract)
carries the constants and the fit error on the training and validation splits; a card
(.md) goes beside it. Settings: node ``fit_kbm`` of --config (params/train.yaml). Example:

  piaug fit-kbm --data runs/data/train --out models/kbm.pt

With --split all --val-data DIR it fits on every sequence of --data and reports the
validation error on the held-out worlds of DIR (what `make models` does); --minutes M fits on
the first M minutes of driving only, spread over all bags (the scaling study).
"""

import argparse
import pathlib
import shlex
import sys
import time

from piaug_nav.core import paths
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import make_output_dir
from piaug_nav.core.paths import not_a_file
from piaug_nav.tools.commands import argtypes

STATES = ('x', 'y', 'psi', 'v', 'delta')
UNITS = {'x': 'm', 'y': 'm', 'psi': 'rad', 'v': 'm/s', 'delta': 'rad'}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the fit-kbm options."""
    parser.add_argument('--data', required=True, type=argtypes.name,
                        help='dataset directory (piaug extract)')
    parser.add_argument('--out', default='models/kbm.pt', help='model file (models/kbm.pt)')
    parser.add_argument('--config', type=argtypes.path, default=pathlib.Path(
        'params/train.yaml'), help='parameters, node fit_kbm (default params/train.yaml)')
    parser.add_argument('--split', choices=('train', 'all'), default='train',
                        help='sequences of --data to fit on (default train: the time split)')
    parser.add_argument('--val-data', default='', help='validation dataset (held-out worlds; '
                        "default: --data's validation split)")
    parser.add_argument('--minutes', type=argtypes.nonnegative, default=0.0,
                        help='fit on the first M minutes of driving of --data (0 = all)')


def kbm_sequences(data, windows):
    """Return (states (N, S, 5), actions (N, S - 1, 2), pitch (N, S)) float64 tensors."""
    import numpy as np
    import torch

    from piaug_nav.core.dynamics.state import network_to_kbm
    states = torch.as_tensor(data.states(windows))
    kbm, pitch, _ = network_to_kbm(states)
    kbm[..., 2] = torch.as_tensor(np.unwrap(kbm[..., 2].numpy(), axis=1))
    actions = np.zeros((len(windows), windows.horizon, 2))
    for b in np.unique(windows.bag):
        sel = np.flatnonzero(windows.bag == b)
        actions[sel] = data.arrays[b]['actions'][windows.start[sel, None]
                                                 + np.arange(windows.horizon)]
    return kbm, torch.as_tensor(actions), pitch


def rmse(config, states, actions, pitch):
    """Return {state: RMSE over every step} of KBM rollouts from the first states.

    The first state's pitch is held over the rollout (docs/conventions.md), as in the fit.
    """
    import torch

    from piaug_nav.core.dynamics.kbm import kbm_rollout
    from piaug_nav.core.dynamics.rotations import wrap_angle
    c = torch.tensor(config.constants(), dtype=torch.float64)
    with torch.no_grad():
        held = pitch[:, :1].expand(-1, actions.shape[1])
        predicted = kbm_rollout(states[:, 0], actions, held, c, config.dt,
                                config.gravity, config.max_steer, config.min_speed,
                                config.max_speed)
    error = predicted - states[:, 1:]
    error[..., 2] = wrap_angle(error[..., 2])
    return dict(zip(STATES, error.square().mean(dim=(0, 1)).sqrt().tolist()))


def _load(args: argparse.Namespace):
    from piaug_nav.core.config import load_config
    from piaug_nav.core.data.dataset import Dataset
    from piaug_nav.core.dynamics.kbm import KBMConfig
    from piaug_nav.core.training.config import FitKBMConfig
    config = paths.resolve(str(args.config))  # else the package's params/
    if not config.is_file():
        raise UserError(f'--config {args.config} {not_a_file(config)}')
    fit = load_config(config, 'fit_kbm', FitKBMConfig)
    init = load_config(paths.resolve(fit.init_params), 'kbm', KBMConfig) if fit.init_params \
        else KBMConfig()
    return Dataset(args.data), fit, init


def run(args: argparse.Namespace) -> int:
    """Fit, export, write the card."""
    out = pathlib.Path(args.out)
    if out.suffix != '.pt' or out.is_dir():
        raise UserError(f'--out {out} must be a .pt file name')
    make_output_dir(out.parent, '--out')  # before the fit, not after it
    data, fit, init = _load(args)
    from piaug_nav.core.data.dataset import check_dt, check_held_out, Dataset, relative
    check_held_out(args.val_data, data.path)
    train = data.windows(fit.horizon, args.split, fit.stride, args.minutes)
    val_data = Dataset(args.val_data) if args.val_data else data
    for d in (data, val_data):  # the same dataset twice when no --val-data: cheap
        check_dt(d, init.dt, f'the KBM (kbm dt in {fit.init_params or "KBMConfig"})')
    val = val_data.windows(fit.horizon, 'all' if args.val_data else 'val', fit.stride)
    if len(train) == 0:
        raise UserError(f'{data.path} has no training sequence of {fit.horizon} steps')
    from piaug_nav.core.config import flatten
    from piaug_nav.core.dynamics.identify import fit_kbm
    from piaug_nav.core.dynamics.kbm import KBMModelFile
    from piaug_nav.core.dynamics.modelfile import export_model
    from piaug_nav.core.training.card import write_card
    print(f'fitting the KBM on {len(train)} training sequences of {fit.horizon} steps ...',
          file=sys.stderr)
    start = time.perf_counter()
    states, actions, pitch = kbm_sequences(data, train)
    result = fit_kbm(states, actions, pitch, init, horizon=fit.horizon, stride=fit.horizon,
                     fit=fit.fit, iterations=fit.iterations)
    val_rmse = rmse(result.config, *kbm_sequences(val_data, val)) if len(val) else {}
    words = ['piaug', 'fit-kbm', '--data', relative(args.data), '--out', args.out, '--config',
             str(args.config)]
    if args.split != 'train':
        words += ['--split', args.split]
    if args.val_data:
        words += ['--val-data', relative(args.val_data)]
    if args.minutes:
        words += ['--minutes', f'{args.minutes:g}']
    command = ' '.join(shlex.quote(w) for w in words)
    meta = {'constants': flatten(result.config), 'normalisation': 'none',
            'equations': 'paper Eq. 1, midpoint integration Eq. 2b',
            'data': {**data.describe(), 'split': args.split, 'sequences': len(train),
                     'minutes': args.minutes or round(data.minutes(), 2),
                     'horizon': fit.horizon, 'val_sequences': len(val),
                     'val_data': relative(val_data.path) if args.val_data else 'val split'},
            'fit': {'rmse_train': result.rmse, 'final_rmse_train': result.final_rmse,
                    'rmse_val': val_rmse, 'loss': result.loss, 'fitted': list(fit.fit),
                    'steer_sign_flipped': result.steer_sign_flipped,
                    'init': fit.init_params or 'KBMConfig defaults',
                    'seconds': round(time.perf_counter() - start, 1)},
            'command': command}
    try:
        export_model(KBMModelFile(result.config), out, dt=result.config.dt, method='kbm',
                     model_name=out.stem, metadata=meta)
    except OSError as exc:
        raise UserError(f'cannot write {out}: {exc.strerror or exc}') from None
    label = data.label or 'recorded data'
    rows = {f'{s} ({UNITS[s]})': f'train {result.rmse[s]:.4f}, at step {fit.horizon} '
            f'{result.final_rmse[s]:.4f}' + (f', val {val_rmse[s]:.4f}' if val_rmse else '')
            for s in STATES}
    intro = ['The extended kinematic bicycle model of paper Eq. 1 (midpoint integration, '
             'Eq. 2b) with constants fitted by `dynamics.identify.fit_kbm` (multi-step least '
             'squares, L-BFGS, both steering signs). It ignores image and maps; pitch, roll '
             "and z come from the state's pose and are held over the rollout.",
             f'Data: `{relative(data.path)}` ({label}), split {args.split}'
             + (f', first {args.minutes:g} min' if args.minutes else '')
             + f': {len(train)} sequences of {fit.horizon} steps; validation: {len(val)} '
             + (f'sequences of the held-out worlds `{relative(val_data.path)}`.'
                if args.val_data else 'sequences of the validation split.')]
    write_card(out.with_suffix('.md'), out.stem, intro, command,
               {'Constants (Eq. 1)': flatten(result.config),
                'Fit error (RMSE over the horizon)': rows}, out.as_posix())
    print(f'wrote {out} and {out.with_suffix(".md")}: position RMSE x {result.rmse["x"]:.3f} '
          f'y {result.rmse["y"]:.3f} m over {fit.horizon} steps (train)')
    return 0
