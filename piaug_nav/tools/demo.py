"""``make demo``: the project's main job, the closed-loop figure-8 with PIAug and with the KBM.

The paper's Table III protocol (V-D) on the built-in simulator, through the real node graph
(sim_node in lockstep, costmap_node, map_node, mppi_node): goal radius 4 m and 1 m, speed up
to 5 m/s, ``DEMO_RUNS`` runs per model and radius (default 1; the paper uses 3:
``make demo DEMO_RUNS=3``), the paper's 2048 MPPI samples (``DEMO_SAMPLES=512`` for the
variant whose solve fits the 100 ms tick on 2 CPU cores). Models: the shipped
``models/piaug.pt`` and ``models/kbm.pt`` (``make models`` produces them); a missing KBM falls
back to the lab-constant ``models/kbm_lab.pt``, a missing PIAug model is skipped, each with a
line saying so. Prints progress, the Table III-like comparison, the paper's Table III beside
it and where the report and plots are (``reports/demo/``). Results are SIMULATED.
"""

import argparse
import os
import pathlib
import sys
import time
from typing import List, NamedTuple, Optional

from piaug_nav.core import paths
from piaug_nav.tools.commands import argtypes

RADII = (4.0, 1.0)
# The paper's Table III (real Viking, 3 runs each): (goal radius, model) -> (successes, m/s)
PAPER_TABLE_III = {(4.0, 'KBM'): (3, 3.91), (4.0, 'PIAug'): (3, 4.36),
                   (1.0, 'KBM'): (0, None), (1.0, 'PIAug'): (3, 3.47)}
OUT = pathlib.Path('reports/demo')


class Choice(NamedTuple):
    """A model the demo runs, and a note when it is a fallback (or skipped: path None)."""

    label: str
    path: Optional[pathlib.Path]
    note: str


def choose_models(models_dir: pathlib.Path) -> List[Choice]:
    """Return the PIAug and KBM choices for the models that exist in ``models_dir``."""
    piaug, kbm, lab = (models_dir / n for n in ('piaug.pt', 'kbm.pt', 'kbm_lab.pt'))
    out = []
    if piaug.is_file():
        out.append(Choice('PIAug', piaug, ''))
    else:
        out.append(Choice('PIAug', None, f'{piaug} is missing (make models trains it): '
                                         'PIAug is not run'))
    if kbm.is_file():
        out.append(Choice('KBM', kbm, ''))
    elif lab.is_file():
        out.append(Choice('KBM', lab, f'{kbm} is missing (make models fits it): using the '
                                      f'lab-constant KBM {lab.name} instead'))
    else:
        out.append(Choice('KBM', None, f'neither {kbm} nor {lab} exists: KBM is not run'))
    return out


def main(argv: Optional[List[str]] = None) -> int:
    """Run the demo; return the exit code."""
    parser = argparse.ArgumentParser(prog='make demo', description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=argtypes.integer(1, 1000),
                        default=os.environ.get('DEMO_RUNS', '1'))  # a string: checked by the type
    parser.add_argument('--samples', type=argtypes.samples,
                        default=os.environ.get('DEMO_SAMPLES', '0'),
                        help="MPPI samples (default: params/figure8.yaml, the paper's 2048)")
    parser.add_argument('--out', type=argtypes.path, default=OUT)
    parser.add_argument('--dry-run', action='store_true', help='print the plan, run nothing')
    args = parser.parse_args(argv)
    choices = choose_models(paths.models_dir())
    print('piaug_nav demo: closed-loop figure-8 (paper V-D, Table III), PIAug vs KBM, goal '
          f'radius {" m and ".join(f"{r:g}" for r in RADII)} m, {args.runs} run(s) each, '
          'through sim_node (lockstep), costmap_node, map_node and mppi_node. SIMULATED.')
    for c in choices:
        print(f'  {c.label}: {c.path or "-"}' + (f'  [{c.note}]' if c.note else ''))
    models = [str(c.path) for c in choices if c.path is not None]
    args.labels = [c for c in choices if c.path is not None]
    if not models:
        print('No model to run. `make models` produces them.', file=sys.stderr)
        return 1
    runs = len(models) * len(RADII) * args.runs
    print(f'  {runs} runs of about 1.5-3 min each on 2 CPU cores (more when the cores are '
          f'shared); progress below. Output: {args.out}/')
    if args.dry_run:
        return 0
    return _run(models, args)


def _run(models: List[str], args: argparse.Namespace) -> int:
    import dataclasses

    from piaug_nav.core.config import load_config
    from piaug_nav.tools.experiments.figure8 import Figure8Config, plot_path, run_experiment
    from piaug_nav.tools.experiments.figure8 import run_errors, summarise
    from piaug_nav.tools.experiments.figure8_report import table, write_report
    params = paths.params_file('figure8.yaml')
    cfg = dataclasses.replace(load_config(params, 'figure8', Figure8Config), runs=args.runs)
    if args.samples:
        cfg = dataclasses.replace(cfg, num_samples=args.samples)
    start = time.monotonic()

    def progress(line: str) -> None:
        print(f'[demo {time.monotonic() - start:5.0f} s] {line}', flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    results = run_experiment(models, RADII, cfg, args.out, params, progress)
    from piaug_nav.core.data.dataset import relative  # the report names no machine path
    command = (f'make demo DEMO_RUNS={args.runs}  (= piaug figure8 --model '
               f'{" ".join(relative(m) for m in models)} --goal-radius 4 1 --runs {args.runs} '
               '--samples '
               f'{cfg.num_samples} --out {args.out})')
    report = write_report(args.out, results, cfg, command)
    rows = summarise(results)
    print('\nTable III-like comparison (SIMULATED; successes out of runs, mean speed without '
          'the acceleration and deceleration phases):\n')
    print(table(rows))
    labels = {pathlib.Path(c.path).stem: c.label for c in args.labels}
    print('\nBeside the paper (Table III: the real Viking; ours: SIMULATED):\n')
    print(beside_paper(rows, labels))
    print(f'\nreport: {report}')
    for r in rows:
        print(f'plot:   {plot_path(args.out, r["model"], r["goal_radius"])}')
    print(f'wall time: {time.monotonic() - start:.0f} s')
    errors = run_errors(results)
    if errors:
        print(f'make demo: {errors}', file=sys.stderr)
    return 1 if errors else 0


def beside_paper(rows: List[dict], labels: dict) -> str:
    """Return the paper's Table III beside ours (successes, mean speed) as Markdown."""
    lines = ['| goal radius (m) | model | paper: successes (of 3) | paper: mean speed (m/s) '
             '| ours (SIMULATED): successes | ours: mean speed (m/s) |',
             '|---|---|---|---|---|---|']
    for r in rows:
        label = labels.get(r['model'], r['model'])
        paper = PAPER_TABLE_III.get((float(r['goal_radius']), label))
        ok, speed = paper if paper else ('-', None)
        ours = r['mean_speed']
        lines.append(f'| {r["goal_radius"]:g} | {label} | {ok} | '
                     f'{"N/A" if speed is None else f"{speed:.2f}"} | '
                     f'{r["successes"]}/{r["runs"]} | '
                     f'{"N/A" if ours != ours else f"{ours:.2f}"} |')
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
