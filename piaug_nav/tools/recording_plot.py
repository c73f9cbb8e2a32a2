"""A PNG of a recorded run (``--record``), drawn from the MCAP bag alone (matplotlib, Agg).

Left: the scene at one moment (default: the last plan in the bag) seen from above, as the
Foxglove 3D panel of ``config/foxglove_layout.json`` shows it: the costmap, the true and
estimated paths so far, the rollouts and chosen plan of ``mppi/markers`` and the waypoints
with their goal circles (the pursued one highlighted). Right: throttle and steer on
``/cmd``, the solve time and status of ``mppi/status``, the worst ``/diagnostics`` level per
node. Usage::

  python -m piaug_nav.tools.recording_plot reports/figure8/kbm_r4/run1/recording --out run.png
"""

import argparse
import math
import pathlib
import sys
from typing import Dict, List, Optional

import numpy as np

from piaug_nav.core import paths, recording
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import atomic_path
from piaug_nav.tools.commands import argtypes

TOPICS = ('/local_costmap', '/mppi/markers', '/mppi/status', '/cmd', '/sim_node/ground_truth',
          '/odometry/filtered_odom', '/kiss/odometry', '/diagnostics')
STATUS_NAMES = ('OK', 'STALE_INPUT', 'NO_PLAN', 'STOPPED', 'DONE')


def _definitions() -> Dict[str, str]:
    return recording.msg_definitions(paths.resolve('piaug_msgs/msg'), 'piaug_msgs')


def load(bag, at: Optional[float] = None) -> dict:
    """Return what the plot needs from a bag (times in s since the first message)."""
    rows: Dict[str, List] = {t: [] for t in TOPICS}
    for topic, t_ns, msg in recording.read_messages(bag, TOPICS, _definitions()):
        rows[topic].append((t_ns * 1e-9, msg))
    every = [t for r in rows.values() for t, _ in r if t > 0]
    if not rows['/mppi/markers'] and not rows['/local_costmap']:
        raise UserError(f'{bag} holds no /mppi/markers and no /local_costmap to draw')
    t0 = min(every)
    for r in rows.values():
        r[:] = [(t - t0, m) for t, m in r]
    plans = [t for t, m in rows['/mppi/markers'] if any(k.ns == 'plan' for k in m.markers)]
    moment = at if at is not None else (plans[-1] if plans else max(every) - t0)
    return {'rows': rows, 'moment': moment}


def _last_before(rows, moment):
    found = None
    for t, m in rows:
        if t <= moment + 1e-9:
            found = m
    return found


def _path(rows, moment) -> np.ndarray:
    xy = [(m.pose.pose.position.x, m.pose.pose.position.y) for t, m in rows if t <= moment]
    return np.array(xy).reshape(-1, 2)


def plot(bag, out, at: Optional[float] = None) -> pathlib.Path:
    """Draw the PNG of the bag at moment ``at`` (s from its start; default the last plan)."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    data = load(bag, at)
    rows, moment = data['rows'], data['moment']
    fig = plt.figure(figsize=(12.0, 6.5), dpi=100)
    grid = fig.add_gridspec(4, 2, width_ratios=(1.25, 1.0), hspace=0.45)
    ax = fig.add_subplot(grid[:, 0])
    costmap = _last_before(rows['/local_costmap'], moment)
    if costmap is not None:
        info = costmap.info
        cells = np.asarray(costmap.data, np.int8).reshape(info.height, info.width)
        shown = np.ma.masked_less(cells.astype(float), 0)
        x0, y0 = info.origin.position.x, info.origin.position.y
        ax.imshow(shown, origin='lower', cmap='Greys', vmin=0, vmax=100, alpha=0.8,
                  extent=(x0, x0 + info.width * info.resolution, y0,
                          y0 + info.height * info.resolution), zorder=0)
    truth = _path(rows['/sim_node/ground_truth'], moment)
    if len(truth):
        ax.plot(truth[:, 0], truth[:, 1], color='k', lw=1.5, label='true path', zorder=2)
    est = _path(rows['/odometry/filtered_odom'] or rows['/kiss/odometry'], moment)
    if len(est):
        ax.plot(est[:, 0], est[:, 1], color='tab:purple', lw=1, ls='--',
                label='odometry', zorder=2)
    markers = _last_before(rows['/mppi/markers'], moment)
    for m in reversed(markers.markers if markers is not None else []):  # cheapest on top
        pts = np.array([(p.x, p.y) for p in m.points]).reshape(-1, 2)
        colour = (m.color.r, m.color.g, m.color.b, m.color.a)
        if m.ns == 'rollouts':
            ax.plot(pts[:, 0], pts[:, 1], color=colour, lw=0.8, zorder=3,
                    label='rollouts (green = cheapest)' if m.id == 0 else None)
        elif m.ns == 'plan':
            ax.plot(pts[:, 0], pts[:, 1], color=colour, lw=2.5, zorder=4, label='chosen plan')
        elif m.ns == 'goal_circles':
            ax.plot(pts[:, 0], pts[:, 1], color=colour, lw=3 * m.scale.x, zorder=3)
        elif m.ns == 'waypoints':
            colours = [(c.r, c.g, c.b, c.a) for c in m.colors] or [colour]
            ax.scatter(pts[:, 0], pts[:, 1], c=colours, s=25, zorder=5,
                       label='waypoints (yellow: pursued)')
    ax.set_aspect('equal')
    ax.set_xlabel('x (m, odom)')
    ax.set_ylabel('y (m, odom)')
    ax.set_title(f'{pathlib.Path(bag).name} at t = {moment:.1f} s: costmap, paths, '
                 'mppi/markers', fontsize=9)
    ax.legend(fontsize=7, loc='best')
    ax.grid(alpha=0.3)
    _series(fig.add_subplot(grid[0, 1]), rows, moment)
    _status(fig.add_subplot(grid[1, 1]), fig.add_subplot(grid[2, 1]), rows, moment)
    _diagnostics(fig.add_subplot(grid[3, 1]), rows, moment)
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format='png', bbox_inches='tight')
    plt.close(fig)
    return out


def _series(ax, rows, moment) -> None:
    cmd = np.array([(t, m.twist.linear.x, m.twist.angular.z) for t, m in rows['/cmd']])
    if len(cmd):
        ax.plot(cmd[:, 0], cmd[:, 1], label='throttle', lw=1)
        ax.plot(cmd[:, 0], cmd[:, 2], label='steer', lw=1)
    ax.axvline(moment, color='0.5', lw=0.8)
    ax.set_ylabel('/cmd', fontsize=8)
    ax.legend(fontsize=7, loc='upper right')
    ax.tick_params(labelsize=7)


def _status(ax_ms, ax_code, rows, moment) -> None:
    st = np.array([(t, m.solve_time_ms, m.status) for t, m in rows['/mppi/status']])
    if len(st):
        ax_ms.plot(st[:, 0], st[:, 1], lw=1, color='tab:red')
        ax_code.step(st[:, 0], st[:, 2], where='post', lw=1, color='tab:blue')
    ax_ms.set_ylabel('solve ms', fontsize=8)
    ax_code.set_yticks(range(len(STATUS_NAMES)), STATUS_NAMES, fontsize=6)
    ax_code.set_ylabel('status', fontsize=8)
    for a in (ax_ms, ax_code):
        a.axvline(moment, color='0.5', lw=0.8)
        a.tick_params(labelsize=7)


def _diagnostics(ax, rows, moment) -> None:
    levels: Dict[str, List] = {}
    for t, arr in rows['/diagnostics']:
        for s in arr.status:
            lv = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
            levels.setdefault(s.name, []).append((t, lv))
    for i, (name, pts) in enumerate(sorted(levels.items())):
        pts = np.array(pts)
        ax.scatter(pts[:, 0], np.full(len(pts), i), c=pts[:, 1], cmap='RdYlGn_r', vmin=0,
                   vmax=2, s=8, marker='s')
    ax.set_yticks(range(len(levels)), sorted(levels), fontsize=6)
    ax.set_xlabel('time (s from the start of the recording)', fontsize=8)
    ax.set_title('/diagnostics level (green OK, yellow WARN, red ERROR)', fontsize=8)
    ax.axvline(moment, color='0.5', lw=0.8)
    ax.tick_params(labelsize=7)


def main(argv=None) -> int:
    """Command line: bag directory, --out PNG, --at seconds."""
    parser = argparse.ArgumentParser(prog='python -m piaug_nav.tools.recording_plot',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', type=argtypes.name, help='ROS 2 bag directory written by --record')
    parser.add_argument('--out', required=True, help='PNG to write')
    parser.add_argument('--at', type=argtypes.nonnegative, default=None,
                        help='s from the start of the recording (default: the last plan)')
    args = parser.parse_args(argv)
    if args.at is not None and not (math.isfinite(args.at) and args.at >= 0):
        parser.error('--at must be >= 0')
    try:
        print(plot(args.bag, args.out, args.at))
    except UserError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
