"""Studies over the training pipeline.

``piaug study scaling``: position error at V_low and
V_high against minutes of training data for the fitted KBM, Vanilla, PINN and PIAug (issue
14), resumable (finished pieces are kept in --work). Example (what `make scaling` runs):

  piaug study scaling --data build/models/data/train --val-data build/models/data/val
      --eval-data build/models/data/eval_a --minutes 5 15 30 60 --out docs/results/scaling
"""

import argparse
import dataclasses
import json
import pathlib
import sys

from piaug_nav.core import paths
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import make_output_dir
from piaug_nav.tools.commands import argtypes
from piaug_nav.tools.commands.evaluate import MAX_HORIZON
from piaug_nav.tools.commands.train import epochs_type


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the study options."""
    parser.add_argument('study', choices=('scaling',), help='which study')
    parser.add_argument('--data', required=True, type=argtypes.name,
                        help='training dataset (low speed)')
    parser.add_argument('--val-data', required=True, type=argtypes.name,
                        help='validation dataset (other worlds)')
    parser.add_argument('--eval-data', required=True, type=argtypes.name,
                        help='evaluation dataset')
    parser.add_argument('--minutes', type=argtypes.positive, nargs='+', required=True,
                        help='minutes of training data per point')
    parser.add_argument('--out', required=True, type=argtypes.path, help='report directory')
    parser.add_argument('--work', type=argtypes.path, default=pathlib.Path('runs/scaling'),
                        help='models and point results (resume state), default runs/scaling')
    parser.add_argument('--config', type=argtypes.path, default=pathlib.Path(
        'params/train.yaml'), help='training parameters (default params/train.yaml)')
    parser.add_argument('--epochs', type=epochs_type, default=10,
                        help='epochs at most per training')
    parser.add_argument('--patience', type=argtypes.natural, default=3,
                        help='early-stopping patience')
    parser.add_argument('--nproc', type=argtypes.count, default=1,
                        help='processes per training')
    parser.add_argument('--horizon', type=argtypes.integer(1, MAX_HORIZON), default=20,
                        help='evaluation horizon T')


def _check_config(args: argparse.Namespace) -> None:
    """Refuse a --config (and --nproc) that the fit or the trainings would refuse later."""
    from piaug_nav.core.config import load_config
    from piaug_nav.core.dynamics.kbm import KBMConfig
    from piaug_nav.core.training.config import FitKBMConfig, TrainConfig
    config = paths.resolve(str(args.config))  # as fit-kbm and train resolve it
    if not config.is_file():
        raise UserError(f'--config {args.config} {paths.not_a_file(config)}')
    fit = load_config(config, 'fit_kbm', FitKBMConfig)
    if fit.init_params:
        load_config(paths.resolve(fit.init_params), 'kbm', KBMConfig)
    train = load_config(config, 'train', TrainConfig)
    try:
        train = dataclasses.replace(train, epochs=args.epochs, patience=args.patience,
                                    data_minutes=min(args.minutes))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if train.batch_size % args.nproc:
        raise UserError(f'--nproc {args.nproc} must divide batch_size {train.batch_size} '
                        f'of {args.config}')


def run(args: argparse.Namespace) -> int:
    """Run (or resume) the study, write table, PNG and JSON."""
    from piaug_nav.core.data.dataset import check_held_out, Dataset, relative
    from piaug_nav.core.fileio import write_text_atomic
    from piaug_nav.tools.experiments import scaling
    # every argument is checked before the first piece runs (a mistake costs no fit)
    if min(args.minutes) <= 0 or args.epochs < 1 or args.patience < 0 or args.horizon < 1 \
            or args.nproc < 1:
        raise UserError('--minutes > 0, --epochs >= 1, --patience >= 0, --horizon >= 1, '
                        '--nproc >= 1')
    _check_config(args)
    from piaug_nav.core.evaluation.evaluate import EvaluateConfig
    available = Dataset(args.data, warn=False).minutes()  # the runs open them again
    Dataset(args.val_data, warn=False)
    check_held_out(args.val_data, args.data, optional=False)  # before the first fit
    evaluation = Dataset(args.eval_data, warn=False)
    if not len(evaluation.windows(args.horizon, 'all', EvaluateConfig().stride)):
        raise UserError(f'{args.eval_data} has no sequence of {args.horizon} steps: give a '
                        'shorter --horizon')
    minutes = sorted(set(args.minutes))
    too_many = [m for m in minutes if m > available + 1e-6]
    if too_many:
        raise UserError(f'{args.data} holds {available:.1f} min of driving, fewer than '
                        f'{", ".join(f"{m:g}" for m in too_many)}')
    for m in minutes:  # models made with other settings: refused before any work
        scaling.check_point(scaling.point_dir(args.work, m), scaling.settings(m, args))
    made = [p for p in (args.out, *args.out.parents) if not p.exists()]
    make_output_dir(args.out)
    try:
        make_output_dir(args.work, '--work')
    except UserError:
        for folder in made:  # what this run created for --out: nothing is left behind
            try:
                folder.rmdir()
            except OSError:
                break
        raise
    points = [scaling.run_point(m, args, lambda text: print(text, file=sys.stderr,
                                                            flush=True)) for m in minutes]
    command = ' '.join(['piaug', 'study', 'scaling', '--data', relative(args.data),
                        '--val-data', relative(args.val_data), '--eval-data',
                        relative(args.eval_data), '--minutes']
                       + [f'{m:g}' for m in minutes]
                       + ['--epochs', str(args.epochs), '--patience', str(args.patience),
                          '--horizon', str(args.horizon), '--out', relative(args.out)])
    try:
        scaling.figure(points, args.out / 'scaling.png', args.horizon)
        write_text_atomic(args.out / 'scaling.md',
                          scaling.markdown(points, command, args.horizon))
        write_text_atomic(args.out / 'scaling.json', json.dumps(
            {'command': command, 'points': points}, indent=1, default=float))
    except OSError as exc:
        raise UserError(f'cannot write the report into --out {args.out}: '
                        f'{exc.strerror or exc}') from None
    print(f'wrote {args.out}/scaling.md, scaling.png ({len(points)} points)')
    return 0
