"""Pass 1 of extraction: odometry, steering feedback and /cmd onto the dt grid.

The 16-d network state comes from ``dynamics.state.odometry_to_state`` with the bag's
conventions (``data.conventions``: twist frame, heading offset, Talon units to the wheel
angle); the action is [throttle, steer].
``pose_function`` gives the vehicle pose at any time (for placing lidar points).
"""

import math
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from piaug_nav.core.data import bagread, grid
from piaug_nav.core.data.config import ExtractConfig
from piaug_nav.core.data.conventions import quaternion_matrices, Resolved, twist_to_child

Warn = Callable[[str], None]
Progress = Callable[[int], None]  # called with the number of messages just processed


def read_streams(reader, connections: list, topics: Dict[str, str], progress: Progress,
                 warn: Warn) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
    """Return {name: (stamps (M,) ns sorted, values (M, D))} of the state and action topics."""
    decode = {'odometry': bagread.odometry, 'steering': lambda m: [bagread.scalar(m)],
              'cmd': bagread.command}
    by_topic = {topic: name for name, topic in topics.items()}
    data: Dict[str, Tuple[list, list]] = {name: ([], []) for name in topics}
    bad = count = 0
    for count, (topic, t, msg) in enumerate(bagread.messages(reader, connections), 1):
        if count % 500 == 0:
            progress(500)
        try:
            value = decode[by_topic[topic]](msg)
        except (AttributeError, TypeError, ValueError):
            bad += 1
            continue
        data[by_topic[topic]][0].append(bagread.stamp_ns(msg, t))
        data[by_topic[topic]][1].append(value)
    progress(count % 500)
    if bad:
        warn(f'{bad} malformed state/command messages skipped')
    out = {}
    for name, (s, v) in data.items():
        stamps, values = np.array(s, np.int64), np.array(v, np.float64)
        disorder = stamp_disorder(stamps, values)
        if disorder:
            warn(f'{topics[name]}: {disorder}')
        out[name] = grid.sort_stream(stamps, values)
    return out


def stamp_disorder(stamps: np.ndarray, values: np.ndarray) -> str:
    """Return what is wrong with a stream's header stamps in bag order, in words, or ''.

    Stamps that run backwards (a clock reset, a replayed or spliced recording) and one stamp
    for messages of different content are both taken in stamp order (the first of a
    duplicated stamp kept), which is wrong data if the stamps are: the user should know.
    """
    found = []
    steps = np.diff(stamps)
    if (steps < 0).any():
        found.append(f'{int((steps < 0).sum())} header stamps run backwards in bag order (by '
                     f'up to {float(-steps.min()) / grid.NS:.3f} s)')
    order = np.argsort(stamps, kind='stable')
    same = np.diff(stamps[order]) == 0
    if same.any():
        ordered = values[order]
        differ = same & np.any(ordered[1:] != ordered[:-1], axis=tuple(range(1, values.ndim)))
        if differ.any():
            found.append(f'{int(differ.sum())} messages share a stamp with another of '
                         'different content (the first is kept)')
    return ('; '.join(found) + '; the stream is used in stamp order') if found else ''


def states_on_grid(streams, times: np.ndarray, config: ExtractConfig,
                   conventions: Resolved) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (states (N, 16) float64, actions (N, 2), valid (N,)) at the grid times."""
    import torch

    from piaug_nav.core.dynamics.state import odometry_to_state
    c, ns = config, grid.NS
    odom, ok_o = grid.align(*streams['odometry'], times, c.odometry.method,
                            int(c.odometry.max_age * ns), quaternions=slice(3, 7))
    steer, ok_s = grid.align(*streams['steering'], times, c.steering.method,
                             int(c.steering.max_age * ns))
    cmd, ok_c = grid.align(*streams['cmd'], times, c.cmd.method, int(c.cmd.max_age * ns))
    odom[:, :3] = grid.moving_average(odom[:, :3], c.smooth_position)
    quat = odom[:, 3:7] / np.linalg.norm(odom[:, 3:7], axis=1, keepdims=True).clip(1e-12)
    # to the odometry child frame (v_c = R_wc^T v_w for a world-frame twist)
    linear, angular = twist_to_child(quat, odom[:, 7:10], odom[:, 10:13],
                                     conventions.twist_frame)
    as_t = (lambda a: torch.as_tensor(np.ascontiguousarray(a), dtype=torch.float64))
    delta = as_t(steer[:, 0]) * c.conventions.talon_to_delta
    states = odometry_to_state(as_t(odom[:, :3]), as_t(quat), as_t(linear), as_t(angular),
                               delta, conventions.heading_offset).numpy()
    valid = ok_o & ok_s & ok_c & np.isfinite(states).all(axis=1) & np.isfinite(cmd).all(axis=1)
    return states, cmd.astype(np.float32), valid


def pose_function(odometry: Tuple[np.ndarray, np.ndarray], heading_offset: float,
                  max_gap_ns: int):
    """Return pose_at(t (K,) ns) -> (K, 4, 4) T_odom_vehicle, or None outside the odometry."""
    stamps, values = odometry
    c, s = math.cos(heading_offset), math.sin(heading_offset)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def pose_at(t: np.ndarray) -> Optional[np.ndarray]:
        v, ok = grid.align(stamps, values, np.asarray(t, np.int64), 'interpolate', max_gap_ns,
                           quaternions=slice(3, 7))
        if not ok.all():
            return None
        poses = np.tile(np.eye(4), (len(t), 1, 1))
        poses[:, :3, :3] = quaternion_matrices(v[:, 3:7]) @ rz  # R_wb = R_wc Rz(offset)
        poses[:, :3, 3] = v[:, :3]
        return poses
    return pose_at
