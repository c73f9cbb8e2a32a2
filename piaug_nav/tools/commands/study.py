"""Studies over the training pipeline.

``piaug study scaling``: position error at V_low and
V_high against minutes of training data for the fitted KBM, Vanilla, PINN and PIAug (issue
14), resumable (finished pieces are kept in --work). Example (what `make scaling` runs):

  piaug study scaling --data build/models/data/train --val-data build/models/data/val
      --eval-data build/models/data/eval_a --minutes 5 15 30 60 --out docs/results/scaling
"""

import argparse
import json
import pathlib
import sys

from piaug_nav.core.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the study options."""
    parser.add_argument('study', choices=('scaling',), help='which study')
    parser.add_argument('--data', required=True, help='training dataset (low speed)')
    parser.add_argument('--val-data', required=True, help='validation dataset (other worlds)')
    parser.add_argument('--eval-data', required=True, help='evaluation dataset')
    parser.add_argument('--minutes', type=float, nargs='+', required=True,
                        help='minutes of training data per point')
    parser.add_argument('--out', required=True, type=pathlib.Path, help='report directory')
    parser.add_argument('--work', type=pathlib.Path, default=pathlib.Path('runs/scaling'),
                        help='models and point results (resume state), default runs/scaling')
    parser.add_argument('--config', type=pathlib.Path, default=pathlib.Path(
        'params/train.yaml'), help='training parameters (default params/train.yaml)')
    parser.add_argument('--epochs', type=int, default=10, help='epochs at most per training')
    parser.add_argument('--patience', type=int, default=3, help='early-stopping patience')
    parser.add_argument('--nproc', type=int, default=1, help='processes per training')
    parser.add_argument('--horizon', type=int, default=20, help='evaluation horizon T')


def run(args: argparse.Namespace) -> int:
    """Run (or resume) the study, write table, PNG and JSON."""
    from piaug_nav.core.data.dataset import Dataset, relative
    from piaug_nav.core.fileio import write_text_atomic
    from piaug_nav.tools.experiments import scaling
    if min(args.minutes) <= 0 or args.epochs < 1 or args.patience < 0 or args.horizon < 1:
        raise UserError('--minutes > 0, --epochs >= 1, --patience >= 0, --horizon >= 1')
    available = Dataset(args.data).minutes()
    for path in (args.val_data, args.eval_data):
        Dataset(path)
    minutes = sorted(set(args.minutes))
    too_many = [m for m in minutes if m > available + 1e-6]
    if too_many:
        raise UserError(f'{args.data} holds {available:.1f} min of driving, fewer than '
                        f'{", ".join(f"{m:g}" for m in too_many)}')
    points = [scaling.run_point(m, args, lambda text: print(text, file=sys.stderr,
                                                            flush=True)) for m in minutes]
    command = ' '.join(['piaug', 'study', 'scaling', '--data', relative(args.data),
                        '--val-data', relative(args.val_data), '--eval-data',
                        relative(args.eval_data), '--minutes']
                       + [f'{m:g}' for m in minutes]
                       + ['--epochs', str(args.epochs), '--patience', str(args.patience),
                          '--horizon', str(args.horizon), '--out', relative(args.out)])
    args.out.mkdir(parents=True, exist_ok=True)
    scaling.figure(points, args.out / 'scaling.png', args.horizon)
    write_text_atomic(args.out / 'scaling.md', scaling.markdown(points, command, args.horizon))
    write_text_atomic(args.out / 'scaling.json', json.dumps(
        {'command': command, 'points': points}, indent=1, default=float))
    print(f'wrote {args.out}/scaling.md, scaling.png ({len(points)} points)')
    return 0
