"""Try to reproduce the lockstep stall after a markers viewer leaves (README, Known problem).

Runs ``piaug figure8`` (lockstep) ``--trials`` times on a shortened course; in each, a viewer
process subscribes to ``mppi/markers`` after ``--join`` s of wall time and leaves after
``--stay`` s (exits, or is killed with ``--kill``), as a user closing RViz or Foxglove would.
Per trial it reports from the run's node logs: whether the run finished, how long sim_node
said its lockstep clock waited, and how often mppi_node answered a repeated /clock (the last
answer sent again, or a tick its control timer had not fired for decided then). Writes a
table to stdout and the trials as JSON with ``--json``. Example::

  python tools/markers_viewer_stall.py --trials 8 --json reports/stall/stall.json

Every process runs on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the shipped
profile, set here when absent) and on one ROS_DOMAIN_ID claimed for the script.
"""

import argparse
import json
import os
import pathlib
import re
import signal
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from piaug_nav.tools.supervisor import claim_domain_id  # noqa: E402

VIEWER = '''
import sys, time, rclpy
from visualization_msgs.msg import MarkerArray
rclpy.init()
node = rclpy.create_node('markers_viewer')
got = []
node.create_subscription(MarkerArray, 'mppi/markers', lambda m: got.append(1), 10)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print(f'viewer received {len(got)} marker arrays', flush=True)
node.destroy_node()
rclpy.shutdown()
'''


def _count(text: str, pattern: str) -> int:
    return len(re.findall(pattern, text))


def trial(k: int, args, env: dict, out: pathlib.Path) -> dict:
    run_out = out / f'trial{k}'
    cmd = [str(pathlib.Path(sys.executable).parent / 'piaug'), 'figure8', '--model', args.model,
           '--goal-radius', '4', '--runs', '1', '--waypoints', str(args.waypoints),
           '--samples', str(args.samples), '--seed', str(k), '--out', str(run_out), '--quiet']
    started = time.monotonic()
    run = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    time.sleep(args.join)
    viewer = subprocess.Popen([sys.executable, '-c', VIEWER, str(args.stay)], cwd=REPO,
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True)
    if args.kill:
        time.sleep(args.stay * 0.5)
        viewer.send_signal(signal.SIGKILL)
    viewer_out = viewer.communicate()[0]
    run_text = run.communicate()[0]
    logs = ''.join(p.read_text(errors='replace') for p in run_out.rglob('*.log'))
    waits = [float(w) for w in re.findall(r'lockstep clock waiting ([0-9.]+) s', logs)]
    report = run_out / 'figure8.json'
    runs = json.loads(report.read_text())['runs'] if report.exists() else []
    return {'trial': k, 'wall_s': round(time.monotonic() - started, 1),
            'exit': run.returncode,
            'success': bool(runs and runs[0]['metrics'].get('success')),
            'failure': (runs[0]['metrics'].get('reason') or runs[0].get('error') or ''
                        if runs else run_text[-300:]),
            'viewer': viewer_out.strip().splitlines()[-1:] or ['(killed)'],
            'longest_wait_s': max(waits, default=0.0),
            'answer_repeated': _count(logs, 'status sent again'),
            'tick_decided_on_repeat': _count(logs, 'did not fire for: decided now')}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=4)
    parser.add_argument('--model', default='models/kbm.pt')
    parser.add_argument('--waypoints', type=int, default=5, help='first N waypoints')
    parser.add_argument('--samples', type=int, default=512)
    parser.add_argument('--join', type=float, default=25.0,
                        help='wall s after the start when the viewer subscribes')
    parser.add_argument('--stay', type=float, default=6.0, help='wall s the viewer stays')
    parser.add_argument('--kill', action='store_true', help='SIGKILL the viewer halfway')
    parser.add_argument('--out', default='reports/markers_viewer_stall')
    parser.add_argument('--json')
    args = parser.parse_args()
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(REPO / 'config/fastdds_loopback.xml'))
    env['ROS_DOMAIN_ID'] = env.get('ROS_DOMAIN_ID') or str(claim_domain_id())
    out = REPO / args.out
    rows = []
    print('| trial | finished | longest lockstep wait (s) | answer repeated | tick decided on '
          'repeat | viewer | wall (s) |\n|---|---|---|---|---|---|---|', flush=True)
    for k in range(args.trials):
        r = trial(k, args, env, out)
        rows.append(r)
        print(f"| {k} | {r['success']} {r['failure']} | {r['longest_wait_s']:.1f} | "
              f"{r['answer_repeated']} | {r['tick_decided_on_repeat']} | {r['viewer'][0]} | "
              f"{r['wall_s']} |", flush=True)
    if args.json:
        path = pathlib.Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({'args': vars(args), 'trials': rows}, indent=1) + '\n')


if __name__ == '__main__':
    main()
