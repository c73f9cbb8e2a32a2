"""Closed-loop figure-8 (paper V-D, Table III) through the real node graph, on the simulator.

Each run starts sim_node (lockstep: the simulated clock waits for the graph, so results do
not depend on the CPU), costmap_node, map_node and mppi_node as processes, drives the
figure-8 course (10 m waypoint spacing) with the given model file and reports successes out
of --runs and the mean speed without the acceleration and deceleration phases. Writes, in
--out: figure8.md and figure8.json (Table III-like summary and every run),
figure8_<model>_r<radius>.png (trajectories, waypoints, goal circles) and one directory per
run (node logs, ground truth, monitor records). Results are SIMULATED. Example:

  piaug figure8 --model models/piaug.pt models/kbm.pt --goal-radius 4 1 --runs 3
"""

import argparse
import dataclasses
import pathlib
import shlex
import sys

from piaug_nav.core import paths
from piaug_nav.core.errors import UserError
from piaug_nav.tools.commands import argtypes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the figure8 options."""
    parser.add_argument('--model', nargs='+', default=['models/piaug.pt'], type=argtypes.name,
                        help='model file(s) (default models/piaug.pt)')
    parser.add_argument('--goal-radius', nargs='+', type=argtypes.positive, default=None,
                        help='goal radius in m, one or more (paper: 4 and 1; default: params)')
    parser.add_argument('--max-speed', type=argtypes.positive, default=None,
                        help='speed target and limit in m/s (paper: 5; default: params)')
    parser.add_argument('--runs', type=argtypes.integer(1, 1000), default=None,
                        help='runs per model and radius')
    parser.add_argument('--out', type=argtypes.path, default=pathlib.Path('reports/figure8'),
                        help='output directory (default reports/figure8)')
    parser.add_argument('--params', nargs='+', default=['params/figure8.yaml'],
                        help='experiment params, one or more files, later ones override '
                             '(section figure8; the other sections override those of the '
                             'nodes; default params/figure8.yaml)')
    parser.add_argument('--waypoints', type=argtypes.natural, default=None,
                        help='use only the first N waypoints (a shortened course)')
    parser.add_argument('--samples', type=argtypes.samples, default=None,
                        help='MPPI samples (default: params/figure8.yaml: 2048, the '
                        'paper; 512 is the "fits this CPU" variant)')
    parser.add_argument('--time-limit', type=argtypes.positive, default=None,
                        help='simulated seconds per run (default: params)')
    parser.add_argument('--seed', type=argtypes.seed, default=None,
                        help='run k uses simulator seed SEED + k (the simulated world and '
                             'its sensor noise; MPPI seed k); other seeds than the default 0 '
                             'show whether a result holds (default: params)')
    parser.add_argument('--resume', action='store_true',
                        help='read back the runs that finished earlier in --out instead of '
                             'running them again')
    parser.add_argument('--record', action='store_true',
                        help='write an MCAP ROS 2 bag per run (<run dir>/recording)')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')


def config(args: argparse.Namespace):
    """Return the Figure8Config of the params file with the command-line overrides."""
    from piaug_nav.core.config import load_config
    from piaug_nav.tools.experiments.figure8 import Figure8Config
    params = [paths.resolve(p) for p in args.params]
    for given, path in zip(args.params, params):
        if not path.is_file():
            raise UserError(f'params file {given} {paths.not_a_file(path)}')
    cfg = load_config(params, 'figure8', Figure8Config)
    changes = {k: v for k, v in (('max_speed', args.max_speed), ('runs', args.runs),
                                 ('waypoints', args.waypoints), ('num_samples', args.samples),
                                 ('time_limit', args.time_limit), ('seed', args.seed))
               if v is not None}
    if getattr(args, 'record', False):
        changes['record'] = True
    if args.goal_radius:
        changes['goal_radius'] = args.goal_radius[0]
    try:
        return dataclasses.replace(cfg, **changes), params
    except ValueError as exc:
        raise UserError(str(exc)) from None


def command_line(args: argparse.Namespace, cfg, radii) -> str:
    """Return the command that reproduces this run (every setting spelled out)."""
    words = ['piaug', 'figure8', '--model', *args.model, '--goal-radius',
             *(f'{r:g}' for r in radii), '--max-speed', f'{cfg.max_speed:g}', '--runs',
             str(cfg.runs), '--samples', str(cfg.num_samples), '--params', *args.params,
             '--out', str(args.out)]
    if cfg.waypoints:
        words += ['--waypoints', str(cfg.waypoints)]
    if cfg.seed:
        words += ['--seed', str(cfg.seed)]
    if cfg.record:
        words.append('--record')
    return ' '.join(shlex.quote(w) for w in words)


def run(args: argparse.Namespace) -> int:
    """Run the experiment; print the table and where the report and plots are."""
    from piaug_nav.tools.experiments.figure8 import run_errors, run_experiment, summarise
    from piaug_nav.tools.experiments.figure8_report import table, write_report
    cfg, params = config(args)
    radii = args.goal_radius or [cfg.goal_radius]
    if min(radii) <= 0:
        raise UserError('--goal-radius must be positive')
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f'cannot create --out {args.out}: {exc.strerror}') from None
    command = command_line(args, cfg, radii)

    def progress(line: str) -> None:
        if not args.quiet:
            print(f'[figure8] {line}', file=sys.stderr, flush=True)
    results = run_experiment(args.model, radii, cfg, args.out, params, progress,
                             resume=args.resume)
    report = write_report(args.out, results, cfg, command)
    print(table(summarise(results)))
    print(f'report: {report}')
    errors = run_errors(results)
    if errors:
        print(f'piaug figure8: {errors}', file=sys.stderr)
    return 1 if errors else 0
