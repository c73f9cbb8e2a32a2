"""The from-rest closed-loop case over MPPI seeds and sample counts (issue 15).

The plant, goal and controller of ``test_from_rest_beside_a_goal_behind_it_reaches_it_within_15_s``
(``test/helpers/sim_plant.drive``: the simulator's truth vehicle from rest, the goal 5 m
behind and to the left, radius 1 m, 15 s; the network models see the simulated camera and
lidar maps), run for each seed and K given; prints one line per run and, with ``--json``,
writes them. Usage (repository root)::

    python tools/from_rest_seeds.py --model models/piaug.pt --samples 256 2048 --seeds 0 1 2
    python tools/from_rest_seeds.py --model models/piaug.pt --seeds 0 --limit 30
    python tools/from_rest_seeds.py --model models/piaug.pt --switch-fractions --trace

``--switch-fractions`` with no value runs without the two-segment primitives (the
controller's other default kept); ``--trace`` prints, every second, the vehicle's position,
speed and steer and where the chosen plan put it 1 s later beside where it went.
"""

import argparse
import json
import pathlib
import sys
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO / 'test'), str(REPO)]

import numpy as np  # noqa: E402

from piaug_nav.core.control import config as cc  # noqa: E402
from piaug_nav.core.control.controller import ControllerConfig  # noqa: E402
from piaug_nav.core.dynamics.modelfile import load_model  # noqa: E402

GOAL, RADIUS, LIMIT = (-4.0, 3.0), 1.0, 15.0


def run(model_path: str, samples: int, seed: int, limit: float = LIMIT,
        switch_fractions=cc.MPPIConfig.switch_fractions, trace: bool = False) -> dict:
    """Return one run's outcome: reached, when, how close, wall seconds."""
    from helpers.sim_plant import drive
    model = load_model(model_path)
    cfg = ControllerConfig(require_costmap=False, require_steering=False,
                           mppi=cc.MPPIConfig(num_samples=samples, seed=seed,
                                              switch_fractions=tuple(switch_fractions)))
    t0 = time.perf_counter()
    _, decisions, xy, speed = drive(model, [GOAL], RADIUS, limit, cfg,
                                    observed=model.method != 'kbm')
    d = np.linalg.norm(xy - np.array(GOAL), axis=1)
    if trace:
        print_trace(decisions, xy, speed, d)
    return {'model': model_path, 'samples': samples, 'seed': seed,
            'status': decisions[-1].status.name, 'sim_s': round(0.1 * len(decisions), 2),
            'closest_m': round(float(d.min()), 3), 'closest_at_s': round(0.1 * int(d.argmin()), 2),
            'wall_s': round(time.perf_counter() - t0, 1)}


def print_trace(decisions, xy, speed, dist) -> None:
    """Print every 1 s: true pose, speed, steer, distance, plan 1 s ahead vs the truth."""
    for i in range(0, len(decisions), 10):
        line = (f'  t={0.1 * i:5.1f} s xy=({xy[i, 0]:6.2f}, {xy[i, 1]:6.2f}) '
                f'v={speed[i]:4.2f} steer={decisions[i].steer:5.2f} to goal {dist[i]:5.2f} m')
        plan = decisions[i].plan
        if plan is not None and i + 10 < len(xy):
            ahead = plan.states[9, :2].numpy()  # after 10 steps of the plan
            line += (f'; plan at +1 s ({ahead[0]:6.2f}, {ahead[1]:6.2f}), truth '
                     f'({xy[i + 10, 0]:6.2f}, {xy[i + 10, 1]:6.2f}): '
                     f'{np.linalg.norm(ahead - xy[i + 10]):4.2f} m apart')
        print(line, flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--model', nargs='+', default=['models/piaug.pt'])
    ap.add_argument('--samples', type=int, nargs='+', default=[2048])
    ap.add_argument('--seeds', type=int, nargs='+', default=[0])
    ap.add_argument('--json', default='')
    ap.add_argument('--limit', type=float, default=LIMIT,
                    help=f'simulated seconds per run (default {LIMIT:g}, as the test)')
    ap.add_argument('--switch-fractions', type=float, nargs='*',
                    default=list(cc.MPPIConfig.switch_fractions),
                    help='mppi.switch_fractions (none: no two-segment primitives)')
    ap.add_argument('--trace', action='store_true', help='print each run every second')
    args = ap.parse_args(argv)
    rows = []
    for model in args.model:
        for k in args.samples:
            for seed in args.seeds:
                r = run(model, k, seed, args.limit, args.switch_fractions, args.trace)
                rows.append(r)
                print(f'{model} K={k} seed {seed}: {r["status"]} after {r["sim_s"]} s, closest '
                      f'{r["closest_m"]:.2f} m at {r["closest_at_s"]} s ({r["wall_s"]} s wall)',
                      flush=True)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(rows, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
