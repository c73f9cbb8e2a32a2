"""Measure issue 18's two targets on real node processes; write a Markdown table and JSON.

1. ``/cmd`` rate of mppi_node (KBM, params/mppi.yaml, cpu) at rest and during a burst of
   2000 odometry messages sent as fast as the client can (target >= 9 Hz).
2. Resident memory of map_node and costmap_node before and 3 s after one 60 MB point cloud
   (target: within 10 % of before).

Each measurement runs on this branch's code and, as the baseline of the same run, on the
code of another checkout (``--baseline-root``, e.g. the integration checkout) when given.
Usage (from the repository root, DDS on loopback as in the Makefile):
    python tools/bench_hostile.py [--baseline-root ../main] [--out docs/results/hostile_bench]
"""

import argparse
import fcntl
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import OccupancyGrid, Odometry, Path
import numpy as np
from piaug_msgs.msg import MPPIStatus
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import (DurabilityPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float32

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from piaug_nav.core.fileio import write_text_atomic  # noqa: E402
from piaug_nav.ros import msgs  # noqa: E402

BIN = pathlib.Path(sys.executable).parent
BURST = 2000
BURSTS = 3  # bursts of BURST messages, 3 s apart
CLOUD_BYTES = 60_000_000
LARGE = (1900, 0.021)  # cells per side, resolution (m): the audit's large costmap


class Client:
    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_hostile', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, predicate, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while not predicate() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def close(self) -> None:
        if not self.context.ok():
            return
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start(root: pathlib.Path, exe: str, args, log: pathlib.Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(root), PYTHONUNBUFFERED='1')
    return subprocess.Popen([str(BIN / exe), '--ros-args', *args], cwd=root, env=env,
                            stdout=open(log, 'w'), stderr=subprocess.STDOUT,
                            start_new_session=True)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


def memory_mb(pid: int) -> dict:
    """Return the process's resident memory (MB): all, private (anon) and shared memory.

    ``shmem`` is mostly the Fast DDS shared-memory segments of the other participants that
    this process maps to read their samples: their owners' memory, counted here too.
    """
    keys = {'VmRSS:': 'rss', 'RssAnon:': 'anon', 'RssShmem:': 'shmem'}
    out = {}
    for line in pathlib.Path(f'/proc/{pid}/status').read_text().splitlines():
        key = line.split(maxsplit=1)[0] if line else ''
        if key in keys:
            out[keys[key]] = int(line.split()[1]) / 1024.0
    return out


def odometry(t: float) -> Odometry:
    return msgs.numpy_to_odometry(msgs.OdometryData(
        t, np.zeros(3), np.array([0.0, 0, 0, 1]), np.array([1.0, 0, 0]), np.zeros(3), 'odom',
        'vehicle'))


def bench_burst(root: pathlib.Path, logs: pathlib.Path, samples: int, cells: int = 200,
                resolution: float = 0.5, bursts: int = BURSTS) -> dict:
    """Return /cmd rates (node stamps) at rest and during the 2000-message bursts.

    The costmap (5 Hz) is ``cells`` x ``cells`` at ``resolution`` (m), centred on the vehicle.
    """
    # the conventions given (a standing client cannot let the node detect them: it would
    # stay STALE_INPUT and its /cmd would be the watchdog's, not the solve's)
    proc = start(root, 'mppi_node', ['--params-file', str(REPO / 'params/mppi.yaml'),
                                     '--params-file', str(REPO / 'params/simulator.yaml'),
                                     '-p', 'device:=cpu', '-p', f'mppi.num_samples:={samples}'],
                 logs / f'mppi_{root.name}_{cells}.log')
    c = Client()
    try:
        n = c.node
        cmds = []
        n.create_subscription(TwistStamped, 'cmd', cmds.append, 1000)  # none lost in the burst
        statuses = []
        n.create_subscription(MPPIStatus, 'mppi/status', statuses.append, 1000)
        odom = n.create_publisher(Odometry, 'odometry/filtered_odom', 10)
        steer = n.create_publisher(Float32, 'ros_talon/current_position', 10)
        grid_pub = n.create_publisher(OccupancyGrid, 'local_costmap', 10)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        wps = n.create_publisher(Path, 'waypoints', latched)
        wps.publish(msgs.numpy_to_path(np.array([[300.0, 0], [600.0, 0]]),
                                       header=msgs.make_header(0, 'odom')))
        half = -0.5 * cells * resolution
        grid = msgs.GridData(np.zeros((cells, cells), np.int8), resolution,
                             np.array([half, half, 0]), np.array([0.0, 0, 0, 1]), 'odom', 0.0)

        def feed():
            t = time.time()
            odom.publish(odometry(t))
            steer.publish(Float32(data=0.0))

        def feed_grid():
            grid_pub.publish(msgs.numpy_to_occupancy_grid(grid._replace(stamp=time.time())))
        n.create_timer(0.05, feed)
        n.create_timer(0.2, feed_grid)
        if not c.spin_until(lambda: len(cmds) >= 20, 300):
            raise RuntimeError(f'mppi_node ({root}) gave no commands')

        def rate(t0, t1):
            stamps = [msgs.stamp_to_sec(m.header.stamp) for m in cmds]
            inside = [s for s in stamps if t0 <= s <= t1]
            return len(inside) / (t1 - t0), len(inside)

        def ok(t0, t1):  # statuses OK (a plan solved and published) of those in [t0, t1]
            inside = [m.status for m in statuses if t0 <= msgs.stamp_to_sec(m.header.stamp) <= t1]
            return sum(s == MPPIStatus.OK for s in inside), len(inside)

        def gap(t0, t1):  # the longest time without a /cmd in [t0, t1] (s)
            stamps = sorted(msgs.stamp_to_sec(m.header.stamp) for m in cmds)
            return float(np.diff([t0] + [s for s in stamps if t0 < s < t1] + [t1]).max())
        t0 = time.time()
        c.spin_for(5.0)
        rest = rate(t0, time.time())
        result = {'rest_hz': rest[0], 'rest_cmds': rest[1], 'rest_max_gap_s': gap(t0, time.time()),
                  'bursts': []}
        for _ in range(bursts):
            b0 = time.time()
            for _ in range(BURST):  # as fast as this client can; /cmd is read afterwards
                odom.publish(odometry(time.time()))
            b1 = time.time()
            c.spin_for(1.0)
            burst, burst_1s = rate(b0, b1), rate(b0, max(b1, b0 + 1.0))
            result['bursts'].append({
                'burst_s': b1 - b0, 'burst_hz': burst[0], 'burst_cmds': burst[1],
                'window_1s_hz': burst_1s[0], 'max_gap_s': gap(b0, b0 + 1.0),
                'ok_statuses_1s': ok(b0, b0 + 1.0)})
            c.spin_for(2.0)
        result['ok_statuses_rest'] = ok(t0, t0 + 5.0)
        return result
    finally:
        c.close()
        stop(proc)


def random_cloud(n: int, stamp: float, rng: np.random.Generator) -> PointCloud2:
    """Return a velodyne-layout cloud of ``n`` points uniform in a 100 m cube."""
    xyz = rng.uniform(-50, 50, (n, 3)).astype(np.float32)
    return msgs.arrays_to_pointcloud2({'x': xyz[:, 0], 'y': xyz[:, 1], 'z': xyz[:, 2],
                                       'time': np.zeros(n, np.float32)},
                                      msgs.make_header(stamp, 'velodyne_1'))


def big_cloud(stamp: float) -> PointCloud2:
    # velodyne layout: 22 bytes per point
    return random_cloud(CLOUD_BYTES // 22, stamp, np.random.default_rng(0))


def cloud_publisher(client: Client, node: str):
    """Return a lidar-topic publisher once ``node`` subscribes to it, 3 s later (settled)."""
    pub = client.node.create_publisher(PointCloud2, 'velodyne_1/velodyne_points',
                                       qos_profile_sensor_data)
    if not client.spin_until(lambda: pub.get_subscription_count() > 0, 60):
        raise RuntimeError(f'{node} did not subscribe')
    client.spin_for(3.0)
    return pub


def bench_memory(root: pathlib.Path, exe: str, logs: pathlib.Path, cloud: PointCloud2) -> dict:
    """Return the node's memory (MB) before, 3 s and 8 s after one 60 MB cloud.

    And 3 s after the sender (this client's participant, with its shared-memory segment)
    has gone.
    """
    proc = start(root, exe, ['--params-file', str(REPO / f'params/{exe}.yaml'), '-p',
                             'pose_source:=kiss'] if exe == 'costmap_node' else
                 ['--params-file', str(REPO / f'params/{exe}.yaml')],
                 logs / f'{exe}_{root.name}.log')
    c = Client()
    try:
        pub = cloud_publisher(c, f'{exe} ({root})')
        readings = {'before': memory_mb(proc.pid)}
        pub.publish(cloud)
        c.spin_for(3.0)
        readings['after_3s'] = memory_mb(proc.pid)
        c.spin_for(5.0)
        readings['after_8s'] = memory_mb(proc.pid)
        c.close()
        time.sleep(3.0)
        readings['sender_gone_3s'] = memory_mb(proc.pid)
        before = readings['before']
        return {'readings': readings, 'alive': proc.poll() is None,
                'ratio_8s': readings['after_8s']['rss'] / before['rss'],
                'ratio_anon_8s': readings['after_8s']['anon'] / before['anon'],
                'ratio_sender_gone': readings['sender_gone_3s']['rss'] / before['rss']}
    finally:
        c.close()
        stop(proc)


def claim_domain() -> None:
    """Hold a free ROS_DOMAIN_ID (the lock files test/ros_harness.py uses) for this run."""
    for domain in range(100, 0, -1):
        f = open(f'/tmp/piaug_nav_ros_domain_{domain}.lock', 'w')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        globals()['_DOMAIN_LOCK'] = f
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        return
    raise RuntimeError('no free ROS_DOMAIN_ID')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--baseline-root', type=pathlib.Path, default=None)
    ap.add_argument('--out', default='docs/results/hostile_bench')
    ap.add_argument('--logs', type=pathlib.Path, default=pathlib.Path('/tmp/bench_hostile'))
    ap.add_argument('--samples', type=int, default=512,
                    help='MPPI samples (figure-8 setting: 2048 do not fit 10 Hz on 2 cores)')
    ap.add_argument('--large-grid', action='store_true',
                    help='also the /cmd rate at rest with a 1900 x 1900 costmap at 0.021 m '
                    '(3.6 M cells, under limits.max_cells: the hostile audit of 2026-12-24)')
    args = ap.parse_args()
    claim_domain()
    args.logs.mkdir(parents=True, exist_ok=True)
    roots = [('this branch', REPO)]
    if args.baseline_root:
        roots.append(('baseline', args.baseline_root.resolve()))
    cloud = big_cloud(100.0)
    result = {'burst_messages': BURST, 'samples': args.samples,
              'load_start': os.getloadavg()[0], 'cloud_bytes': len(cloud.data), 'runs': {}}
    for name, root in roots:
        run = {'burst': bench_burst(root, args.logs, args.samples)}
        if args.large_grid:
            run['large_grid'] = bench_burst(root, args.logs, args.samples, LARGE[0],
                                            LARGE[1], bursts=0)
        for exe in ('map_node', 'costmap_node'):
            run[exe] = bench_memory(root, exe, args.logs, cloud)
        result['runs'][name] = run
        print(name, json.dumps(run, indent=1), flush=True)
    baseline = (' --baseline-root ...' if args.baseline_root else '') + (
        ' --large-grid' if args.large_grid else '')
    lines = ['# Hostile input: /cmd rate under an odometry burst, memory after a 60 MB cloud',
             '', f'`python tools/bench_hostile.py{baseline}` ({os.cpu_count()} cores, load '
             f'{result["load_start"]:.1f} at the start, {os.getloadavg()[0]:.1f} at the end; '
             f'mppi_node: params/mppi.yaml, KBM on cpu, {args.samples} samples; clouds: '
             'pose_source kiss for costmap_node).', '',
             '| code | /cmd at rest (longest gap) | burst | burst length | /cmd during the '
             'burst | in the 1 s from its start | longest gap in that 1 s | statuses OK in it '
             '| alive |', '|---|---|---|---|---|---|---|---|---|']
    for name, run in result['runs'].items():
        b = run['burst']
        alive = all(run[exe]['alive'] for exe in ('map_node', 'costmap_node'))
        for i, burst in enumerate(b['bursts']):
            rest = f'{b["rest_hz"]:.1f} Hz ({b["rest_max_gap_s"]:.2f} s)' if i == 0 else ''
            lines.append(
                f'| {name if i == 0 else ""} | {rest} | {i + 1} | {burst["burst_s"]:.2f} s | '
                f'{burst["burst_hz"]:.1f} Hz ({burst["burst_cmds"]} cmds) | '
                f'{burst["window_1s_hz"]:.1f} Hz | {burst["max_gap_s"]:.2f} s | '
                + '%d/%d' % tuple(burst['ok_statuses_1s']) + f' | {alive} |')
    if args.large_grid:
        lines += ['', f'/cmd at rest with a {LARGE[0]} x {LARGE[0]} costmap at {LARGE[1]} m '
                  '(5 Hz, each message a new costmap):', '',
                  '| code | /cmd at rest | longest gap | statuses OK |', '|---|---|---|---|']
        for name, run in result['runs'].items():
            g = run['large_grid']
            lines.append(f'| {name} | {g["rest_hz"]:.1f} Hz | {g["rest_max_gap_s"]:.2f} s | '
                         + '%d/%d |' % tuple(g['ok_statuses_rest']))
    lines += ['', 'Resident memory (MB): all (VmRSS) and, in brackets, private (RssAnon) / '
              "shared (RssShmem: mostly the sender's Fast DDS shared-memory segment, mapped "
              'to read its samples).', '',
              '| code | node | before | 3 s after the cloud | 8 s after | 3 s after the sender '
              'left | ratio 8 s: all (private) | ratio, sender gone |',
              '|---|---|---|---|---|---|---|---|']

    def cell(r):
        return f'{r["rss"]:.0f} ({r["anon"]:.0f} / {r["shmem"]:.0f})'
    for name, run in result['runs'].items():
        for exe in ('map_node', 'costmap_node'):
            m, r = run[exe], run[exe]['readings']
            lines.append(f'| {name} | {exe} | {cell(r["before"])} | {cell(r["after_3s"])} | '
                         f'{cell(r["after_8s"])} | {cell(r["sender_gone_3s"])} | '
                         f'{m["ratio_8s"]:.2f} ({m["ratio_anon_8s"]:.2f}) | '
                         f'{m["ratio_sender_gone"]:.2f} |')
    write_text_atomic(REPO / f'{args.out}.md', '\n'.join(lines) + '\n')
    write_text_atomic(REPO / f'{args.out}.json', json.dumps(result, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
