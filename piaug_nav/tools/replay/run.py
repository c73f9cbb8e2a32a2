"""``piaug replay``: a bag through bag_replay_node, costmap_node, map_node and mppi_node.

The controller runs open loop on the recorded data (the recording drives the vehicle; the
controller's /cmd goes nowhere but to the monitor; the recorded one is on /recorded/cmd).
Waypoints come from a file or, by default, from the recorded path itself (every 10 m), so
the controller has a mission along the drive. The bag's conventions (twist frame, heading
offset) come from a simulator bag's metadata, else from the conventions file (default
params/tartandrive.yaml, also given to every node for the topics) or, where that says
``auto``, are detected from the played odometry (``data.conventions``; undecidable = a one-line
error); the nodes get the values found. The mapping nodes start at the recorded pose of the
first played sweep. The report (``replay.report``) is written as Markdown + JSON.
"""

import dataclasses
import json
import pathlib
import time
from typing import Callable, Dict, Tuple

import numpy as np

from piaug_nav.core import paths, recording
from piaug_nav.core.dynamics.modelfile import portable
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import write_text_atomic
from piaug_nav.core.geometry import quaternion_to_yaw
from piaug_nav.core.graph import GRAPHS
from piaug_nav.core.mapping.pipeline import CostmapNodeConfig
from piaug_nav.core.records import load_records
from piaug_nav.core.replay.bag import BagError, BagSource, NS, ReplayConfig
from piaug_nav.core.waypoints import save_waypoints, Waypoints
from piaug_nav.tools.experiments import stack
from piaug_nav.tools.experiments.figure8_report import clean
from piaug_nav.tools.replay import report as rp
from piaug_nav.tools.supervisor import ProcessDied, Supervisor

ODOM, CLOUD, IMAGE = ('/odometry/filtered_odom', '/velodyne_1/velodyne_points',
                      '/multisense/left/image_rect_color')
MONITORED = {'/cmd': 'geometry_msgs/msg/TwistStamped',
             '/recorded/cmd': 'geometry_msgs/msg/TwistStamped',
             '/mppi/status': 'piaug_msgs/msg/MPPIStatus', '/mppi/plan': 'nav_msgs/msg/Path',
             ODOM: 'nav_msgs/msg/Odometry', CLOUD: 'sensor_msgs/msg/PointCloud2',
             IMAGE: 'sensor_msgs/msg/Image', '/ros_talon/current_position': 'std_msgs/msg/Float32',
             '/multisense/imu/imu_data': 'sensor_msgs/msg/Imu',
             '/local_costmap': 'nav_msgs/msg/OccupancyGrid',
             '/local_maps': 'piaug_msgs/msg/LocalMaps', '/kiss/odometry': 'nav_msgs/msg/Odometry'}
PER_SWEEP = ('/local_costmap', '/local_maps', '/kiss/odometry')  # one output per lidar sweep


@dataclasses.dataclass(frozen=True)
class ReplayRun:
    """What ``piaug replay`` runs."""

    bag: str
    model: str
    rate: float = 1.0
    start: float = 0.0  # s into the bag
    duration: float = 0.0  # s; 0 = to the end
    waypoints: str = ''  # '' = every ``spacing`` m along the recorded path
    spacing: float = 10.0
    goal_radius: float = 4.0
    conventions: str = 'params/tartandrive.yaml'  # topics and conventions ('' = none)
    num_samples: int = 0  # 0 = mppi_node's params
    startup_timeout: float = 180.0
    record: bool = False  # an MCAP bag of the run in <out>/recording (piaug_nav.core.recording)


def odometry_topic(run: ReplayRun) -> str:
    """Return the odometry topic the nodes will take: the conventions file's, else ODOM.

    mppi_node's ``topics.odometry`` in the conventions file (the file every node gets after
    its own params) names it, as a relative name of the bag's topic.
    """
    if not run.conventions:
        return ODOM
    from piaug_nav.core.config import read_params
    name = read_params(paths.resolve(run.conventions), 'mppi_node', missing_ok=True).get(
        'topics.odometry')
    return '/' + str(name).lstrip('/') if name else ODOM


def read_odometry(source: BagSource, topic: str = ODOM
                  ) -> Tuple[rp.RecordedOdometry, np.ndarray]:
    """Return the bag's odometry in the played window and its quaternions (N, 4) x, y, z, w.

    The velocity is the twist as recorded (its frame is the bag's convention).
    """
    rows, frame = [], None
    for plan, _, data in source.messages():
        if plan.name != topic or data is None:
            continue
        m = source.jazzy.deserialize_cdr(data, 'nav_msgs/msg/Odometry')
        frame = m.header.frame_id if frame is None else frame
        p, q, v = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist.linear
        rows.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, p.x, p.y, p.z,
                     q.x, q.y, q.z, q.w, v.x, v.y, v.z))
    if len(rows) < 2:
        raise UserError(f'bag {source.path} has no {topic} odometry in the played window')
    a = np.array(rows)
    a = a[np.argsort(a[:, 0], kind='stable')]
    yaw = quaternion_to_yaw(a[:, 4:8])
    return rp.RecordedOdometry(a[:, 0], a[:, 1:4], yaw, a[:, 8:11], frame or 'odom'), a[:, 4:8]


def path_waypoints(odom: rp.RecordedOdometry, spacing: float, radius: float) -> Waypoints:
    """Return waypoints every ``spacing`` m along the recorded path (its end included).

    In the odometry's frame: mppi_node does not drive to waypoints of another frame.
    """
    xy = odom.position[:, :2]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    marks = np.arange(spacing, s[-1], spacing).tolist() + [s[-1]]
    idx = np.unique(np.searchsorted(s, marks).clip(0, len(s) - 1))
    pos = np.column_stack([xy[idx], odom.position[idx, 2]])
    return Waypoints(pos, odom.yaw[idx], np.full(len(idx), radius), odom.frame)


def bag_conventions(run: ReplayRun, bag: pathlib.Path, odom: rp.RecordedOdometry,
                    quaternions: np.ndarray):
    """Return (Resolved, Detection or None) of the bag; raise UserError if undecidable."""
    from piaug_nav.core.config import build, read_params
    from piaug_nav.core.data import conventions as conv
    given = {}
    meta = bag.with_suffix('.yaml') if bag.suffix == '.bag' else bag.parent / f'{bag.name}.yaml'
    if meta.is_file():
        from piaug_nav.core.sim.metadata import read_run
        info = read_run(meta)
        if 'heading_offset' in info:
            given = {'heading_offset': float(info['heading_offset']),
                     'twist_frame': str(info.get('twist_frame', 'child'))}
    values = read_params(paths.resolve(run.conventions), 'piaug_replay', missing_ok=True) \
        if run.conventions else {}
    config = build(conv.ConventionsConfig, {k[len('conventions.'):]: v for k, v in
                                            values.items() if k.startswith('conventions.')})
    detection = None
    if conv.needs_detection(config, given):
        detection = conv.detect(odom.stamp, odom.position, quaternions, odom.velocity)
    resolved, why = conv.resolve(config, detection, given)
    if resolved is None:
        raise UserError(f'bag {bag}: conventions undecidable: {why}; give them in a '
                        '--conventions file (conventions.twist_frame, heading_offset)')
    return resolved, detection


def run_replay(run: ReplayRun, out_dir: pathlib.Path,
               progress: Callable[[str], None] = print) -> pathlib.Path:
    """Replay the bag through the graph; write replay.md and replay.json; return the .md.

    The bag and its conventions are checked before ``out_dir`` is created (a bad bag leaves
    no folder); an ``out_dir`` that cannot be created or written is a UserError before any
    node starts.
    """
    from piaug_nav.core.fileio import make_output_dir
    given_out = pathlib.Path(out_dir)
    if given_out.exists() and not given_out.is_dir():
        raise UserError(f'--out {given_out} exists and is not a directory')
    out_dir = given_out.resolve()  # children run in the share dir
    cfg = ReplayConfig(bag=str(pathlib.Path(run.bag).resolve()), rate=run.rate,
                       start_offset=run.start, duration=run.duration)
    odom_topic = odometry_topic(run)
    source = open_source(cfg, pathlib.Path(run.bag))
    try:
        (odom, quaternions), window = read_odometry(source, odom_topic), source.duration
        counts, bag_children = _window_counts(source)
    finally:
        source.close()
    from piaug_nav.core.data.conventions import log_line, twist_to_child
    resolved, detection = bag_conventions(run, pathlib.Path(run.bag), odom, quaternions)
    make_output_dir(given_out)
    progress(log_line(resolved, detection))
    offset = resolved.heading_offset
    linear, _ = twist_to_child(quaternions, odom.velocity, odom.velocity, resolved.twist_frame)
    odom = odom._replace(velocity=linear)  # the report's constant-velocity baseline: frame c
    given = {'conventions.twist_frame': resolved.twist_frame,
             'conventions.heading_offset': offset}  # the values found reach every node
    extra = [paths.resolve(run.conventions)] if run.conventions else []
    wps_file = run.waypoints or str(out_dir / 'waypoints.yaml')
    if not run.waypoints:
        save_waypoints(wps_file, path_waypoints(odom, run.spacing, run.goal_radius))
    pose = _initial_pose(odom, offset)
    node_params = {
        'costmap_node': {'use_sim_time': True, 'initial_pose': pose,
                         'publish_registered_points': True,
                         'publish_tf': costmap_tf(bag_children), **given},
        'map_node': {'use_sim_time': True, 'initial_pose': pose,
                     'use_registered_points': True},
        'mppi_node': {'use_sim_time': True, 'model_path': paths.absolute(run.model),
                      'waypoint_file': str(pathlib.Path(wps_file).resolve()),
                      'goal_radius': run.goal_radius, **given,
                      **({'mppi.num_samples': run.num_samples} if run.num_samples else {})},
        'bag_replay_node': {'bag': cfg.bag, 'rate': run.rate, 'start_offset': run.start,
                            'duration': run.duration,
                            'stats_file': str(out_dir / 'replay_stats.json'),
                            'wait_for_subscribers': 10.0}}
    wall0, error = time.monotonic(), ''
    with Supervisor(out_dir / 'logs') as sup:
        try:
            graph = stack.start_monitor(sup, out_dir, monitored(odom_topic))
            nodes = tuple(n for n in GRAPHS['replay'] if n != 'bag_replay_node')
            for name in nodes:
                stack.start_node(sup, name, extra, node_params[name])
            names = ('monitor_node',) + nodes
            if run.record:
                stack.start_recorder(sup, out_dir / recording.BAG_NAME, recording.REPLAY_TOPICS)
                names += ('recorder_node',)
            if not stack.wait_for_graph(sup, graph, names, run.startup_timeout):
                raise ProcessDied('graph', -1, 'nodes not up in time')
            progress(f'nodes up after {time.monotonic() - wall0:.0f} s; playing {window:.1f} '
                     f's of {run.bag} at rate {run.rate:g}')
            stack.start_node(sup, 'bag_replay_node', (), node_params['bag_replay_node'])
            code = sup.wait_exit('bag_replay_node', 60.0 + 3.0 * window / run.rate)
            if code is None:
                error = 'bag_replay_node did not finish in time'
            elif code != 0:
                error = f'bag_replay_node exited with code {code}'
            time.sleep(1.0)  # the last sweeps through the pipeline
            sup.check()
        except ProcessDied as exc:
            error = f'{exc.name} died (exit {exc.returncode}): {exc.tail[-800:]}'
    cpu = {n: round(c.last_cpu, 1) for n, c in sup.children.items()}
    try:
        cpu['bag_replay_node'] = round(json.loads(
            (out_dir / 'replay_stats.json').read_text())['cpu_seconds'], 1)
    except (OSError, ValueError, KeyError):
        pass
    return _write(run, out_dir, odom, window, counts, resolved, wps_file, cpu,
                  time.monotonic() - wall0, error, odom_topic)


def open_source(cfg: ReplayConfig, given: pathlib.Path) -> BagSource:
    """Open the bag to play; a bag that cannot be read is a UserError in plain words.

    A path that is no bag (a directory without metadata.yaml, a file of other bytes) is
    named as such, in the words of ``piaug extract``'s reader, not by the exception of the
    bag library ("'utf-8' codec can't decode ...", "Expected metadata file ...").
    """
    from piaug_nav.core.data import bagread
    try:
        return BagSource(cfg)
    except BagError:
        path = pathlib.Path(cfg.bag)
        if not path.exists():
            raise UserError(f'bag {given} does not exist') from None
        try:
            bagread.open_bag(path).close()
        except bagread.BagError as exc:
            reason = str(exc).replace(f'cannot read {path}: ', '').replace(f'{path} ', '')
            raise UserError(f'bag {given} {reason}' if reason.startswith('is ')
                            else f'cannot read bag {given}: {reason}') from None
        raise


def costmap_tf(bag_children: set) -> bool:
    """Whether costmap_node publishes its odom -> vehicle TF in a replay.

    Yes unless the bag's own /tf (played too) moves that vehicle frame: one transform with
    two publishers would jump between them. A bag's TF of other frames stays beside it.
    """
    return CostmapNodeConfig().vehicle_frame not in bag_children


def _window_counts(source: BagSource, tf_limit: int = 500) -> Tuple[Dict[str, int], set]:
    """Return (messages per played topic, child frames of the bag's /tf) in one pass.

    The child frames come from the first ``tf_limit`` /tf messages.
    """
    counts: Dict[str, int] = {}
    children = set()
    for plan, _, data in source.messages():
        counts[plan.out] = counts.get(plan.out, 0) + 1
        if plan.out != '/tf' or data is None or counts['/tf'] > tf_limit:
            continue
        try:
            msg = source.jazzy.deserialize_cdr(data, 'tf2_msgs/msg/TFMessage')
        except Exception:  # noqa: B902 - a bag's own odd /tf: no frames taken from it
            continue
        children.update(t.child_frame_id for t in msg.transforms)
    return counts, children


def _initial_pose(odom: rp.RecordedOdometry, offset: float) -> list:
    p = odom.position[0]
    return [float(p[0]), float(p[1]), float(p[2]), 0.0, 0.0, float(odom.yaw[0] + offset)]


def monitored(odom_topic: str) -> Dict[str, str]:
    """Return MONITORED with the bag's odometry topic in the place of ODOM."""
    out = {k: v for k, v in MONITORED.items() if k != ODOM}
    out[odom_topic] = MONITORED[ODOM]
    return out


def _write(run, out_dir, odom, window, counts, resolved, wps_file, cpu, wall, error,
           odom_topic=ODOM):
    records = load_records(out_dir / 'records.npz')
    try:
        stats = json.loads((out_dir / 'replay_stats.json').read_text())
    except (OSError, ValueError):
        stats = {}
    sweeps = counts.get(CLOUD, 0)
    bag_counts = {**counts, **{t: sweeps for t in PER_SWEEP}}
    empty = records.get('/mppi/status')
    data = {
        'label': 'replay of recorded data' + (' (SIMULATED bag)' if resolved.source ==
                                              'simulator metadata' else ''),
        'bag': run.bag, 'model': run.model, 'rate': run.rate, 'start': run.start,
        'bag_seconds': window, 'wall_seconds': wall, 'heading_offset': resolved.heading_offset,
        'twist_frame': resolved.twist_frame, 'conventions_from': resolved.source,
        'waypoints': wps_file, 'error': error, 'cpu_seconds': cpu,
        'topics': rp.topic_rates(records, bag_counts, window),
        'latency': rp.latency(records['/cmd'], records.get(odom_topic),
                              records.get('/local_costmap'),
                              records.get(CLOUD)) if '/cmd' in records else {},
        'control': (rp.control_misses(empty, 10.0, run.rate, window)
                    if empty is not None and len(empty) else {}),
        'prediction_error': (rp.prediction_error(records['/mppi/plan'], odom)
                             if '/mppi/plan' in records else {}),
        'replay_node': stats,
        'recording': _recording(out_dir) if run.record else None}
    data = portable(clean(data))  # no path of this machine in the reports
    write_text_atomic(out_dir / 'replay.json', json.dumps(data, indent=1))
    from piaug_nav.tools.replay.markdown import replay_markdown
    path = out_dir / 'replay.md'
    write_text_atomic(path, replay_markdown(data))
    return path


def _recording(out_dir: pathlib.Path) -> dict:
    """Return where the run's bag is (relative to the report) and its size and counts."""
    bag = out_dir / recording.BAG_NAME
    try:
        counts = recording.read_counts(bag)
    except UserError as exc:
        return {'bag': recording.BAG_NAME, 'error': str(exc)}
    size = sum(f.stat().st_size for f in bag.iterdir() if f.is_file())
    return {'bag': recording.BAG_NAME, 'bytes': size, 'messages': sum(counts.values()),
            'counts': counts}


__all__ = ['ReplayRun', 'run_replay', 'path_waypoints', 'read_odometry', 'NS']
