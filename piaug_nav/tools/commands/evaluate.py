"""Compare dynamics model files per velocity domain and maneuver group (paper V-A..V-C).

Every model (the KBM file and the networks share one interface, loaded with ``load_model``)
is rolled out from the same sequences of --data; errors are averaged over the horizon
(position L2 of x, y; wrapped yaw; speed) and over the Table I groups: velocity domains
(Fig. 4-like bar chart) and the 27 (V, Theta, Psi) subgroups (Fig. 5-like KBM vs PIAug
heatmaps with sequence counts). Writes Markdown, CSV, PNG and JSON into --out. Settings:
node ``evaluate`` of --params (params/evaluate.yaml). Example:

  piaug evaluate --data runs/data/eval --out docs/results/eval
      --models models/kbm.pt models/vanilla.pt models/pinn.pt models/piaug.pt
"""

import argparse
import dataclasses
import pathlib
import shlex
import sys
import time

from piaug_nav.core import paths
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import make_output_dir
from piaug_nav.tools.commands import argtypes

DEFAULT_PARAMS = pathlib.Path('params/evaluate.yaml')
MAX_HORIZON = 100_000  # steps (10 000 s): beyond any bag, and beyond what allocates


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the evaluate options."""
    parser.add_argument('--data', required=True, type=argtypes.name,
                        help='dataset directory (piaug extract)')
    parser.add_argument('--models', nargs='+', required=True, type=argtypes.name,
                        help='model files (.pt)')
    parser.add_argument('--out', required=True, type=argtypes.path, help='report directory')
    parser.add_argument('--params', type=argtypes.path, default=DEFAULT_PARAMS,
                        help='settings (default params/evaluate.yaml)')
    parser.add_argument('--horizon', type=argtypes.integer(1, MAX_HORIZON), nargs='+',
                        default=None, help='override the horizons T (steps)')
    parser.add_argument('--stride', type=argtypes.integer(1, MAX_HORIZON), default=0,
                        help='override the stride')
    parser.add_argument('--split', default='', help='override the split (all, train, val)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


def _config(args: argparse.Namespace):
    from piaug_nav.core.config import load_config
    from piaug_nav.core.evaluation.evaluate import EvaluateConfig
    params = paths.resolve(str(args.params))  # else the package's params/
    if params.is_file():
        cfg = load_config(params, 'evaluate', EvaluateConfig)
    elif args.params == DEFAULT_PARAMS and not params.exists():
        cfg = EvaluateConfig()  # no params/ (an installed package without it): the defaults
    else:
        raise UserError(f'--params {args.params} {paths.not_a_file(params)}')
    changes = {}
    if args.horizon:
        changes['horizons'] = tuple(args.horizon)
    if args.stride:
        changes['stride'] = args.stride
    if args.split:
        changes['split'] = args.split
    try:
        cfg = dataclasses.replace(cfg, **changes)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if max(cfg.horizons) > MAX_HORIZON:  # from the params file (--horizon is bounded)
        raise UserError(f'horizons must be at most {MAX_HORIZON} steps, got {max(cfg.horizons)}')
    return cfg


def run(args: argparse.Namespace) -> int:
    """Evaluate, write the report, print where it is."""
    cfg = _config(args)
    if args.out.exists() and not args.out.is_dir():
        raise UserError(f'--out {args.out} exists and is not a directory')
    import torch
    from tqdm import tqdm

    from piaug_nav.core.data.dataset import check_dt, Dataset
    from piaug_nav.core.dynamics.modelfile import load_models
    from piaug_nav.core.evaluation.evaluate import evaluate
    from piaug_nav.core.evaluation.report import write_report
    data = Dataset(args.data)
    models = load_models(args.models)
    for model in models:
        check_dt(data, model.dt, f'model {model.path}')
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    counts = {t: len(data.windows(t, cfg.split, cfg.stride)) for t in cfg.horizons}
    empty = [t for t, n in counts.items() if n == 0]
    if empty:  # a horizon beyond every bag: no sequence to roll out
        raise UserError(f'{args.data} has no sequence of {min(empty)} steps '
                        f'(split {cfg.split}): give a shorter --horizon')
    total = sum(counts.values())
    make_output_dir(args.out)  # before the work: a report that cannot be written is lost
    command = ' '.join(['piaug', 'evaluate', '--data', shlex.quote(args.data), '--models']
                       + [shlex.quote(m) for m in args.models] + ['--out', str(args.out)]
                       + (['--params', str(args.params)]
                          if paths.resolve(str(args.params)).is_file() else [])
                       + (['--horizon'] + [str(t) for t in args.horizon] if args.horizon else [])
                       + (['--stride', str(args.stride)] if args.stride else [])
                       + (['--split', args.split] if args.split else []))
    start = time.perf_counter()
    with tqdm(total=total * len(models), unit='seq', file=sys.stderr, disable=args.quiet,
              desc='evaluate') as bar:
        results = evaluate(models, data, cfg, bar.update)
    seconds = time.perf_counter() - start
    try:
        write_report(results, data, args.out, command, seconds)
    except OSError as exc:
        raise UserError(f'cannot write the report into --out {args.out}: '
                        f'{exc.strerror or exc}') from None
    print(f'wrote {args.out}/report.md ({total} sequences x {len(models)} models in '
          f'{seconds:.0f} s)')
    return 0
