"""Whether two figure-8 reports of the same command repeat each other, run by run.

Compares every run directory (``<model>_r<radius>/run<k>``) of report A with the same one of
report B: the ground truth of every integration tick (``truth.npz``: every array but the
run's wall-clock summary) and the monitor's record of ``/cmd`` (values at the stamps both
recorded). Prints one line per run and writes the result as JSON with ``--json`` (paths
relative to the current directory). Exit 0 when every run repeats exactly, 1 otherwise.
Example::

  python tools/figure8_compare.py reports/f8_a reports/f8_b --json repeat.json
"""

import argparse
import json
import os
import pathlib
import sys

import numpy as np

from piaug_nav.core.records import load_records


def compare_run(a: pathlib.Path, b: pathlib.Path) -> dict:
    """Return how run directory ``b`` differs from ``a`` (``identical``: not at all)."""
    if not (b / 'truth.npz').is_file() or not (a / 'truth.npz').is_file():
        return {'identical': False, 'missing': True}
    with np.load(a / 'truth.npz') as ta, np.load(b / 'truth.npz') as tb:
        keys = sorted(set(ta.files) - {'info'})
        differ = sorted(k for k in keys if k not in tb.files
                        or not np.array_equal(ta[k], tb[k]))
        first = None
        if differ and ta['t'].shape == tb['t'].shape:
            rows = np.zeros(len(ta['t']), bool)
            for k in differ:
                if k in tb.files and ta[k].shape == tb[k].shape:
                    rows |= (ta[k] != tb[k]).reshape(len(rows), -1).any(axis=1)
            first = float(ta['t'][np.argmax(rows)]) if rows.any() else None
        steps = [int(len(ta['t'])), int(len(tb['t']))]
    cmds = [load_records(d / 'records.npz').get('/cmd') for d in (a, b)]
    common, same_cmd = 0, False
    if cmds[0] is not None and cmds[1] is not None:
        stamps, i, j = np.intersect1d(cmds[0].stamp, cmds[1].stamp, return_indices=True)
        common = int(len(stamps))
        same_cmd = common > 0 and bool(np.array_equal(cmds[0].values[i], cmds[1].values[j]))
    return {'identical': not differ and same_cmd, 'truth_differs': differ,
            'first_difference_s': first, 'steps': steps, 'cmd_common': common,
            'cmd_identical': same_cmd}


def compare(a: pathlib.Path, b: pathlib.Path) -> dict:
    """Return {run: compare_run} for every run directory of ``a``."""
    runs = sorted(p for p in a.glob('*_r*/run*') if p.is_dir())
    return {str(run.relative_to(a)): compare_run(run, b / run.relative_to(a)) for run in runs}


def _relative(path: pathlib.Path) -> str:
    return os.path.relpath(path.resolve(), pathlib.Path.cwd())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('a', type=pathlib.Path)
    parser.add_argument('b', type=pathlib.Path)
    parser.add_argument('--json', type=pathlib.Path)
    args = parser.parse_args(argv)
    runs = compare(args.a, args.b)
    if not runs:
        print(f'no run directories in {args.a}', file=sys.stderr)
        return 2
    for name, r in runs.items():
        if r.get('missing'):
            print(f'{name}: missing in one of the reports')
        elif r['identical']:
            print(f"{name}: identical ({r['steps'][0]} steps, {r['cmd_common']} commands)")
        else:
            print(f"{name}: differs (truth {', '.join(r['truth_differs']) or 'equal'}, from "
                  f"{r['first_difference_s']} s; commands "
                  f"{'equal' if r['cmd_identical'] else 'differ'})")
    same = sum(r['identical'] for r in runs.values())
    print(f'{same} of {len(runs)} runs repeat exactly')
    if args.json:
        args.json.write_text(json.dumps({'a': _relative(args.a), 'b': _relative(args.b),
                                         'identical': same, 'runs': runs}, indent=1) + '\n')
    return 0 if same == len(runs) else 1


if __name__ == '__main__':
    sys.exit(main())
