"""Per-sweep cost of the mapping stack on simulator lidar sweeps (issue 6).

Drives the built-in simulator (``piaug_nav.core.sim``, 32 beams x 1800 azimuths at 10 Hz, GPS/INS
odometry at 50 Hz) for ``--scans`` sweeps, then replays them (the INS messages in between)
through the costmap and local-map pipelines with the parameters of
``params/costmap_node.yaml`` and ``params/map_node.yaml`` (``--pose-source`` overrides the
costmap's). Per sweep it times KISS-ICP's own ``register_frame`` on a separate KissICP with the
same KISS settings (the baseline), our registration (input checks + the pose source: INS
deskew and placement, or KISS-ICP with or without the INS prior + frames), the gridmap update
(overhang filter + binning), the costmap, and the local maps (colouring with a 256 x 136
image, binning, window). Targets: whole costmap path <= 1.5 x the baseline median; local maps
< 20 ms.
"""

import argparse
import dataclasses
import os
import statistics
import sys
import time
from typing import Dict, List, Tuple

from kiss_icp.kiss_icp import KissICP
import numpy as np

from piaug_nav.core import config as cfg, paths
from piaug_nav.core.mapping.ins import InsSample, vehicle_sample
from piaug_nav.core.mapping.odometry import Skipped
from piaug_nav.core.mapping.pipeline import (CostmapNodeConfig, CostmapPipeline, MapNodeConfig,
                                             MapPipeline, POSE_SOURCES)
from piaug_nav.tools.bench import common
from piaug_nav.tools.commands import argtypes

STAGES = ('kiss_icp_baseline', 'registration', 'gridmap_update', 'costmap', 'costmap_path',
          'local_maps')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the benchmark's options."""
    parser.add_argument('--scans', type=argtypes.integer(1, 100000), default=60,
                        help='sweeps to time (default 60)')
    parser.add_argument('--warmup', type=argtypes.integer(0, 100000), default=5,
                        help='sweeps before timing starts')
    parser.add_argument('--seed', type=argtypes.seed, default=0, help='simulator seed')
    parser.add_argument('--speed', type=argtypes.real(0.0, 40.0, low_open=True), default=4.0,
                        help='m/s while recording')
    parser.add_argument('--pose-source', default='', choices=('',) + POSE_SOURCES,
                        help="costmap pose_source (default: the params file's)")
    parser.add_argument('--json', metavar='PATH', help='write the results as JSON')


Recorded = List[Tuple[np.ndarray, List[InsSample]]]


def record_sweeps(seed: int, count: int, speed: float) -> Recorded:
    """Return ``count`` simulator sweeps (structured VELODYNE arrays) while driving.

    Each comes with the INS samples (vehicle frame, s since the start) emitted before it.
    """
    from piaug_nav.core.sim.config import CameraSimConfig, ImuSimConfig, SimConfig
    from piaug_nav.core.sim.simulator import Simulator
    from piaug_nav.tools.harness.mapping_evaluate import choose_heading, drive
    config = SimConfig(seed=seed, camera=CameraSimConfig(enabled=False),
                       imu=ImuSimConfig(enabled=False))
    sim = Simulator(config)
    heading = choose_heading(sim.world)
    sim = Simulator(config, sim.world, start=(0.0, 0.0, heading))
    out: Recorded = []
    ins: List[InsSample] = []
    for m in drive(sim, heading, (count + 1) * 0.1, speed,
                   (config.lidar.topic, config.odom.topic)):
        if m.topic == config.odom.topic:
            o = m.data
            ins.append(vehicle_sample(o.stamp - sim.start_ns * 1e-9, o.position, o.quaternion,
                                      o.linear, o.angular))
        else:
            out.append((m.data.points, ins))
            ins = []
    return out[:count]


def _timed(fn):
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def time_sweeps(sweeps: Recorded, warmup: int,
                pose_source: str = '') -> Dict[str, List[float]]:
    """Run every sweep through both pipelines; return per-stage seconds of the timed sweeps."""
    costmap_cfg = cfg.load_config(paths.params_file('costmap_node.yaml'), 'costmap_node',
                                  CostmapNodeConfig)
    if pose_source:
        costmap_cfg = dataclasses.replace(costmap_cfg, pose_source=pose_source)
    map_cfg = cfg.load_config(paths.params_file('map_node.yaml'), 'map_node', MapNodeConfig)
    pipeline, maps = CostmapPipeline(costmap_cfg), MapPipeline(map_cfg)
    baseline = KissICP(costmap_cfg.odometry.kiss())
    image = np.random.default_rng(0).integers(0, 256, (136, 256, 3), dtype=np.uint8)
    samples: Dict[str, List[float]] = {name: [] for name in STAGES}
    for k, (pts, ins) in enumerate(sweeps):
        for sample in ins:
            pipeline.add_ins(sample)
        xyz = np.stack([pts['x'], pts['y'], pts['z']], axis=1)
        times = pts['time']
        stamps = times.astype(np.float64) if costmap_cfg.odometry.deskew else np.zeros(0)
        ok = np.isfinite(xyz).all(axis=1)
        _, t_base = _timed(lambda: baseline.register_frame(xyz[ok].astype(np.float64), stamps))
        registered, t_reg = _timed(lambda: pipeline.odometry.register(xyz, times, 0.1 * k))
        if isinstance(registered, Skipped):
            continue
        _, t_grid = _timed(lambda: pipeline.update_grid(registered))
        _, t_cost = _timed(lambda: pipeline.costmap(registered.stamp))
        _, t_maps = _timed(lambda: maps.add(registered.points, registered.vehicle_pose,
                                            registered.stamp, image))
        if k < warmup:
            continue
        for name, value in zip(STAGES, (t_base, t_reg, t_grid, t_cost,
                                        t_reg + t_grid + t_cost, t_maps)):
            samples[name].append(value)
    return samples


def run(args: argparse.Namespace) -> int:
    """Record sweeps, time them, print a table and write JSON."""
    if args.scans < 1 or args.warmup < 0:
        print('piaug bench mapping: --scans must be >= 1 and --warmup >= 0', file=sys.stderr)
        return 2
    print(f'recording {args.scans + args.warmup} simulator sweeps ...', file=sys.stderr)
    sweeps = record_sweeps(args.seed, args.scans + args.warmup, args.speed)
    samples = time_sweeps(sweeps, args.warmup, args.pose_source)
    median = {name: 1e3 * statistics.median(v) for name, v in samples.items() if v}
    ratio = median['costmap_path'] / median['kiss_icp_baseline']
    targets = {'costmap_path_over_kiss_icp': {'value': round(ratio, 3), 'target': '<= 1.5',
                                              'met': ratio <= 1.5},
               'local_maps_ms': {'value': round(median['local_maps'], 2), 'target': '< 20',
                                 'met': median['local_maps'] < 20.0}}
    points = int(np.median([len(s) for s, _ in sweeps]))
    source = args.pose_source or cfg.load_config(paths.params_file('costmap_node.yaml'),
                                                 'costmap_node', CostmapNodeConfig).pose_source
    rows = [(name, f'{median[name]:.2f}', f'{1e3 * np.percentile(samples[name], 90):.2f}')
            for name in STAGES]
    print(common.markdown_table(('stage (per sweep)', 'median ms', 'p90 ms'), rows))
    print(f'\n{len(samples["registration"])} sweeps of {points} points (median), '
          f'pose_source {source}, {os.cpu_count()} CPUs; costmap path / KISS-ICP = '
          f'{ratio:.2f} (target <= 1.5): '
          f'{"met" if ratio <= 1.5 else "MISSED"}; local maps {median["local_maps"]:.1f} ms '
          f'(target < 20): {"met" if median["local_maps"] < 20 else "MISSED"}')
    if args.json:
        common.write_json(args.json, {
            'bench': 'mapping', 'sweeps': len(samples['registration']),
            'points_per_sweep': points, 'median_ms': {k: round(v, 3) for k, v in median.items()},
            'targets': targets, 'cpus': os.cpu_count(),
            'load_average_1min': round(os.getloadavg()[0], 2), 'seed': args.seed,
            'pose_source': source})
    return 0
