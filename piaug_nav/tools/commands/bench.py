"""Benchmarks: each prints a table and writes JSON (``piaug bench NAME --json PATH``).

Each benchmark lives in ``piaug_nav.tools.bench.<name>`` with ``add_arguments(parser)`` and
``run(args) -> int``; one that is not there yet says so. Targets are ratios against a
baseline measured in the same run, never absolute times.
"""

import argparse
import importlib
import importlib.util
import pathlib
import sys

BENCHES = (
    ('rollout', 'dynamics model rollouts: KBM, NN, NN_OPT vs a bare GRU (Table 2)', 3),
    ('sim', 'simulator real-time factor, dynamics alone and with all sensors', 4),
    ('mapping', 'KISS-ICP registration, gridmap, costmap and local maps per scan', 6),
    ('mppi', 'MPPI iteration, KBM and PIAug, NN vs NN_OPT, vs pytorch_mppi', 7),
)


def _available(name: str) -> bool:
    return importlib.util.find_spec(f'piaug_nav.tools.bench.{name}') is not None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add one subparser per benchmark."""
    sub = parser.add_subparsers(dest='bench', metavar='BENCH', required=True)
    for name, help_text, issue in BENCHES:
        if _available(name):
            mod = importlib.import_module(f'piaug_nav.tools.bench.{name}')
            p = sub.add_parser(name, help=help_text, description=mod.__doc__)
            mod.add_arguments(p)
            p.set_defaults(bench_run=mod.run)
        else:
            p = sub.add_parser(name, help=f'{help_text} [not implemented yet]')
            p.set_defaults(bench_run=_missing(name, issue), takes_any_arguments=True)


def _missing(name: str, issue: int):
    def run(args: argparse.Namespace) -> int:
        print(f'piaug bench {name}: not implemented yet (issue #{issue})', file=sys.stderr)
        return 1
    return run


def check_output(path: str, flag: str = '--json') -> None:
    """Raise UserError unless a file can be written at ``path`` (checked before measuring)."""
    from piaug_nav.core.errors import UserError
    from piaug_nav.core.fileio import probe_write
    target = pathlib.Path(path)
    if target.is_dir():
        raise UserError(f'{flag} {path} is a directory; give a file name')
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        probe_write(target.parent)
    except OSError as exc:
        raise UserError(f'{flag} {path}: cannot write there ({exc.strerror})') from None


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmark (its --json path checked first: a result is never lost)."""
    if getattr(args, 'json', ''):
        check_output(args.json)
    return args.bench_run(args)
