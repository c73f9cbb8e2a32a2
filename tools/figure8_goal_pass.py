"""How a recorded figure-8 run passed one goal: what the plans aimed at against what it drove.

Reads a run's MCAP recording (``piaug figure8 --record``) and its ``waypoints.yaml``. For the
goal ``--goal`` (index in the course, 1 = the first after Start) and the plans published in
``--window`` (s since the first ground-truth message), prints each plan's closest approach to
the goal and the throttle/steer then, the closest approach of the estimated (odometry) and
the true path, and the odometry's error against the truth there; and, over the whole run,
the plans' heading change over ``--ahead`` s against the vehicle's (median ratio per speed
and steer bin, turning plans only). Writes the numbers as JSON with ``--json``. Example::

  python tools/figure8_goal_pass.py RUN_DIR --goal 1 --window 2.3 3.5 --json out.json
"""

import argparse
import json
import math
import pathlib
import sys

import numpy as np
import yaml

from piaug_nav.core import paths, recording
from piaug_nav.core.geometry import quaternion_to_yaw


def _yaw(q) -> float:
    return float(quaternion_to_yaw([q.x, q.y, q.z, q.w]))


def _stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def load(run_dir: pathlib.Path) -> dict:
    """Return the run's plans, commands, odometry and truth (times: s of the node clock)."""
    topics = ('/mppi/plan', '/cmd', '/odometry/filtered_odom', '/sim_node/ground_truth')
    rows = {t: [] for t in topics}
    defs = recording.msg_definitions(paths.resolve('piaug_msgs/msg'), 'piaug_msgs')
    for topic, _, msg in recording.read_messages(run_dir / recording.BAG_NAME, topics, defs):
        rows[topic].append(msg)

    def track(msgs):
        return np.array([(_stamp(m.header), m.pose.pose.position.x, m.pose.pose.position.y,
                          _yaw(m.pose.pose.orientation),
                          math.hypot(m.twist.twist.linear.x, m.twist.twist.linear.y))
                         for m in msgs]).reshape(-1, 5)
    cmd = np.array([(_stamp(m.header), m.twist.linear.x, m.twist.angular.z)
                    for m in rows['/cmd']]).reshape(-1, 3)
    plans = [(_stamp(p.header),
              np.array([(q.pose.position.x, q.pose.position.y, _yaw(q.pose.orientation))
                        for q in p.poses]).reshape(-1, 3)) for p in rows['/mppi/plan']]
    return {'plans': plans, 'cmd': cmd, 'odom': track(rows['/odometry/filtered_odom']),
            'truth': track(rows['/sim_node/ground_truth'])}


def goal_pass(run: dict, goal: np.ndarray, window) -> dict:
    """Return the plans' and the paths' closest approaches to ``goal`` (see the docstring)."""
    t0 = run['truth'][0, 0]
    plans = []
    for stamp, xy in run['plans']:
        if window[0] <= stamp - t0 <= window[1] and len(xy):
            d = np.hypot(*(xy[:, :2] - goal).T)
            k = int(np.argmin(d))
            i = min(np.searchsorted(run['cmd'][:, 0], stamp), len(run['cmd']) - 1)
            plans.append({'t': round(stamp - t0, 2), 'closest_m': round(float(d[k]), 3),
                          'at_s': round(0.1 * k, 1), 'throttle': round(run['cmd'][i, 1], 2),
                          'steer': round(run['cmd'][i, 2], 2)})
    out = {'plans': plans}
    for name in ('odom', 'truth'):
        a = run[name]
        m = (a[:, 0] - t0 >= window[0]) & (a[:, 0] - t0 <= window[1] + 3.0)
        d = np.hypot(*(a[m, 1:3] - goal).T)
        out[f'{name}_closest_m'] = round(float(d.min()), 3) if len(d) else math.nan
        out[f'{name}_speed_there'] = round(float(a[m][d.argmin(), 4]), 2) if len(d) else math.nan
    truth = {round(r[0], 3): r[1:3] for r in run['truth']}
    err = [float(np.hypot(*(r[1:3] - truth[round(r[0], 3)]))) for r in run['odom']
           if round(r[0], 3) in truth and window[0] <= r[0] - t0 <= window[1] + 3.0]
    out['odom_error_m'] = {'median': round(float(np.median(err)), 3),
                           'max': round(float(np.max(err)), 3)} if err else {}
    return out


def heading_ratios(run: dict, ahead: float) -> list:
    """Return median (plan heading change / the vehicle's) over ``ahead`` s per bin."""
    k = int(round(ahead / 0.1))
    truth = run['truth']
    yaw = np.unwrap(truth[:, 3])
    recs = []
    for stamp, xy in run['plans']:
        i0, i1 = np.searchsorted(truth[:, 0], [stamp, stamp + ahead])
        if len(xy) <= k or i1 >= len(truth):
            continue
        planned = float(np.unwrap(xy[:, 2])[k] - xy[0, 2])
        driven = float(yaw[i1] - yaw[i0])
        c = run['cmd'][(run['cmd'][:, 0] >= stamp) & (run['cmd'][:, 0] < stamp + ahead)]
        steer = float(np.mean(np.abs(c[:, 2]))) if len(c) else 0.0
        recs.append((truth[i0, 4], steer, planned, driven))
    r = np.array(recs).reshape(-1, 4)
    rows = []
    for v in ((0, 2), (2, 4), (4, 5.5), (5.5, 9)):
        for s in ((0, 0.3), (0.3, 0.6), (0.6, 1.01)):
            m = ((r[:, 0] >= v[0]) & (r[:, 0] < v[1]) & (r[:, 1] >= s[0]) & (r[:, 1] < s[1])
                 & (np.abs(r[:, 3]) > 0.1))
            if m.sum() >= 3:
                rows.append({'speed': v, 'abs_steer': s, 'n': int(m.sum()),
                             'ratio': round(float(np.median(r[m, 2] / r[m, 3])), 2)})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('run_dir', type=pathlib.Path)
    parser.add_argument('--goal', type=int, required=True)
    parser.add_argument('--window', type=float, nargs=2, required=True)
    parser.add_argument('--ahead', type=float, default=1.0)
    parser.add_argument('--json', type=pathlib.Path)
    args = parser.parse_args(argv)
    wps = yaml.safe_load((args.run_dir / 'waypoints.yaml').read_text())
    wps = wps['waypoints'] if isinstance(wps, dict) else wps
    goal = np.array([wps[args.goal]['pose']['x'], wps[args.goal]['pose']['y']])
    run = load(args.run_dir)
    result = {'goal': args.goal, 'goal_xy': goal.round(3).tolist(),
              'window_s': args.window, **goal_pass(run, goal, args.window),
              'heading_ratio_ahead_s': args.ahead,
              'heading_ratios': heading_ratios(run, args.ahead)}
    for p in result['plans']:
        print(f"t {p['t']:5.2f} s: plan's closest {p['closest_m']:.2f} m (+{p['at_s']:.1f} s), "
              f"cmd throttle {p['throttle']:.2f} steer {p['steer']:+.2f}")
    print(f"odometry closest {result['odom_closest_m']} m at {result['odom_speed_there']} m/s; "
          f"truth {result['truth_closest_m']} m; odometry error {result['odom_error_m']}")
    for r in result['heading_ratios']:
        print(f"v {r['speed']} |steer| {r['abs_steer']}: plan / driven heading change over "
              f"{args.ahead:g} s {r['ratio']:.2f} (n {r['n']})")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
