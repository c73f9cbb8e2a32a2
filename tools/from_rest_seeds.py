"""The from-rest closed-loop case over MPPI seeds and sample counts (issue 15).

The plant, goal and controller of ``test_from_rest_beside_a_goal_behind_it_reaches_it_within_15_s``
(``test/helpers/sim_plant.drive``: the simulator's truth vehicle from rest, the goal 5 m
behind and to the left, radius 1 m, 15 s; the network models see the simulated camera and
lidar maps), run for each seed and K given; prints one line per run and, with ``--json``,
writes them. Usage (repository root)::

    python tools/from_rest_seeds.py --model models/piaug.pt --samples 256 2048 --seeds 0 1 2
    python tools/from_rest_seeds.py --model models/piaug.pt --seeds 0 --limit 30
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


def run(model_path: str, samples: int, seed: int, limit: float = LIMIT) -> dict:
    """Return one run's outcome: reached, when, how close, wall seconds."""
    from helpers.sim_plant import drive
    model = load_model(model_path)
    cfg = ControllerConfig(require_costmap=False, require_steering=False,
                           mppi=cc.MPPIConfig(num_samples=samples, seed=seed))
    t0 = time.perf_counter()
    _, decisions, xy, _ = drive(model, [GOAL], RADIUS, limit, cfg,
                                observed=model.method != 'kbm')
    d = np.linalg.norm(xy - np.array(GOAL), axis=1)
    return {'model': model_path, 'samples': samples, 'seed': seed,
            'status': decisions[-1].status.name, 'sim_s': round(0.1 * len(decisions), 2),
            'closest_m': round(float(d.min()), 3), 'closest_at_s': round(0.1 * int(d.argmin()), 2),
            'wall_s': round(time.perf_counter() - t0, 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--model', nargs='+', default=['models/piaug.pt'])
    ap.add_argument('--samples', type=int, nargs='+', default=[2048])
    ap.add_argument('--seeds', type=int, nargs='+', default=[0])
    ap.add_argument('--json', default='')
    ap.add_argument('--limit', type=float, default=LIMIT,
                    help=f'simulated seconds per run (default {LIMIT:g}, as the test)')
    args = ap.parse_args(argv)
    rows = []
    for model in args.model:
        for k in args.samples:
            for seed in args.seeds:
                r = run(model, k, seed, args.limit)
                rows.append(r)
                print(f'{model} K={k} seed {seed}: {r["status"]} after {r["sim_s"]} s, closest '
                      f'{r["closest_m"]:.2f} m at {r["closest_at_s"]} s ({r["wall_s"]} s wall)',
                      flush=True)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(rows, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
