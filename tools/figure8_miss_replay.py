"""The missed-goal watchdog over recorded figure-8 runs: replayed from their statuses.

The watchdog (``control.config.MissConfig``, ``control.mission.MissWatch``) sees, on every
control step that reaches the solve, the pursued waypoint and the distance to it; the
monitor records exactly those two numbers per step (``/mppi/status``: ``waypoint_index``,
``waypoint_distance``, the latter as float32). This replays them through ``MissWatch`` with
the default configuration and prints, per run, where it fires (the misses of runs recorded
before the monitor's ``missed`` column) and how near it came otherwise (the largest rise of
the distance above its closest approach within ``near``, against ``margin``). A run in which
it never fires is the same with ``miss.factor`` < 1: until a miss, the watchdog changes
nothing. Example (the run folders of ``piaug figure8 --out OUT``)::

  python tools/figure8_miss_replay.py OUT/figure8.json --json misses.json
"""

import argparse
import json
import math
import pathlib
import sys

from piaug_nav.core.control.config import CostConfig, MissConfig
from piaug_nav.core.control.controller import Status
from piaug_nav.core.control.mission import MissWatch
from piaug_nav.core.records import load_records

SOLVED = (Status.OK, Status.NO_PLAN)  # the statuses of steps that went through the watchdogs


def replay(records: pathlib.Path, cfg: MissConfig = MissConfig()) -> dict:
    """Return {fired: [(t, waypoint_index, closest)], max_rise, steps} of one run's statuses."""
    rec = load_records(records).get('/mppi/status')
    if rec is None or not len(rec):
        return {'fired': [], 'max_rise': math.nan, 'steps': 0}
    watch = MissWatch(cfg, CostConfig().speed.limit)
    status, index = rec.column('status').astype(int), rec.column('waypoint_index').astype(int)
    distance = rec.column('waypoint_distance').astype(float)
    fired, max_rise, steps = [], 0.0, 0
    for k in range(len(status)):
        if status[k] not in SOLVED or index[k] < 0:
            continue
        steps += 1
        if watch.update(int(index[k]), float(distance[k])):
            fired.append((round(float(rec.stamp[k] - rec.stamp[0]), 2), int(index[k]),
                          round(watch.closest, 2)))
        elif watch.approaching and watch.closest < cfg.near:
            max_rise = max(max_rise, float(distance[k]) - watch.closest)
    return {'fired': fired, 'max_rise': round(max_rise, 3), 'steps': steps}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('reports', nargs='+', type=pathlib.Path, help='figure8.json files')
    parser.add_argument('--json', type=pathlib.Path, help='write the rows here')
    args = parser.parse_args(argv)
    rows = []
    print('| report | model | radius | run | success | fires (t s, waypoint_index, closest m) | '
          'largest rise without firing (m) |\n|---|---|---|---|---|---|---|')
    for report in args.reports:
        data = json.loads(report.read_text())
        for run in data['runs']:
            out = replay(report.parent / run['dir'] / 'records.npz')
            row = {'report': str(report), 'model': run['model'],
                   'goal_radius': run['goal_radius'], 'run': run['run'],
                   'success': run['metrics']['success'], **out}
            rows.append(row)
            print(f'| {report.parent.name} | {row["model"]} | {row["goal_radius"]:g} | '
                  f'{row["run"]} | {row["success"]} | {row["fired"] or "none"} | '
                  f'{row["max_rise"]} |')
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
