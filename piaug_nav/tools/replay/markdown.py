"""Markdown rendering of a replay report (the JSON of ``replay.run``)."""

import math


def _f(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return 'n/a'
    return f'{value:.{digits}f}' if isinstance(value, float) else str(value)


def _stat_row(name: str, s: dict, scale: float = 1.0, digits: int = 3) -> str:
    def g(k):
        v = s.get(k)
        return _f(v * scale if isinstance(v, (int, float)) and v is not None else v, digits)
    return f'| {name} | {s.get("n", 0)} | {g("median")} | {g("p90")} | {g("max")} |'


def replay_markdown(d: dict) -> str:
    """Return the Markdown report of a replay."""
    out = [f'# Replay: {d["bag"]}', '',
           f'Model `{d["model"]}`, rate {d["rate"]:g}, start {d["start"]:g} s, '
           f'{_f(d["bag_seconds"], 1)} s of bag in {_f(d["wall_seconds"], 1)} s wall; '
           f'{d["label"]}. Heading offset {_f(d["heading_offset"])} rad, twist frame '
           f'{d.get("twist_frame", "child")} ({d.get("conventions_from", "given")}). Waypoints: '
           f'`{d["waypoints"]}`.']
    if d.get('error'):
        out += ['', f'**Error:** {d["error"]}']
    rec = d.get('recording')
    if rec:
        out += ['', f'Recording: `{rec["bag"]}/` (MCAP ROS 2 bag, '
                    f'{rec.get("messages", 0)} messages, {rec.get("bytes", 0) / 1e6:.1f} MB'
                    f'{"; " + rec["error"] if rec.get("error") else ""}); open it in Foxglove '
                    'with `config/foxglove_layout.json` (README "Looking at a run").']
    out += ['', '## Topic rates', '',
            '| topic | received | in the bag (per sweep for mapping outputs) | delivered | '
            'Hz (bag time) | Hz (wall) |', '|---|---|---|---|---|---|']
    for topic, r in sorted(d['topics'].items()):
        out.append(f'| `{topic}` | {r["received"]} | {_f(r["in_bag"])} | '
                   f'{_f(r["delivered"], 2)} | {_f(r["rate_bag"], 1)} | '
                   f'{_f(r["rate_wall"], 1)} |')
    out += ['', '## End-to-end latency', '', '| measure | n | median (ms) | p90 (ms) | '
            'max (ms) |', '|---|---|---|---|---|']
    names = {'odometry_to_cmd': 'odometry stamp -> /cmd stamp (bag clock)',
             'lidar_to_cmd': 'lidar sweep stamp -> /cmd stamp (bag clock)',
             'pipeline_wall': 'sweep arrival -> /cmd arrival (wall)'}
    for key, s in d['latency'].items():
        out.append(_stat_row(names.get(key, key), s, 1e3, 1))
    c = d.get('control') or {}
    if c:
        solve = c['solve_s']
        out += ['', '## Control rate', '',
                f'{c["statuses"]} statuses for {c["expected_ticks"]} ticks of 10 Hz bag time; '
                f'{c["missed_ticks"]} ticks missed (gaps in the status stamps); '
                f'{c["over_budget_solves"]} of {solve["n"]} solves longer than the '
                f'{c["wall_budget_s"] * 1e3:.0f} ms wall budget per tick (median solve '
                f'{_f(solve["median"] * 1e3 if solve["n"] else None, 1)} ms, p90 '
                f'{_f(solve["p90"] * 1e3 if solve["n"] else None, 1)} ms). Statuses: '
                + ', '.join(f'{_status(k)} {v}' for k, v in c['status_counts'].items()) + '.']
    out += ['', '## Open-loop prediction error (/mppi/plan vs the recorded odometry)', '',
            'The plan follows the actions of the controller, not those of the recorded driver; '
            'constant-velocity extrapolation of the same odometry is given for scale.', '',
            '| horizon | plans | plan median (m) | plan p90 (m) | constant velocity median (m) |',
            '|---|---|---|---|---|']
    for h, e in d['prediction_error'].items():
        out.append(f'| {h} | {e["plan"]["n"]} | {_f(e["plan"]["median"], 2)} | '
                   f'{_f(e["plan"]["p90"], 2)} | {_f(e["constant_velocity"]["median"], 2)} |')
    out += ['', '## What the replay could not keep up with', '']
    stats = d.get('replay_node') or {}
    late = [(t, s) for t, s in stats.get('topics', {}).items() if s.get('late')]
    if late:
        out += [f'- bag_replay_node published `{t}` late {s["late"]} times of '
                f'{s["published"]} (worst {s["max_late"] * 1e3:.0f} ms after its due time)'
                for t, s in late]
    else:
        out.append(f'- bag_replay_node: {stats.get("late", "n/a")} of '
                   f'{stats.get("published", "n/a")} messages late')
    for t, why in (stats.get('skipped') or {}).items():
        out.append(f'- not played: `{t}` ({why})')
    for topic, r in sorted(d['topics'].items()):
        if r['delivered'] is not None and isinstance(r['delivered'], float) \
                and r['delivered'] < 0.95:
            out.append(f'- `{topic}`: {r["received"]} of {_f(r["in_bag"])} '
                       f'({100 * r["delivered"]:.0f} %)')
    out += ['', '## CPU seconds per process', '',
            ', '.join(f'{k} {v}' for k, v in d['cpu_seconds'].items())]
    return '\n'.join(out) + '\n'


def _status(code: str) -> str:
    names = ('OK', 'STALE_INPUT', 'NO_PLAN', 'STOPPED', 'DONE')
    return names[int(code)] if int(code) < len(names) else code
