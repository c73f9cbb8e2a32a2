r"""Does /diagnostics + mppi/markers change mppi_node when nobody watches? (issue 17).

Runs the same mppi_node (test/params/mppi_test.yaml plus ``--samples``) from two source
trees, fed by the same 20 Hz odometry/steering and 5 Hz costmap client, in alternating
rounds (A B A B ...), and from tree B once more with a subscriber on ``mppi/markers``. Per
round: the controller's own solve time (``mppi/status.solve_time_ms``), the /cmd rate and the
node process's CPU seconds per control tick. Writes Markdown + JSON. Resumable: finished
rounds are kept in the JSON and skipped. Example (background, niced; ../baseline is a
checkout of the commit before):

  nice -n 10 .venv/bin/python tools/bench_viz_overhead.py --before ../baseline --after . \\
    --rounds 3 --seconds 40 --out docs/results/viz_overhead
"""

import argparse
import json
import os
import pathlib
import sys
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / 'test'))

from geometry_msgs.msg import TwistStamped  # noqa: E402
import numpy as np  # noqa: E402
from piaug_msgs.msg import MPPIStatus  # noqa: E402
import ros_harness  # noqa: E402
from test_mppi_node import Feeder  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from piaug_nav.core.fileio import write_text_atomic  # noqa: E402


def cpu_seconds(pid: int) -> float:
    fields = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def one_round(tree: pathlib.Path, label: str, seconds: float, samples: int, watch: bool,
              log_dir: pathlib.Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    client = ros_harness.RosClient('bench_client')
    cmd = ros_harness.executable('mppi_node') + [
        '--ros-args', '--params-file', str(REPO / 'test/params/mppi_test.yaml'),
        '-p', f'mppi.num_samples:={samples}', '-p', f'model_path:={REPO / "models/kbm_lab.pt"}']
    proc = ros_harness.NodeProcess(cmd, log_dir / f'{label}.log', env=env, cwd=REPO)
    try:
        statuses = client.subscribe(MPPIStatus, 'mppi/status')
        cmds = client.subscribe(TwistStamped, 'cmd')
        if watch:
            client.subscribe(MarkerArray, 'mppi/markers')
        Feeder(client)
        ok = client.spin_until(lambda: sum(s.status == 0 for s in statuses) >= 5, 120.0)
        if not ok:
            raise RuntimeError(f'{label}: no OK status; {proc.output()[-2000:]}')
        n0, c0, cpu0, t0 = len(statuses), len(cmds), cpu_seconds(proc.popen.pid), time.time()
        client.spin_for(seconds)
        n1, c1, cpu1, t1 = len(statuses), len(cmds), cpu_seconds(proc.popen.pid), time.time()
        solve = np.array([s.solve_time_ms for s in statuses[n0:n1] if s.status == 0])
        return {'label': label, 'tree': str(tree), 'watch_markers': watch,
                'ticks': n1 - n0, 'ok_ticks': int(len(solve)),
                'cmd_rate_hz': (c1 - c0) / (t1 - t0),
                'solve_ms_median': float(np.median(solve)) if len(solve) else None,
                'solve_ms_p90': float(np.percentile(solve, 90)) if len(solve) else None,
                'cpu_ms_per_tick': 1e3 * (cpu1 - cpu0) / max(n1 - n0, 1),
                'load1': os.getloadavg()[0]}
    finally:
        proc.stop()
        client.close()


def hook_costs(repeats: int = 5, calls: int = 20000) -> dict:
    """Return the best-of-``repeats`` cost (us per call) of each per-tick hook, in process.

    Measured in one process on a real node, so the 2-core load moves it far less than the
    whole-node rounds: a subscription callback through the diagnostics wrapper vs the bare
    callback, ``Diagnostics.controller`` and ``PlanMarkers.before_step`` (nobody subscribed).
    """
    import timeit
    import types
    import rclpy
    from std_msgs.msg import Float32
    from piaug_nav.ros import diagnostics, markers
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('hook_bench', context=context)
    try:
        sub = node.create_subscription(Float32, 'x', lambda msg: None, 10)
        bare = sub.callback
        diag = diagnostics.attach(node)
        controller = types.SimpleNamespace(mppi=types.SimpleNamespace(keep_samples=0))
        plan = markers.PlanMarkers(node, controller)
        msg = Float32(data=1.0)
        cases = {'bare subscription callback': lambda: bare(msg),
                 'wrapped subscription callback (diagnostics)': lambda: sub.callback(msg),
                 'Diagnostics.controller': lambda: diag.controller('OK', '', 12.0),
                 'PlanMarkers.before_step (unwatched)': plan.before_step,
                 'PlanMarkers.publish (unwatched)': lambda: plan.publish(None, None)}
        return {name: 1e6 * min(timeit.repeat(fn, number=calls, repeat=repeats)) / calls
                for name, fn in cases.items()}
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def markdown(rounds, args) -> str:
    lines = ['# mppi_node with and without the issue-17 viewer hooks', '',
             f'`tools/bench_viz_overhead.py --rounds {args.rounds} --seconds {args.seconds:g} '
             f'--samples {args.samples}`: mppi_node (KBM lab model, {args.samples} samples, '
             '10 Hz) fed by a 20 Hz client; A = before (tree without /diagnostics and '
             'markers), B = after, nobody on mppi/markers; B+watch = after, a subscriber on '
             "mppi/markers. Solve time = the controller's own `solve_time_ms` of OK ticks. "
             'Rounds alternate, on the same machine; `load1` is the 1-minute load average '
             '(2 cores shared with other jobs: expect noise).', '',
             '| round | variant | ticks | solve ms median | solve ms p90 | /cmd Hz | '
             'CPU ms per tick | load1 |', '|---|---|---|---|---|---|---|---|']
    for i, r in enumerate(rounds):
        lines.append(f'| {i + 1} | {r["label"]} | {r["ticks"]} | {r["solve_ms_median"]:.2f} '
                     f'| {r["solve_ms_p90"]:.2f} | {r["cmd_rate_hz"]:.1f} | '
                     f'{r["cpu_ms_per_tick"]:.1f} | {r["load1"]:.1f} |')
    lines += ['', '| variant | rounds | median of round medians (ms) | spread (min..max) | '
              'CPU ms per tick (median) |', '|---|---|---|---|---|']
    for label in ('A', 'B', 'B+watch'):
        rs = [r for r in rounds if r['label'].split('#')[0] == label]
        if rs:
            med = [r['solve_ms_median'] for r in rs]
            lines.append(f'| {label} | {len(rs)} | {np.median(med):.2f} | {min(med):.2f}..'
                         f'{max(med):.2f} | {np.median([r["cpu_ms_per_tick"] for r in rs]):.1f} |')
    if args.hooks:
        lines += ['', 'Per-tick hooks, in process, best of 5 x 20000 calls (us per call):', '',
                  '| hook | us |', '|---|---|']
        lines += [f'| {k} | {v:.2f} |' for k, v in args.hooks.items()]
    return '\n'.join(lines) + '\n'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--before', type=pathlib.Path, required=True)
    parser.add_argument('--after', type=pathlib.Path, default=REPO)
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--seconds', type=float, default=40.0)
    parser.add_argument('--samples', type=int, default=512)
    parser.add_argument('--out', type=pathlib.Path, default=REPO / 'docs/results/viz_overhead')
    args = parser.parse_args()
    ros_harness.configure_environment()
    json_path = args.out.with_suffix('.json')
    saved = json.loads(json_path.read_text()) if json_path.is_file() else {}
    rounds = saved.get('rounds', [])
    args.hooks = saved.get('hooks') or hook_costs()
    print(json.dumps(args.hooks), flush=True)
    plan = []
    for k in range(args.rounds):
        plan += [('A', args.before, False), ('B', args.after, False)]
    plan.append(('B+watch', args.after, True))
    log_dir = REPO / 'build' / 'bench_viz_overhead'
    log_dir.mkdir(parents=True, exist_ok=True)
    for i, (label, tree, watch) in enumerate(plan):
        if i < len(rounds):
            continue  # resumed: this round is done
        r = one_round(tree.resolve(), f'{label}#{i}', args.seconds, args.samples, watch, log_dir)
        r['label'], r['tree'] = label, ('before' if label == 'A' else 'after')
        rounds.append(r)
        print(json.dumps(r), flush=True)
        write_text_atomic(json_path, json.dumps({'rounds': rounds, 'hooks': args.hooks},
                                                indent=1))
        write_text_atomic(args.out.with_suffix('.md'), markdown(rounds, args))
    write_text_atomic(json_path, json.dumps({'rounds': rounds, 'hooks': args.hooks}, indent=1))
    write_text_atomic(args.out.with_suffix('.md'), markdown(rounds, args))
    return 0


if __name__ == '__main__':
    sys.exit(main())
