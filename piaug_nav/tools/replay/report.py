"""The replay report, without ROS: rates, latency, control-rate misses, prediction error.

Inputs: the monitor's records (``experiments.records``: receipt wall time, receipt ROS time
and header stamp per message), bag_replay_node's stats JSON and the recorded odometry read
from the bag itself (``RecordedOdometry``). Definitions:
- rate: messages per second of bag time, and per second of wall time, against the bag's own
  count in the played window (``delivered`` = received / in the bag, or per lidar sweep for
  the mapping outputs);
- latency (bag clock): for every controller command, the bag time at which it arrived
  minus the header stamp of the newest odometry at its control tick (its stamp), and of the
  lidar sweep behind the newest costmap that had arrived by the tick (the costmap's stamp);
  ``pipeline_wall``: wall time from the arrival of that sweep (the newest cloud stamped at or
  before the costmap) to the arrival of the command;
- control-rate misses: control ticks without a status (gaps in the status stamps), and
  solves longer than the wall budget of a tick (1 / (control rate x playback rate));
- prediction error: each ``/mppi/plan`` pose k against the recorded odometry position at the
  plan's stamp + (k + 1) dt. The plan follows the controller's own actions, not the driver's,
  so this mixes model error with the difference of the two action sequences; the
  constant-velocity extrapolation of the same odometry is given for scale.
"""

import math
from typing import Dict, NamedTuple, Optional, Sequence

import numpy as np

from piaug_nav.core.records import TopicRecord

HORIZONS = (1.0, 2.0, 3.0, 5.0)  # s


class RecordedOdometry(NamedTuple):
    """The bag's odometry: header stamps (N,) s, positions (N, 3), body velocity (N, 3)."""

    stamp: np.ndarray
    position: np.ndarray
    yaw: np.ndarray
    velocity: np.ndarray  # child frame, m/s
    frame: str = 'odom'  # the header's frame (mppi_node's name for an empty one)


def _stats(values) -> Dict[str, float]:
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if not len(v):
        return {'n': 0, 'median': math.nan, 'p90': math.nan, 'max': math.nan,
                'mean': math.nan}
    return {'n': int(len(v)), 'median': float(np.median(v)),
            'p90': float(np.percentile(v, 90)), 'max': float(v.max()), 'mean': float(v.mean())}


def topic_rates(records: Dict[str, TopicRecord], bag_counts: Dict[str, int],
                bag_seconds: float) -> Dict[str, dict]:
    """Return per topic: received, in the bag, rates in bag and wall time, delivered share."""
    out = {}
    for topic, rec in records.items():
        n = len(rec)
        wall_span = float(rec.wall[-1] - rec.wall[0]) if n > 1 else math.nan
        expected = bag_counts.get(topic)
        out[topic] = {
            'received': n, 'in_bag': expected,
            'rate_bag': n / bag_seconds if bag_seconds > 0 else math.nan,
            'rate_wall': (n - 1) / wall_span if n > 1 and wall_span > 0 else math.nan,
            'delivered': (n / expected) if expected else math.nan}
    return out


def _newest_before(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """values[i] of the newest times[i] <= t (NaN before the first); times sorted."""
    idx = np.searchsorted(times, t, side='right') - 1
    out = np.full(len(t), np.nan)
    ok = idx >= 0
    out[ok] = values[idx[ok]]
    return out


def latency(cmd: TopicRecord, odom: Optional[TopicRecord], costmap: Optional[TopicRecord],
            cloud: Optional[TopicRecord]) -> Dict[str, dict]:
    """Return the latency statistics (s) defined in the module docstring."""
    out = {}
    if odom is not None and len(odom) and len(cmd):
        stamps = np.sort(odom.stamp)
        used = _newest_before(stamps, stamps, cmd.stamp)  # newest odometry at the tick
        out['odometry_to_cmd'] = _stats(cmd.clock - used)
    if costmap is not None and len(costmap) and len(cmd):
        sweep = _newest_before(costmap.clock, costmap.stamp, cmd.stamp)  # costmap at the tick
        out['lidar_to_cmd'] = _stats(cmd.clock - sweep)
        if cloud is not None and len(cloud):
            order = np.argsort(cloud.stamp)  # the cloud behind a costmap: newest at its stamp
            wall_in = _newest_before(cloud.stamp[order], cloud.wall[order], sweep + 1e-6)
            out['pipeline_wall'] = _stats(cmd.wall - wall_in)
    return out


def control_misses(status: TopicRecord, rate_hz: float, playback_rate: float,
                   bag_seconds: float) -> dict:
    """Return ticks expected and answered, missed ticks and over-budget solves."""
    period = 1.0 / rate_hz
    stamps = np.sort(status.stamp)
    gaps = np.diff(stamps)
    missed = int(np.clip(np.round(gaps / period) - 1, 0, None).sum()) if len(gaps) else 0
    solve = status.column('solve_time_ms') / 1e3
    ok = status.column('status') == 0
    budget = period / playback_rate
    return {'expected_ticks': int(round(bag_seconds * rate_hz)), 'statuses': len(status),
            'missed_ticks': missed, 'wall_budget_s': budget,
            'over_budget_solves': int((solve[ok] > budget).sum()),
            'solve_s': _stats(solve[ok]),
            'status_counts': {str(int(c)): int((status.column('status') == c).sum())
                              for c in np.unique(status.column('status'))}}


def _interp(odom: RecordedOdometry, t: np.ndarray) -> np.ndarray:
    x = np.interp(t, odom.stamp, odom.position[:, 0], left=np.nan, right=np.nan)
    y = np.interp(t, odom.stamp, odom.position[:, 1], left=np.nan, right=np.nan)
    return np.stack([x, y], axis=-1)


def prediction_error(plan: TopicRecord, odom: RecordedOdometry, dt: float = 0.1,
                     horizons: Sequence[float] = HORIZONS) -> Dict[str, dict]:
    """Return the position error (m) of the plans and of constant velocity, per horizon."""
    out = {}
    if not len(plan) or len(odom.stamp) < 2:
        return out
    for h in horizons:
        k = int(round(h / dt)) - 1
        if k >= plan.xy.shape[1]:
            continue
        truth = _interp(odom, plan.stamp + h)
        err = np.linalg.norm(plan.xy[:, k] - truth, axis=1)
        now = _interp(odom, plan.stamp)
        idx = np.clip(np.searchsorted(odom.stamp, plan.stamp) - 1, 0, len(odom.stamp) - 1)
        yaw, v = odom.yaw[idx], odom.velocity[idx]
        world_v = np.stack([np.cos(yaw) * v[:, 0] - np.sin(yaw) * v[:, 1],
                            np.sin(yaw) * v[:, 0] + np.cos(yaw) * v[:, 1]], axis=-1)
        cv = np.linalg.norm(now + h * world_v - truth, axis=1)
        out[f'{h:g}s'] = {'plan': _stats(err), 'constant_velocity': _stats(cv)}
    return out
