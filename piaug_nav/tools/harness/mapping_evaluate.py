"""Mapping accuracy on the built-in simulator, against its ground truth.

``python -m piaug_nav.tools.harness.mapping_evaluate [--seed S ...] [--duration T]
[--pose-source P ...] [--world default|features] [--out docs/results]`` drives the simulated
vehicle (its own truth model, terrain, 32-beam lidar and GPS/INS odometry,
``piaug_nav.core.sim``) along a straight line out of the obstacle-free start area into the
hills, past trees and rocks, feeds every sweep
and every INS message, in the order the simulator emits them, to the costmap and local-map
pipelines with the parameters of ``params/costmap_node.yaml`` and ``params/map_node.yaml``
(``--pose-source`` overrides the costmap's ``pose_source``), and measures:

- odometry drift: |position error| / distance travelled, the pipeline's vehicle pose vs the
  true one. pose_source kiss: the odom frame starts at the true pose of the first sweep;
  kiss_ins_prior and ins: at the first INS pose (the simulator's INS frame is its world
  frame, so nothing of the truth is used). With ins this is the INS's own error;
- costmap: obstacle cells (a cell whose true height above the terrain reaches
  ``lethal_height`` anywhere in it; trunks and rocks; canopies are overhangs) within
  ``--range`` m of the vehicle that are lethal, over the observed ones and over all of them;
  free observed cells (no lethal truth within one cell) that are lethal;
- height: RMS of the ground estimate minus the true terrain in observed free cells, and of
  the local maps' mean height minus the true terrain (relative to the true vehicle z);
- fallbacks: registered sweeps with a note (a missing INS, the first sweep's INS deskew), of
  which ins_rejected: kiss_ins_prior registrations rejected by the INS gate.

Results are simulated data and labelled so; the simulator's parameters are its own (fixed in
``piaug_nav.core.sim.config``), nothing here tunes them. ``--world features`` is an additional,
labelled world: the same generator with obstacles from 10 m of the start instead of 30 m
(``WorldConfig.clear_radius``), so that the lidar sees structure from the first sweep; it
never replaces the default world.
"""

import argparse
import dataclasses
import json
import math
import pathlib
import sys
from typing import Dict, List

import numpy as np

from piaug_nav.core import config as cfg, fileio, paths
from piaug_nav.core.mapping.costmap import estimate_ground, window_cells
from piaug_nav.core.mapping.ins import vehicle_sample
from piaug_nav.core.mapping.odometry import reference_offset, Skipped, usable_times
from piaug_nav.core.mapping.pipeline import (CostmapNodeConfig, CostmapPipeline, MapNodeConfig,
                                             MapPipeline, pose_from_values, POSE_SOURCES)
from piaug_nav.tools.commands import argtypes

LOOKAHEAD = 8.0  # m, pure pursuit along the test line
WORLDS = {'default': {}, 'features': {'clear_radius': 10.0}}  # WorldConfig overrides


def choose_heading(world, length: float = 150.0, half_width: float = 5.0) -> float:
    """Return the heading (rad) of the straight drive: a clear corridor with obstacles near."""
    ob, best = world.obstacles, (-1, 0.0)
    for heading in np.linspace(0, 2 * np.pi, 72, endpoint=False):
        u = np.array([math.cos(heading), math.sin(heading)])
        along = ob.x * u[0] + ob.y * u[1]
        across = np.abs(-ob.x * u[1] + ob.y * u[0])
        ahead = (along > 0) & (along < length)
        if (ahead & (across < half_width + ob.footprint + 2.0)).any():
            continue
        score = int((ahead & (across < 20.0)).sum())
        best = max(best, (score, heading))
    return best[1]


def drive(sim, heading: float, duration: float, speed: float, topics=None) -> List:
    """Drive along the line through the start with ``heading``; return the messages.

    :param topics: the topics to keep, in emission order (default: the lidar's only)
    """
    p, topics = sim.config.vehicle, topics or (sim.config.lidar.topic,)
    u = np.array([math.cos(heading), math.sin(heading)])
    sweeps, steps = [], int(round(duration * sim.config.control_rate_hz))
    for _ in range(steps):
        snap = sim.snapshot()
        pos, yaw = snap.position[:2], snap.euler[2]
        target = (pos @ u + LOOKAHEAD) * u  # a point ahead on the line
        alpha = math.atan2(target[1] - pos[1], target[0] - pos[0]) - yaw
        delta = math.atan2(2 * p.wheelbase * math.sin(alpha), LOOKAHEAD)
        steer = float(np.clip(delta / p.steer_gain, -1.0, 1.0))
        throttle = float(np.clip(0.25 + 0.15 * (speed - snap.linear[0]), 0.0, 0.8))
        sweeps.extend(m for m in sim.step(throttle, steer).messages if m.topic in topics)
    return sweeps


def pose_values(truth: Dict[str, np.ndarray], t: float) -> tuple:
    """Return the true (x, y, z, roll, pitch, yaw) at ``t`` s after the start (interpolated)."""
    values = [float(np.interp(t, truth['t'], truth[k])) for k in ('x', 'y', 'z', 'roll', 'pitch')]
    return tuple(values) + (float(np.interp(t, truth['t'], np.unwrap(truth['yaw']))),)


def true_pose(truth: Dict[str, np.ndarray], t: float) -> np.ndarray:
    """Return the true 4x4 vehicle pose at ``t`` s after the start (interpolated)."""
    return pose_from_values(pose_values(truth, t))


def obstacle_height(world, xy: np.ndarray) -> np.ndarray:
    """Return the true obstacle height above the terrain at ``xy`` (..., 2): trunks, rocks."""
    from piaug_nav.core.sim.world import ROCK, ROCK_SINK
    ob, out = world.obstacles, np.zeros(xy.shape[:-1])
    centre = xy.reshape(-1, 2).mean(axis=0)
    near = np.flatnonzero(np.hypot(ob.x - centre[0], ob.y - centre[1]) < 60.0)
    for k in near:
        rho = np.hypot(xy[..., 0] - ob.x[k], xy[..., 1] - ob.y[k])
        if ob.kind[k] == ROCK:
            h = np.sqrt(np.maximum(ob.radius[k] ** 2 - rho ** 2, 0.0)) - ROCK_SINK * ob.radius[k]
            h = np.where(rho < ob.radius[k], h, 0.0)
        else:
            h = np.where(rho <= ob.radius[k], ob.height[k], 0.0)
        out = np.maximum(out, h)
    return out


def cell_truth(world, to_world: np.ndarray, origin: np.ndarray, shape, res: float, sub: int = 4):
    """Return (max obstacle height over each cell, terrain at the cell centre), (H, W) each."""
    h, w = shape
    offsets = (np.arange(sub) + 0.5) / sub
    rows, cols = np.mgrid[0:h * sub, 0:w * sub]
    local = np.stack([origin[0] + (cols // sub + offsets[cols % sub]) * res,
                      origin[1] + (rows // sub + offsets[rows % sub]) * res], axis=-1)
    xy = local @ to_world[:2, :2].T + to_world[:2, 3]
    top = obstacle_height(world, xy).reshape(h, sub, w, sub).max(axis=(1, 3))
    centres = np.stack(np.meshgrid(origin[0] + (np.arange(w) + 0.5) * res,
                                   origin[1] + (np.arange(h) + 0.5) * res), axis=-1)
    terrain = world.height_at(centres @ to_world[:2, :2].T + to_world[:2, 3])
    return top, terrain


def costmap_metrics(pipeline: CostmapPipeline, world, to_world: np.ndarray,
                    vehicle_odom: np.ndarray, max_range: float) -> Dict[str, np.ndarray]:
    """Return per-cell arrays of one costmap checkpoint, flattened and masked to the range."""
    stats, c = pipeline.grid.stats(), pipeline.config.costmap
    cells = pipeline.costmap(0.0).cells
    top, terrain = cell_truth(world, to_world, stats.origin, cells.shape, stats.resolution)
    lethal_truth = top >= c.lethal_height
    from scipy import ndimage
    near_lethal = ndimage.binary_dilation(lethal_truth, iterations=1)
    rows, cols = np.mgrid[0:cells.shape[0], 0:cells.shape[1]]
    x = stats.origin[0] + (cols + 0.5) * stats.resolution - vehicle_odom[0, 3]
    y = stats.origin[1] + (rows + 0.5) * stats.resolution - vehicle_odom[1, 3]
    in_range = np.hypot(x, y) <= max_range
    observed = cells >= 0
    ground = estimate_ground(np.where(observed, stats.low, np.nan),
                             window_cells(c.ground_window, stats.resolution))
    # odom z -> world z through the aligned frame (a near-level rotation at the start)
    ground_world = ground + to_world[2, 3]
    free = in_range & observed & ~near_lethal & (top < 0.05)
    return {'obstacle_lethal': (cells == 100)[in_range & lethal_truth],
            'obstacle_observed': observed[in_range & lethal_truth],
            'free_lethal': (cells == 100)[free],
            'height_error': (ground_world - terrain)[free]}


def local_map_errors(mapper: MapPipeline, world, to_world: np.ndarray, pose_odom: np.ndarray,
                     true_vehicle: np.ndarray) -> np.ndarray:
    """Return mean-height errors (valid, obstacle-free cells) of the local maps at a pose."""
    maps = mapper.mapper.extract(pose_odom)
    corner_world = to_world @ maps.origin_pose
    top, terrain = cell_truth(world, corner_world, np.zeros(2), maps.valid.shape,
                              maps.resolution)
    valid = (maps.valid == 1) & (top < 0.05)
    return (maps.heights[2] - (terrain - true_vehicle[2, 3]))[valid]


def evaluate(seed: int, duration: float, speed: float, max_range: float,
             costmap_params: str, map_params: str, pose_source: str = '',
             world: str = 'default') -> Dict:
    """Run the drive and return the metrics (see the module docstring)."""
    from piaug_nav.core.sim.config import CameraSimConfig, ImuSimConfig, SimConfig, WorldConfig
    from piaug_nav.core.sim.simulator import Simulator
    sim_config = SimConfig(seed=seed, camera=CameraSimConfig(enabled=False),
                           imu=ImuSimConfig(enabled=False), world=WorldConfig(**WORLDS[world]))
    sim = Simulator(sim_config)
    heading = choose_heading(sim.world)
    sim = Simulator(sim_config, sim.world, start=(0.0, 0.0, heading))
    messages = drive(sim, heading, duration, speed,
                     (sim_config.lidar.topic, sim_config.odom.topic))
    sweeps = [m for m in messages if m.topic == sim_config.lidar.topic]
    truth = sim.truth()
    costmap_cfg = cfg.load_config(costmap_params, 'costmap_node', CostmapNodeConfig)
    if pose_source:
        costmap_cfg = dataclasses.replace(costmap_cfg, pose_source=pose_source)
    map_cfg = cfg.load_config(map_params, 'map_node', MapNodeConfig)
    if costmap_cfg.pose_source == 'kiss':
        # The odom frame starts at the true pose of the first sweep (an INS gives roll and
        # pitch on a vehicle), so estimates and truth share the world frame.
        times = sweeps[0].data.points['time']
        t_first = (sweeps[0].stamp_ns - sim.start_ns) * 1e-9 + reference_offset(
            usable_times(times, np.ones(len(times), bool)), costmap_cfg.odometry.deskew)
        costmap_cfg = dataclasses.replace(costmap_cfg, initial_pose=pose_values(truth, t_first))
    pipeline, mapper = CostmapPipeline(costmap_cfg), MapPipeline(map_cfg)
    start_ns, to_world, errors, dist, travelled = sim.start_ns, np.eye(4), [], [], 0.0
    checks: Dict[str, list] = {'obstacle_lethal': [], 'obstacle_observed': [],
                               'free_lethal': [], 'height_error': [], 'local_error': []}
    previous, skipped, k, rejected, notes = None, 0, -1, 0, 0
    for msg in messages:
        if msg.topic == sim_config.odom.topic:
            o = msg.data
            pipeline.add_ins(vehicle_sample(o.stamp - start_ns * 1e-9, o.position, o.quaternion,
                                            o.linear, o.angular,
                                            sim_config.odom.heading_offset))  # its own
            continue
        k += 1
        pts = msg.data.points
        xyz = np.stack([pts['x'], pts['y'], pts['z']], axis=1)
        out = pipeline.process(xyz, pts['time'], (msg.stamp_ns - start_ns) * 1e-9)
        if isinstance(out, Skipped):
            skipped += 1
            continue
        registered, _ = out
        notes += bool(registered.note)
        rejected += 'rejected' in registered.note
        truth_pose = true_pose(truth, registered.stamp)
        estimate = to_world @ registered.vehicle_pose
        if previous is not None:
            travelled += float(np.linalg.norm(truth_pose[:3, 3] - previous[:3, 3]))
        previous = truth_pose
        errors.append(float(np.linalg.norm(estimate[:3, 3] - truth_pose[:3, 3])))
        dist.append(travelled)
        mapper.add(registered.points, registered.vehicle_pose, registered.stamp)
        if k % 20 == 19:
            for name, values in costmap_metrics(pipeline, sim.world, to_world,
                                                registered.vehicle_pose, max_range).items():
                checks[name].append(values)
            checks['local_error'].append(local_map_errors(mapper, sim.world, to_world,
                                                          registered.vehicle_pose, truth_pose))
    joined = {k: np.concatenate(v) if v else np.zeros(0) for k, v in checks.items()}
    far = np.asarray(dist) >= 20.0
    return {
        'world': world, 'pose_source': costmap_cfg.pose_source,
        'seed': seed, 'duration_s': duration, 'speed_mps': speed, 'range_m': max_range,
        'heading_rad': round(float(heading), 4), 'sweeps': len(sweeps), 'skipped': skipped,
        'fallbacks': notes, 'ins_rejected': rejected,
        'points_per_sweep': int(np.median([len(m.data.points) for m in sweeps])),
        'distance_m': round(travelled, 2),
        'final_error_m': round(errors[-1], 3),
        'drift_final_pct': round(100 * errors[-1] / max(travelled, 1e-9), 3),
        'drift_max_pct': round(100 * float(np.max(np.asarray(errors)[far] / np.asarray(dist)[far]))
                               if far.any() else float('nan'), 3),
        'obstacle_cells': int(len(joined['obstacle_lethal'])),
        'obstacle_cells_observed': int(joined['obstacle_observed'].sum()),
        'obstacle_recall_observed_pct': _pct(joined['obstacle_lethal'].sum(),
                                             joined['obstacle_observed'].sum()),
        'obstacle_recall_all_pct': _pct(joined['obstacle_lethal'].sum(),
                                        len(joined['obstacle_lethal'])),
        'free_cells_observed': int(len(joined['free_lethal'])),
        'free_lethal_pct': _pct(joined['free_lethal'].sum(), len(joined['free_lethal'])),
        'ground_rms_m': _rms(joined['height_error']),
        'local_map_mean_rms_m': _rms(joined['local_error']),
        'local_map_cells': int(len(joined['local_error'])),
    }


def _pct(num, den) -> float:
    return round(100.0 * float(num) / float(den), 2) if den else float('nan')


def _rms(values: np.ndarray) -> float:
    return round(float(np.sqrt(np.mean(np.square(values)))), 4) if len(values) else float('nan')


TARGETS = (('drift_final_pct', '<', 1.0), ('drift_max_pct', '<', 1.0),
           ('obstacle_recall_observed_pct', '>=', 95.0), ('obstacle_recall_all_pct', '>=', 95.0),
           ('free_lethal_pct', '<=', 2.0), ('ground_rms_m', '<', 0.1),
           ('local_map_mean_rms_m', '<', 0.1))


def report(results: List[Dict], command: str) -> str:
    """Return the Markdown report of the runs: one table per (world, pose source)."""
    lines = ['# Mapping accuracy (simulated data)', '',
             'Produced by `' + command + '` (piaug_nav/tools/harness/mapping_evaluate.py: '
             'definitions in its '
             "docstring). The simulator (piaug_nav/core/sim) is the project's own; these are "
             'simulated results, not TartanDrive ones.']
    groups: Dict[tuple, List[Dict]] = {}
    for r in results:
        groups.setdefault((r['world'], r['pose_source']), []).append(r)
    for (world, source), runs in groups.items():
        label = '' if world == 'default' else \
            f' (feature-rich world: obstacles from {WORLDS[world]["clear_radius"]} m)'

        lines += ['', f'## world {world}{label}, pose_source {source}', '',
                  '| metric | target | ' + ' | '.join(f'seed {r["seed"]}' for r in runs) + ' |',
                  '|---|---|' + '---|' * len(runs)]
        for key, op, bound in TARGETS:
            cells = []
            for r in runs:
                v = r[key]
                ok = (v < bound if op == '<' else v >= bound if op == '>=' else v <= bound)
                cells.append(f'{v} {"met" if ok else "MISSED"}')
            lines.append(f'| {key} | {op} {bound} | ' + ' | '.join(cells) + ' |')
        for key in ('distance_m', 'sweeps', 'skipped', 'fallbacks', 'ins_rejected',
                    'points_per_sweep', 'final_error_m', 'obstacle_cells',
                    'obstacle_cells_observed', 'free_cells_observed',
                    'local_map_cells'):
            lines.append(f'| {key} | | ' + ' | '.join(str(r[key]) for r in runs) + ' |')
    return '\n'.join(lines) + '\n'


def main(argv=None) -> int:
    """Entry point: ``python -m piaug_nav.tools.harness.mapping_evaluate``."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seed', type=argtypes.seed, nargs='+', default=[0])
    parser.add_argument('--duration', type=argtypes.real(0.0, 1e6, low_open=True), default=30.0,
                        help='s of driving per run')
    parser.add_argument('--speed', type=argtypes.real(0.0, 40.0, low_open=True), default=4.0,
                        help='m/s')
    parser.add_argument('--range', type=argtypes.positive, default=20.0, dest='max_range',
                        help='m around the vehicle in which cells are scored')
    parser.add_argument('--pose-source', nargs='+', default=[''], choices=('',) + POSE_SOURCES,
                        help="costmap pose_source(s) to run (default: the params file's)")
    parser.add_argument('--world', nargs='+', default=['default'], choices=tuple(WORLDS),
                        help='default, and/or features (an additional, labelled world)')
    parser.add_argument('--out', default='docs/results', help='folder for the .md and .json')
    parser.add_argument('--name', default='mapping_accuracy_runs',
                        help='stem of the output files (mapping_accuracy.md is hand-written)')
    parser.add_argument('--costmap-params', default=str(paths.params_file('costmap_node.yaml')))
    parser.add_argument('--map-params', default=str(paths.params_file('map_node.yaml')))
    args = parser.parse_args(argv)
    results = [evaluate(s, args.duration, args.speed, args.max_range, args.costmap_params,
                        args.map_params, source, world)
               for world in args.world for source in args.pose_source for s in args.seed]
    command = ('python -m piaug_nav.tools.harness.mapping_evaluate '
               + ' '.join(argv or sys.argv[1:]))
    out = pathlib.Path(args.out)
    fileio.write_text_atomic(out / f'{args.name}.md', report(results, command.strip()))
    fileio.write_text_atomic(out / f'{args.name}.json',
                             json.dumps({'command': command.strip(), 'runs': results},
                                        indent=2) + '\n')
    print(report(results, command.strip()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
