"""Replay a ROS 1 (TartanDrive) or ROS 2 bag through the nodes, open loop, and report.

Starts bag_replay_node (the recorded /cmd goes to /recorded/cmd), costmap_node, map_node
and mppi_node (use_sim_time on the bag's /clock) as processes; the recording drives the
vehicle and the controller's commands are only recorded. Writes, in --out: replay.md and
replay.json (per-topic rates, end-to-end latency from sensor stamp to command, control-rate
misses, the plans' open-loop error against the recorded odometry, what the replay could not
keep up with), the node logs and the monitor's records. Example:

  piaug simulate --out /tmp/sim --duration 30 --profile balanced
  piaug replay /tmp/sim/balanced_seed0.bag --model models/piaug.pt --rate 1
"""

import argparse
import json
import pathlib
import sys

from piaug_nav.core import paths
from piaug_nav.core.errors import UserError
from piaug_nav.core.waypoints import load_waypoints
from piaug_nav.tools.commands import argtypes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the replay options."""
    parser.add_argument('bag', type=argtypes.name, help='ROS 1 .bag file or ROS 2 bag directory')
    parser.add_argument('--model', default='models/piaug.pt', type=argtypes.name,
                        help='model file')
    parser.add_argument('--rate', type=argtypes.positive, default=1.0, help='playback rate factor')
    parser.add_argument('--start', type=argtypes.real(0.0, 1e9), default=0.0,
                        help='s into the bag')
    parser.add_argument('--duration', type=argtypes.real(0.0, 1e9), default=0.0,
                        help='s to play (0 = all)')
    parser.add_argument('--waypoints', default='',
                        help='mission file (default: every 10 m along the recorded path)')
    parser.add_argument('--samples', type=argtypes.samples, default=0,
                        help='MPPI samples (default: params/mppi.yaml, 2048)')
    parser.add_argument('--conventions', default='params/tartandrive.yaml',
                        help='dataset conventions and topics for every node (default '
                        'params/tartandrive.yaml: twist frame and heading offset auto = '
                        'detected from the bag; the metadata of a simulator bag sets its own)')
    parser.add_argument('--out', type=argtypes.path, default=pathlib.Path('reports/replay'),
                        help='output directory (default reports/replay)')
    parser.add_argument('--record', action='store_true',
                        help='write an MCAP ROS 2 bag of the run (<out>/recording)')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')


def run(args: argparse.Namespace) -> int:
    """Replay, write the report, print where it is."""
    from piaug_nav.tools.replay.run import ReplayRun, run_replay
    if not args.rate > 0 or args.start < 0 or args.duration < 0:
        raise UserError('--rate must be > 0, --start and --duration >= 0')
    from piaug_nav.core.dynamics.modelfile import load_model
    if not paths.resolve(args.model).is_file():
        raise UserError(f'model file {args.model} '
                        f'{paths.not_a_file(paths.resolve(args.model))}')
    load_model(paths.resolve(args.model))  # a bad file: one line and exit 2, before any node
    if args.conventions and not paths.resolve(args.conventions).is_file():
        raise UserError(f'conventions file {args.conventions} '
                        f'{paths.not_a_file(paths.resolve(args.conventions))}')
    if args.waypoints and not pathlib.Path(args.waypoints).is_file():
        raise UserError(f'waypoint file {args.waypoints} {paths.not_a_file(args.waypoints)}')
    if args.waypoints:  # a malformed file: one line and exit 2, before any node (mppi_node's
        load_waypoints(args.waypoints)  # own check would end the run with its exit 2)
    if args.samples < 0 or args.samples == 1:
        raise UserError('--samples must be 0 (params) or at least 2')
    spec = ReplayRun(bag=args.bag, model=args.model, rate=args.rate, start=args.start,
                     duration=args.duration, waypoints=args.waypoints,
                     conventions=args.conventions, num_samples=args.samples,
                     record=args.record)

    def progress(line: str) -> None:
        if not args.quiet:
            print(f'[replay] {line}', file=sys.stderr, flush=True)
    report = run_replay(spec, args.out, progress)
    print(report.read_text())
    print(f'report: {report} (and replay.json)')
    error = json.loads(report.with_name('replay.json').read_text()).get('error')
    if error:  # a node died or the bag did not finish: the report says so, the exit code too
        lines = [line for line in error.splitlines() if line.strip()]
        what = lines[0] if len(lines) == 1 else f'{lines[0].split(":")[0]}: {lines[-1]}'
        print(f'piaug replay: the run failed: {what} ({report})', file=sys.stderr)
        return 1
    return 0
