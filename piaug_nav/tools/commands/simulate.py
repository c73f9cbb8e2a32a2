"""Drive the built-in simulator and write a TartanDrive-format bag (simulated data).

Writes, in --out: the bag (<profile>_seed<N>.bag, or a ROS 2 bag directory with
--format ros2), <stem>_truth.npz (the true state at every integration step) and <stem>.yaml
(every simulator parameter, the seed and the topics; World.from_metadata rebuilds the world
from it). Parameters come from --params (default: the built-in defaults of SimConfig;
params/sim.yaml sets only the seed); --profile and --seed override theirs. The same seed
gives the same messages.
"""

import argparse
import dataclasses
import sys

from piaug_nav.core.errors import UserError
from piaug_nav.tools.commands import argtypes

MAX_DURATION = 24 * 3600.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the simulate options."""
    parser.add_argument('--out', required=True, type=argtypes.path, help='output directory')
    parser.add_argument('--duration', required=True,
                        type=argtypes.real(0.0, MAX_DURATION, low_open=True),
                        help='simulated seconds')
    parser.add_argument('--profile', required=True, choices=('low', 'balanced', 'figure8'),
                        help='driver profile: low (<= 3 m/s, training domain), balanced '
                        '(0-7 m/s, evaluation domain) or figure8 (the course of the paper)')
    parser.add_argument('--seed', type=argtypes.seed, default=0, help='run seed (default 0)')
    parser.add_argument('--start', choices=('origin', 'random'), default=None,
                        help='origin: (0, 0) in the flat disc; random: a random clear pose '
                        'outside it, so a slow drive meets the whole world (default: the '
                        "params' driver.start, origin)")
    parser.add_argument('--format', choices=('ros1', 'ros2'), default='ros1',
                        help='ros1 .bag like TartanDrive (default) or a ROS 2 bag')
    parser.add_argument('--params', type=argtypes.path, default=None,
                        help='simulator parameter file (node sim_node), e.g. params/sim.yaml')
    parser.add_argument('--name', default='', help='file stem (default <profile>_seed<N>)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


def _config(args: argparse.Namespace):
    from piaug_nav.core.sim.config import SimConfig
    from piaug_nav.core.sim.metadata import load_sim_config
    config = load_sim_config(args.params) if args.params is not None else SimConfig()
    try:
        driver = dataclasses.replace(config.driver, profile=args.profile,
                                     **({'start': args.start} if args.start else {}))
        return dataclasses.replace(config, seed=args.seed, driver=driver)
    except ValueError as exc:
        raise UserError(str(exc)) from None


def _command_line(args: argparse.Namespace) -> str:
    words = ['piaug', 'simulate', '--out', str(args.out), '--duration', f'{args.duration:g}',
             '--profile', args.profile, '--seed', str(args.seed), '--format', args.format]
    if args.start:
        words += ['--start', args.start]
    if args.params is not None:
        words += ['--params', str(args.params)]
    return ' '.join(words + (['--name', args.name] if args.name else []))


def run(args: argparse.Namespace) -> int:
    """Record one run; print the files written."""
    if not 0 < args.duration <= MAX_DURATION:
        raise UserError(f'--duration must be in (0, {MAX_DURATION:.0f}] seconds, '
                        f'got {args.duration}')
    if args.seed < 0:
        raise UserError(f'--seed must be >= 0, got {args.seed}')
    if args.name and (('/' in args.name) or args.name.startswith('.')):
        raise UserError(f'--name must be a plain file stem, got {args.name!r}')
    if args.out.exists() and not args.out.is_dir():
        raise UserError(f'--out {args.out} exists and is not a directory')
    config = _config(args)
    from tqdm import tqdm

    from piaug_nav.core.sim.record import check_targets, record, run_files
    stem = args.name or f'{config.driver.profile}_seed{config.seed}'
    check_targets(run_files(args.out, stem, args.format), args.format)  # before any work
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f'cannot create --out {args.out}: {exc.strerror}') from None
    with tqdm(total=round(args.duration, 3), unit='sim s', file=sys.stderr, disable=args.quiet,
              desc=f'simulate {args.profile}', bar_format='{l_bar}{bar}| {n:.1f}/{total} '
              '[{elapsed}<{remaining}, {rate_fmt}]') as bar:
        def progress(done: float) -> None:
            bar.update(done - bar.n)
        try:
            files = record(config, args.duration, args.out, args.format, args.name, progress,
                           command=_command_line(args))
        except OSError as exc:
            raise UserError(f'cannot write the run into --out {args.out}: '
                            f'{exc.strerror or exc}') from None
    for path in files:
        print(path)
    return 0
