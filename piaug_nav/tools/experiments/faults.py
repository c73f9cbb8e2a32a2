"""Fault injection on the running closed-loop graph: what happens to the commands.

On the figure-8 in lockstep (sim_node, costmap_node, map_node, mppi_node, monitor_node):
1. in ``outage`` the simulator withholds its odometry (``odometry_outage``);
2. at ``kill_at`` s (sim) costmap_node is killed (SIGKILL);
3. at ``restart_at`` s it is started again, at the vehicle's current true pose; the
   simulated clock stands there until the new node is heard (sim_node's ``hold_at``).
From the monitor's records: when the controller went to STALE_INPUT after each fault, the
largest throttle it sent while stale, when it was OK again after the recovery, and whether
every other process stayed alive. The watchdog's latencies are measured from the inputs'
own messages (``stale_after``: from the stamp of the silenced input's last message;
``ok_after_inputs``: from the arrival of the first message that made every required input
fresh again); the times from the fault window (``stale_after_fault``, ``ok_after_recovery``)
also hold the supervisor's delay in landing the kill and what the new node needs after it is
heard (its first sweep, each subscriber's discovery of its publisher).
Run: ``python -m piaug_nav.tools.experiments.faults --out DIR``.
"""

import argparse
import dataclasses
import json
import math
import pathlib
import signal
import time
from typing import Dict, Optional, Tuple

import numpy as np

from piaug_nav.core import paths
from piaug_nav.core.fileio import write_text_atomic
from piaug_nav.core.geometry import quaternion_to_yaw
from piaug_nav.core.records import load_records
from piaug_nav.core.sim.lockstep import SimNodeConfig
from piaug_nav.core.waypoints import save_waypoints
from piaug_nav.tools.commands import argtypes
from piaug_nav.tools.experiments import figure8 as f8, stack
from piaug_nav.tools.experiments.figure8_report import clean
from piaug_nav.tools.supervisor import ProcessDied, Supervisor

STALE, OK = 1, 0
ODOMETRY = '/odometry/filtered_odom'  # the simulator's (``OdometryConfig.topic``)
MONITORED = {**f8.MONITORED, '/sim_node/ground_truth': 'nav_msgs/msg/Odometry',
             ODOMETRY: 'nav_msgs/msg/Odometry'}
# The controller's inputs that a fault silences, and every input it needs fresh to be OK.
# costmap_node's default pose source here is the INS (``params/figure8.yaml``), which is the
# odometry: an odometry outage silences the costmap too.
FAULT_INPUT = {'costmap_node killed': '/local_costmap', 'odometry outage': ODOMETRY}
REQUIRED = (ODOMETRY, '/local_costmap')


@dataclasses.dataclass(frozen=True)
class FaultPlan:
    """When the faults happen (s of simulated time from the start)."""

    model: str = 'models/kbm_lab.pt'
    outage: Tuple[float, float] = (3.0, 4.5)
    kill_at: float = 7.0
    restart_at: float = 10.0
    duration: float = 16.0
    goal_radius: float = 4.0
    wall_limit: float = 900.0
    # s (wall) the simulator waits for a barrier party's answer to a sweep: sim_node's own
    # default (SimNodeConfig), not figure8.yaml's 30 s (kept there for 2048-sample PIAug
    # solves and KISS-ICP on busy cores). Here the mapping is the INS path, 17 ms a sweep
    # (mapping_bench.md), and each fault silences a barrier party on purpose: each such wait
    # costs the whole timeout of wall time and no simulated time.
    barrier_timeout: float = SimNodeConfig.barrier_timeout


def _sim_time(graph, t0: list) -> float:
    """Return the simulated time (s from the start) of the controller's last status."""
    last = graph.read().get('last', {}).get('/mppi/status')
    return last[2] - t0[0] if last else -math.inf


def _pose(graph) -> list:
    row = graph.read().get('last', {}).get('/sim_node/ground_truth')
    x, y, z = row[3:6]
    return [x, y, z, 0.0, 0.0, float(quaternion_to_yaw(row[6:10]))]


def run_faults(plan: FaultPlan, out_dir: pathlib.Path, params_file: Optional[str] = None,
               progress=print) -> dict:
    """Run the fault sequence; return (and write as faults.json) what happened."""
    out_dir = pathlib.Path(out_dir).resolve()  # children run in the share dir
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg = f8.Figure8Config(goal_radius=plan.goal_radius, num_samples=256)
    save_waypoints(out_dir / 'waypoints.yaml', f8.course(cfg))
    extra = [paths.params_file('simulator.yaml'),  # the simulator's odometry conventions
             paths.resolve(params_file or 'params/figure8.yaml').resolve()]
    common = {'use_sim_time': True}
    mapping = {**common, 'initial_pose': [0.0] * 6}
    mppi = {**common, 'model_path': paths.absolute(plan.model), 'goal_radius':
            plan.goal_radius, 'waypoint_file': str(out_dir / 'waypoints.yaml'),
            'mppi.num_samples': cfg.num_samples}
    # absent_after 1: each fault silences a barrier party on purpose (costmap_node skips its
    # sweeps without odometry, then is killed), and with figure8.yaml's 30 s barrier timeout
    # the default 3 missed waits cost 90 s of wall time per fault (2026-12-17: 180 of the
    # run's 242 s). One missed wait marks it absent until it publishes again.
    # hold_at: the clock stops at the restart until the new costmap_node is heard on
    # /diagnostics, so its start-up (seconds of wall time) costs no simulated time whatever
    # the CPU's speed (without it, a fast machine ran the 17 s after the restart out before
    # the new node published: no recovery, 2026-12-24)
    sim = {'duration': plan.duration, 'odometry_outage': list(plan.outage),
           'truth_file': str(out_dir / 'truth.npz'), 'absent_after': 1,
           'barrier_timeout': plan.barrier_timeout, 'hold_at': plan.restart_at,
           'hold_for': 'costmap_node'}
    events: Dict[str, float] = {}
    from piaug_nav.core.sim.metadata import load_sim_config
    t0 = [load_sim_config(paths.params_file('sim.yaml')).start_time]  # the first tick's stamp
    wall0, error = time.monotonic(), ''
    with Supervisor(out_dir / 'logs') as sup:
        try:
            graph = stack.start_monitor(sup, out_dir, MONITORED)
            for name, params in (('costmap_node', mapping), ('map_node', mapping),
                                 ('mppi_node', mppi)):
                stack.start_node(sup, name, extra, params)
            if not stack.wait_for_graph(sup, graph, ('monitor_node',) + f8.NODES, 180.0):
                raise ProcessDied('graph', -1, 'nodes not up in time')
            stack.start_node(sup, 'sim_node', extra, sim)
            watch = ['monitor_node', 'map_node', 'mppi_node', 'sim_node']
            sup.wait_until(lambda: _sim_time(graph, t0) >= plan.kill_at, plan.wall_limit,
                           watch)
            sup.kill('costmap_node', signal.SIGKILL)
            events['kill'] = _sim_time(graph, t0)
            progress(f'killed costmap_node at {events["kill"]:.2f} s (sim)')
            sup.wait_until(lambda: _sim_time(graph, t0) >= plan.restart_at, plan.wall_limit,
                           watch)
            events['restart'] = _sim_time(graph, t0)
            restart = {**mapping, 'initial_pose': _pose(graph)}
            stack.start_node(sup, 'costmap_node', extra, restart)
            progress(f'restarted costmap_node at {events["restart"]:.2f} s (sim)')
            code = sup.wait_exit('sim_node', plan.wall_limit)
            error = '' if code == 0 else f'sim_node exit {code}'
            time.sleep(0.5)
            sup.check()
        except ProcessDied as exc:
            error = f'{exc.name} died (exit {exc.returncode})'
    deaths = [c.name for c in sup.children.values() if c.returncode not in (0, None)
              and not c.stopping]
    result = analyse(out_dir, plan, events, t0[0])
    result.update(error=error, deaths=deaths, wall_seconds=time.monotonic() - wall0,
                  plan=dataclasses.asdict(plan))
    if (out_dir / 'truth.npz').is_file():
        with np.load(out_dir / 'truth.npz') as truth:
            sim_cpu = json.loads(str(truth['info']))['cpu_seconds']
        result['cpu_seconds'] = f8.process_cpu(sup, sim_cpu)
    write_text_atomic(out_dir / 'faults.json', json.dumps(clean(result), indent=1))
    if 'faults' in result:
        write_text_atomic(out_dir / 'faults.md', markdown(result))
    return result


def _window(stamp, values, t0, t1):
    sel = (stamp >= t0) & (stamp < t1)
    return values[sel]


def _last_before(rec, clock0: float, t: float) -> float:
    """Return the stamp (s from the start) of the last message stamped before ``t``."""
    if rec is None or not math.isfinite(t):
        return math.nan
    stamps = rec.stamp - clock0
    stamps = stamps[stamps < t]
    return float(stamps.max()) if len(stamps) else math.nan


def _first_after(rec, clock0: float, t: float) -> float:
    """Return when (node clock, s) the first message stamped at or after ``t`` arrived."""
    if rec is None or not math.isfinite(t):
        return math.nan
    sel = rec.stamp - clock0 >= t - 1e-6
    return float((rec.clock[sel] - clock0).min()) if sel.any() else math.nan


def analyse(out_dir: pathlib.Path, plan: FaultPlan, events: Dict[str, float],
            clock0: float) -> dict:
    """Return, per fault, time to STALE_INPUT, throttle while stale and time to OK again."""
    rec = load_records(out_dir / 'records.npz')
    status, cmd = rec.get('/mppi/status'), rec.get('/cmd')
    if status is None or cmd is None or not len(status) or not math.isfinite(clock0):
        return {'events': events}
    st, code = status.stamp - clock0, status.column('status').astype(int)
    ct, thr = cmd.stamp - clock0, cmd.column('throttle')
    out = {'events': events, 'faults': {}}
    faults = {'costmap_node killed': (events.get('kill', math.nan),
                                      events.get('restart', math.nan)),
              'odometry outage': plan.outage}
    for name, (start, end) in faults.items():
        stale = st[(st >= start) & (code == STALE)]
        t_stale = float(stale[0]) if len(stale) else math.nan
        ok = st[(st >= end) & (code == OK)]
        t_ok = float(ok[0]) if len(ok) else math.nan
        stale_thr = _window(ct, thr, t_stale, end) if math.isfinite(t_stale) else np.zeros(0)
        after = _window(ct, thr, t_ok, t_ok + 3.0) if math.isfinite(t_ok) else np.zeros(0)
        before = _window(ct, thr, start - 2.0, start)
        last = _last_before(rec.get(FAULT_INPUT[name]), clock0, t_stale)
        back = [_first_after(rec.get(topic), clock0, end) for topic in REQUIRED]
        back = max(back) if all(map(math.isfinite, back)) else math.nan
        out['faults'][name] = {
            'start': start, 'end': end, 'input': FAULT_INPUT[name],
            'last_input': last, 'stale_after': t_stale - last,
            'stale_after_fault': t_stale - start,
            'stale_statuses': int(((st >= t_stale) & (st < end) & (code == STALE)).sum())
            if math.isfinite(t_stale) else 0,
            'max_throttle_while_stale': float(stale_thr.max()) if len(stale_thr) else math.nan,
            'commands_while_stale': int(len(stale_thr)),
            'mean_throttle_before': float(before.mean()) if len(before) else math.nan,
            'inputs_back': back, 'ok_after_inputs': t_ok - back,
            'ok_after_recovery': t_ok - end,
            'max_throttle_after_recovery': float(after.max()) if len(after) else math.nan}
    with np.load(out_dir / 'truth.npz') as truth:
        t, vx = truth['t'], truth['vx']
        for name, f in out['faults'].items():
            at = np.searchsorted(t, f['end']) - 1
            f['speed_at_recovery'] = float(vx[max(at, 0)])
    return out


def markdown(result: dict) -> str:
    """Return the fault-injection table of a ``run_faults`` result."""
    lines = ['| fault | window (s, sim) | silenced input, its last stamp (s) | STALE_INPUT '
             'after that stamp (s) | STALE_INPUT after the fault (s) | commands while stale | '
             'max throttle while stale | mean throttle in the 2 s before | inputs fresh again '
             '(s) | OK again after that (s) | OK again after the window (s) | max throttle in '
             'the 3 s after | true speed at recovery (m/s) |', '|---' * 13 + '|']
    for name, f in result.get('faults', {}).items():
        lines.append(
            f'| {name} | {f["start"]:.1f} to {f["end"]:.1f} | `{f["input"]}` '
            f'{f["last_input"]:.2f} | {f["stale_after"]:.2f} | {f["stale_after_fault"]:.2f} | '
            f'{f["commands_while_stale"]} | {f["max_throttle_while_stale"]:.2f} | '
            f'{f["mean_throttle_before"]:.2f} | {f["inputs_back"]:.2f} | '
            f'{f["ok_after_inputs"]:.2f} | {f["ok_after_recovery"]:.2f} | '
            f'{f["max_throttle_after_recovery"]:.2f} | {f["speed_at_recovery"]:.2f} |')
    deaths = ', '.join(result.get('deaths', [])) or 'none'
    lines += ['', f'Processes that died on their own: {deaths}. Error: '
              f'{result.get("error") or "none"}. Wall time {result.get("wall_seconds", 0):.0f} s.']
    if result.get('cpu_seconds'):
        lines.append('CPU s: ' + ', '.join(f'{name} {s}' for name, s in
                                           result['cpu_seconds'].items()) + '.')
    return '\n'.join(lines) + '\n'


def main(argv=None) -> int:
    """Run the fault sequence from the command line and print the result."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--model', default='models/kbm_lab.pt')
    parser.add_argument('--out', type=argtypes.path, required=True)
    args = parser.parse_args(argv)
    result = run_faults(FaultPlan(model=args.model), args.out)
    print(json.dumps(clean(result), indent=1))
    return 0 if not result['error'] else 1


if __name__ == '__main__':
    raise SystemExit(main())
