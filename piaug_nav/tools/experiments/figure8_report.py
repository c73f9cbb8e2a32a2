"""Markdown + JSON report of a figure-8 experiment (a Table III-like summary, then every run)."""

import dataclasses
import json
import math
import os
import pathlib
from typing import Sequence

from piaug_nav.core.fileio import write_text_atomic
from piaug_nav.tools.experiments.figure8 import (Figure8Config, plot_path, RunResult,
                                                 status_counts, summarise)

LABEL = ('**SIMULATED**: the piaug_nav simulator (an independent truth model, not the KBM); '
         'not the real vehicle and not the numbers of the paper.')


def _f(value: float, digits: int = 2) -> str:
    return 'n/a' if not math.isfinite(value) else f'{value:.{digits}f}'


def table(rows: Sequence[dict]) -> str:
    """Return the Table III-like Markdown table of ``summarise`` rows."""
    lines = ['| model | goal radius (m) | successes | mean speed (m/s) | lap time G1 to last '
             'goal (s) | max speed (m/s) | max deviation (m) | stalls (controller) | '
             'missed goals (controller) | stand-stills (truth) | ended standing still | '
             'wall per run (s) |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        speed = _f(r['mean_speed'])
        if math.isfinite(r['mean_speed_std']) and r['successes'] > 1:
            speed += f' ± {r["mean_speed_std"]:.2f}'
        lines.append(f'| {r["model"]} | {r["goal_radius"]:g} | {r["successes"]}/{r["runs"]} '
                     f'| {speed} | {_f(r["lap_time"], 1)} | {_f(r["max_speed"])} | '
                     f'{_f(r["max_deviation"], 1)} | {r.get("stalls", 0)} | '
                     f'{r.get("misses", 0)} | '
                     f'{r.get("stand_stills", 0)} | {r.get("ended_still", 0)} | '
                     f'{_f(r["wall_per_run"], 0)} |')
    return '\n'.join(lines)


def runs_table(results: Sequence[RunResult]) -> str:
    """Return one Markdown row per run."""
    lines = ['| model | radius | run | result | goals | mean speed | sim s | wall s | '
             'controller statuses | stand-stills (truth) | lockstep timeouts |',
             '|---' * 11 + '|']
    for r in results:
        m = r.metrics
        gates = r.info.get('gates', {})
        timeouts = ', '.join(f'{k} {v["timeouts"]}' for k, v in gates.items() if v['timeouts'])
        statuses = ', '.join(f'{k} {v}' for k, v in status_counts(r.run_dir).items())
        lines.append(f'| {r.model} | {r.goal_radius:g} | {r.index + 1} | '
                     f'{"success" if m.success else "fail: " + m.reason} | '
                     f'{m.goals_reached}/{m.goals_total} | {_f(m.mean_speed)} | '
                     f'{_f(m.sim_time, 1)} | {_f(r.wall_seconds, 0)} | {statuses} | '
                     f'{m.stand_stills}{" (ends still)" if m.ends_still else ""} | '
                     f'{timeouts or "none"} |')
    return '\n'.join(lines)


def write_report(out_dir: pathlib.Path, results: Sequence[RunResult], cfg: Figure8Config,
                 command: str) -> pathlib.Path:
    """Write ``figure8.md`` and ``figure8.json`` into ``out_dir``; return the Markdown path."""
    rows = summarise(results)
    plots = [plot_path(out_dir, r['model'], r['goal_radius']) for r in rows]
    samples = cfg.num_samples or 'the mppi_node default'
    text = '\n\n'.join([
        '# Figure-8 closed loop (paper V-D, Table III protocol)', LABEL,
        f'Command: `{command}`',
        f'Course: `figure8_course` (two {cfg.lobe_radius:g} m circles, {cfg.spacing:g} m '
        f'waypoint spacing), speed target and limit {cfg.max_speed:g} m/s, {cfg.mode}, '
        f'MPPI {samples} samples, time limit {cfg.time_limit:g} s (simulated).',
        'Success: every goal circle entered in order (Start, goals, Finish) within the time '
        'limit, without a collision. Mean speed: true forward speed averaged from entering '
        'Goal 1 to entering the last goal (acceleration and deceleration phases excluded), '
        'over the successful runs. Max deviation: from the course line until Finish. '
        'Stalls (controller): the stall watchdog fired (status reason "stalled", '
        '`control.config.StallConfig`); missed goals (controller): a goal passed outside '
        'its circle (status reason "missed goal", '
        '`control.config.MissConfig`); stand-stills (truth): true speed below 0.2 m/s for '
        'more than 3 s with goals left; ended standing still: runs that ended in one.',
        table(rows), '## Runs', runs_table(results),
        '## Plots\n\n' + '\n'.join(f'- `{p.name}`' for p in plots)]
        + [_recordings(out_dir, results)] * bool(cfg.record)) + '\n'
    path = out_dir / 'figure8.md'
    write_text_atomic(path, text)
    data = {'label': 'SIMULATED', 'command': command, 'config': dataclasses.asdict(cfg),
            'summary': rows,
            'runs': [{'model': r.model, 'goal_radius': r.goal_radius, 'run': r.index + 1,
                      'metrics': r.metrics._asdict(), 'wall_seconds': r.wall_seconds,
                      'error': r.error, 'sim': r.info, 'statuses': status_counts(r.run_dir),
                      # relative to the report: no absolute path of this machine
                      'dir': os.path.relpath(r.run_dir, out_dir)} for r in results]}
    write_text_atomic(out_dir / 'figure8.json', json.dumps(clean(data), indent=1))
    return path


def _recordings(out_dir: pathlib.Path, results: Sequence[RunResult]) -> str:
    """Return the Markdown list of the runs' MCAP bags (paths relative to the report)."""
    lines = ['## Recordings', '', 'MCAP ROS 2 bags (README "Looking at a run"):', '']
    for r in results:
        bag = r.run_dir / 'recording'
        where = bag.relative_to(out_dir.resolve()) if bag.is_relative_to(out_dir.resolve()) \
            else bag.name
        state = 'written' if (bag / 'metadata.yaml').is_file() else 'MISSING'
        lines.append(f'- `{where}/` ({state})')
    return '\n'.join(lines)


def clean(value):
    """Return ``value`` with NaN/inf as None and paths as strings (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    if hasattr(value, 'item'):  # numpy scalars
        return clean(value.item())
    return str(value)
