"""Simulator benchmark: real-time factor of the truth dynamics alone and with the sensors.

Each row drives the default world (300 m, built once, not timed) with the ``balanced``
human-like driver for ``--duration`` simulated seconds and reports the real-time factor
RTF = simulated seconds / wall seconds (the driver's decisions are in every row):
- dynamics: truth model + terrain contact, no sensors (``--duration-dynamics`` seconds);
- one row per sensor group at its default rate: lidar, camera, proprioceptive (odometry,
  IMU, steering feedback, wheel speeds);
- all sensors: every sensor, messages as plain data (what ``Simulator.step`` returns);
- all sensors + bag: as ``piaug simulate`` runs it, serialised into a ROS 1 bag (temp dir).
Targets (issue 4, two CPU cores): dynamics >= 50x real time; all sensors >= 1x.
"""

import argparse
import dataclasses
import pathlib
import sys
import tempfile
import time
from typing import Any, Dict, List

from piaug_nav.tools.commands import argtypes

ROWS = (  # name, enabled sensor groups, write a bag
    ('dynamics', (), False),
    ('lidar', ('lidar',), False),
    ('camera', ('camera',), False),
    ('proprioceptive', ('odom', 'imu', 'steer_feedback', 'wheel_rpm'), False),
    ('all sensors', ('lidar', 'camera', 'odom', 'imu', 'steer_feedback', 'wheel_rpm'), False),
    ('all sensors + bag', ('lidar', 'camera', 'odom', 'imu', 'steer_feedback', 'wheel_rpm'),
     True),
)
SENSORS = ('lidar', 'camera', 'odom', 'imu', 'steer_feedback', 'wheel_rpm')
TARGETS = {'dynamics': 50.0, 'all sensors': 1.0}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the benchmark options."""
    parser.add_argument('--duration', type=argtypes.real(0.0, 1e6, low_open=True), default=10.0,
                        help='simulated seconds per sensor row (default 10)')
    parser.add_argument('--duration-dynamics', type=argtypes.real(0.0, 1e6, low_open=True),
                        default=120.0,
                        help='simulated seconds for the dynamics row (default 120)')
    parser.add_argument('--seed', type=argtypes.seed, default=0, help='world and driver seed')
    parser.add_argument('--quick', action='store_true',
                        help='a 60 m world, 1 s rows (for tests; not representative)')
    parser.add_argument('--json', default='', metavar='PATH', help='also write the results')


def _config(base, groups) -> Any:
    changes = {name: dataclasses.replace(getattr(base, name), enabled=name in groups)
               for name in SENSORS}
    return dataclasses.replace(base, **changes)


def _drive(config, world, seconds: float, bag_dir) -> Dict[str, Any]:
    import numpy as np

    from piaug_nav.core.sim.bag import BagWriter
    from piaug_nav.core.sim.driver import Driver
    from piaug_nav.core.sim.simulator import Simulator
    sim = Simulator(config, world)
    driver = Driver(config.driver, world, config.vehicle, np.random.default_rng(config.seed),
                    1.0 / config.control_rate_hz)
    steps = int(round(seconds * config.control_rate_hz))
    messages = 0
    start = time.perf_counter()
    if bag_dir is None:
        for _ in range(steps):
            messages += len(sim.step(*driver.act(sim.snapshot())).messages)
    else:
        with BagWriter(pathlib.Path(bag_dir) / 'bench.bag', 'ros1', config) as writer:
            for _ in range(steps):
                for message in sim.step(*driver.act(sim.snapshot())).messages:
                    writer.write(message)
                    messages += 1
    wall = time.perf_counter() - start
    return {'sim_s': steps / config.control_rate_hz, 'wall_s': wall,
            'rtf': steps / config.control_rate_hz / wall, 'messages': messages}


def measure(args: argparse.Namespace) -> List[Dict[str, Any]]:
    """Run every row; return one dict per row."""
    from piaug_nav.core.sim.config import DriverConfig, SimConfig, WorldConfig
    from piaug_nav.core.sim.world import World
    base = SimConfig(seed=args.seed, driver=DriverConfig(profile='balanced'))
    if args.quick:
        base = dataclasses.replace(base, world=WorldConfig(size=60.0, clear_radius=8.0))
    world = World.from_config(base)
    rows = []
    for name, groups, with_bag in ROWS:
        seconds = args.duration_dynamics if name == 'dynamics' else args.duration
        seconds = 1.0 if args.quick else seconds
        with tempfile.TemporaryDirectory() as tmp:
            result = _drive(_config(base, groups), world, seconds, tmp if with_bag else None)
        rows.append({'row': name, **result})
        print(f'  {name}: {result["rtf"]:.2f}x real time', file=sys.stderr)
    return rows


def table(rows: List[Dict[str, Any]]) -> str:
    """Return the Markdown table of the rows."""
    from piaug_nav.tools.bench.common import markdown_table
    body = [[r['row'], f'{r["sim_s"]:.0f}', f'{r["wall_s"]:.2f}', f'{r["rtf"]:.2f}',
             r['messages'], f'>= {TARGETS[r["row"]]:g}x' if r['row'] in TARGETS else '']
            for r in rows]
    return markdown_table(['row', 'sim s', 'wall s', 'real-time factor', 'messages',
                           'target'], body)


def run(args: argparse.Namespace) -> int:
    """Measure, print the table, write the JSON."""
    from piaug_nav.core.errors import UserError
    from piaug_nav.tools.bench.common import environment, write_json
    if args.duration <= 0 or args.duration_dynamics <= 0:
        raise UserError('--duration and --duration-dynamics must be positive')
    rows = measure(args)
    by_row = {r['row']: r['rtf'] for r in rows}
    targets = [{'target': f'{name} real-time factor >= {limit:g}', 'value': by_row[name],
                'met': by_row[name] >= limit} for name, limit in TARGETS.items()]
    print(table(rows))
    for t in targets:
        print(f'{t["target"]}: {t["value"]:.2f} ({"met" if t["met"] else "NOT met"})')
    if args.json:
        write_json(args.json, {'benchmark': 'sim', 'quick': args.quick, 'seed': args.seed,
                               'rows': rows, 'targets': targets,
                               'environment': environment('cpu')})
    return 0
