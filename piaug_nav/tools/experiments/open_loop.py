"""Constant commands on flat ground: what each model predicts against the simulated vehicle.

The closed-loop misses of PIAug (the 1 m figure-8, the from-rest test) need a cause; this
separates the two things a controller relies on, from the observations the network sees in
the figure-8 (the simulator's camera image and lidar maps, :class:`Observations`):

- **speed**: from rest, throttle u held for 5 s, steer 0: the speed at 1, 2, 3 and 5 s;
- **turning**: after 2 s straight at a start throttle, (throttle, steer) held for 3 s: the
  heading change, and its ratio to the vehicle's (1 = as tight as the vehicle, > 1 tighter);
- **plans**: what the controller sees at the start of the from-rest closed-loop test (at
  rest at the origin heading +x, the goal 5 m behind and to the left at ``PLAN_GOAL``,
  radius 1 m): the default critics' cost of each constant (throttle, steer) plan over the
  controller's horizon, on the vehicle's own trajectory (truth) and on each model's
  prediction. A model that ranks the plans as the vehicle does leads MPPI where the vehicle
  can go; one that scores the fast turns high makes it choose slow ones.

The truth is the simulator's vehicle (``core.sim``, its documented parameters); every model
is rolled out open loop from the state where the command starts, with the image and maps
observed there. Writes ``open_loop.json``
and ``open_loop.md``.

Run: ``python -m piaug_nav.tools.experiments.open_loop --models A.pt B.pt --out DIR``.
"""

import argparse
import json
import math
import sys
from typing import Dict, List, Sequence

import numpy as np
import torch

from piaug_nav.core import paths
from piaug_nav.core.config import load_config
from piaug_nav.core.control import config as cc, critics
from piaug_nav.core.data.dataset import relative
from piaug_nav.core.data.maps import LidarMaps
from piaug_nav.core.dynamics.modelfile import load_models
from piaug_nav.core.dynamics.observations import image_to_tensor
from piaug_nav.core.dynamics.state import network_to_kbm, odometry_to_state
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import write_text_atomic
from piaug_nav.core.mapping.pipeline import MapNodeConfig
from piaug_nav.core.sim.config import SimConfig, WorldConfig
from piaug_nav.core.sim.kinematics import quaternion
from piaug_nav.core.sim.messages import CameraImage, LidarScan
from piaug_nav.core.sim.simulator import Simulator
from piaug_nav.core.sim.world import World
from piaug_nav.tools.commands import argtypes

IMAGE, MAPS = torch.zeros(3, 128, 128), torch.zeros(7, 64, 64)  # blank observations
DT = 0.1  # s per model step (two of the simulator's 20 Hz control periods)
SPEED_THROTTLES = (0.1, 0.2, 0.3, 0.4, 0.6)
SPEED_TIMES = (1.0, 2.0, 3.0, 5.0)  # s
# (start throttle for 2 s straight, throttle, steer) held for TURN_SECONDS
TURNS = ((0.3, 0.3, -0.8), (0.45, 0.3, -0.8), (0.45, 0.3, -0.5), (0.45, 0.35, -1.0),
         (0.6, 0.5, -0.8))
TURN_SECONDS = 3.0
PLAN_GOAL = (-4.0, 3.0)  # m: the from-rest closed-loop test's goal (radius 1 m)
PLAN_THROTTLES = (0.3, 0.45, 0.6, 0.9)
PLAN_STEERS = (-1.0, -0.8)


def flat_simulator(sensors: bool = True) -> Simulator:
    """Return the simulator on a flat 120 m world, at rest at the origin heading +x."""
    return Simulator(SimConfig(), World.flat(WorldConfig(size=120.0)), (0.0, 0.0, 0.0),
                     sensors=sensors)


def plant_state(sim: Simulator) -> torch.Tensor:
    """Return the (16,) network state of the simulator's true vehicle."""
    s = sim.snapshot()
    t = [torch.tensor(np.asarray(v, dtype=np.float64), dtype=torch.float32)
         for v in (s.position, quaternion(*s.euler), s.linear, s.angular)]
    return odometry_to_state(*t, torch.tensor(float(s.delta)))


class Observations:
    """The network's image and local maps from the simulator's camera and lidar messages.

    The maps come from map_node's mapping core on the lidar sweeps, registered with the true
    poses (the ``odometry`` registration of ``piaug extract``, as the training data's).
    """

    def __init__(self, sim: Simulator) -> None:
        config = load_config(paths.params_file('map_node.yaml'), 'map_node', MapNodeConfig)
        self.sim, self.image, self.maps = sim, IMAGE, MAPS
        self.rgb = None  # the last camera image (H, W, 3) uint8, for colouring a sweep
        self.lidar = LidarMaps(config, 'odometry', self.poses)

    def poses(self, stamps_ns: np.ndarray) -> np.ndarray:
        """Return the true vehicle pose matrices, (N, 4, 4), at the given stamps (ns)."""
        position, rotation = self.sim.track.interpolate(stamps_ns)
        out = np.tile(np.eye(4), (len(stamps_ns), 1, 1))
        out[:, :3, :3], out[:, :3, 3] = rotation, position
        return out

    def add(self, messages) -> None:
        """Take the camera images and lidar sweeps among one step's messages."""
        for m in messages:
            if isinstance(m.data, CameraImage):
                self.rgb = m.data.image
                self.image = image_to_tensor(self.rgb, 'rgb8')
            elif isinstance(m.data, LidarScan):
                p = m.data.points
                xyz = np.stack([p['x'], p['y'], p['z']], axis=1).astype(np.float64)
                frame = self.lidar.sweep(m.stamp_ns, xyz, p['time'].astype(np.float64),
                                         self.rgb)
                if frame is not None:
                    self.maps = torch.cat([torch.from_numpy(frame.rgb).float() / 255.0,
                                           torch.from_numpy(frame.heights).float()])

    def hold(self, throttle: float, steer: float, steps: int) -> None:
        """Drive ``steps`` model steps of (throttle, steer), observing."""
        for _ in range(2 * steps):
            self.add(self.sim.step(throttle, steer).messages)


def _yaw(state: torch.Tensor) -> float:
    return float(network_to_kbm(state.reshape(1, 16))[0][0, 2])


def _wrapped(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _predict(model, observed, state: torch.Tensor, throttle: float, steer: float,
             steps: int) -> torch.Tensor:
    """Roll ``model`` out from ``state`` with the (image, maps) ``observed`` there."""
    actions = torch.tensor([[throttle, steer]] * steps, dtype=torch.float32)[None]
    image, maps = observed
    with torch.inference_mode():
        context = model.encode(state[None], image[None], maps[None])
        return model.rollout(context, state[None], actions)[0]


def speed_rows(models: Sequence) -> List[Dict]:
    """Return one row per throttle: true and predicted speeds at ``SPEED_TIMES``."""
    steps = int(round(max(SPEED_TIMES) / DT))
    at = [int(round(t / DT)) - 1 for t in SPEED_TIMES]
    rows = []
    for throttle in SPEED_THROTTLES:
        seen = Observations(flat_simulator())
        seen.hold(0.0, 0.0, 3)  # 0.3 s at rest: a first image and map
        start, observed = plant_state(seen.sim), (seen.image, seen.maps)
        truth = []
        for _ in range(steps):
            seen.hold(throttle, 0.0, 1)
            s = plant_state(seen.sim)
            truth.append(math.hypot(float(s[9]), float(s[10])))
        row = {'throttle': throttle, 'truth': [truth[i] for i in at]}
        for m in models:
            v = _predict(m, observed, start, throttle, 0.0, steps)[:, 9].tolist()
            row[m.model_name] = [v[i] for i in at]
        rows.append(row)
    return rows


def turn_rows(models: Sequence) -> List[Dict]:
    """Return one row per ``TURNS`` entry: true and predicted heading changes (rad)."""
    steps = int(round(TURN_SECONDS / DT))
    rows = []
    for lead, throttle, steer in TURNS:
        seen = Observations(flat_simulator())
        seen.hold(lead, 0.0, 20)
        seen.hold(throttle, steer, 2)  # the wheels on their way to the steering angle
        start, observed = plant_state(seen.sim), (seen.image, seen.maps)
        yaw0 = _yaw(start)
        seen.hold(throttle, steer, steps)
        row = {'start_throttle': lead, 'throttle': throttle, 'steer': steer,
               'start_speed': math.hypot(float(start[9]), float(start[10])),
               'truth': _wrapped(_yaw(plant_state(seen.sim)) - yaw0)}
        for m in models:
            row[m.model_name] = _wrapped(_yaw(_predict(m, observed, start, throttle, steer,
                                                       steps)[-1]) - yaw0)
        rows.append(row)
    return rows


def plan_rows(models: Sequence) -> List[Dict]:
    """Return one row per constant plan: the default critics' cost of it, truth and models."""
    steps = cc.MPPIConfig().horizon
    costs = cc.CostConfig()
    scene = critics.Scene(torch.tensor([PLAN_GOAL]), torch.tensor([1.0]), None)
    seen = Observations(flat_simulator())
    seen.hold(0.0, 0.0, 3)  # as speed_rows: a first image and map
    start, observed = plant_state(seen.sim), (seen.image, seen.maps)

    def cost(states: torch.Tensor, actions: torch.Tensor) -> float:
        rollout = critics.Rollout(states[None], actions[None], torch.zeros(2))
        return float(critics.evaluate(rollout, scene, costs)[0])
    rows = []
    for steer in PLAN_STEERS:
        for throttle in PLAN_THROTTLES:
            actions = torch.tensor([[throttle, steer]] * steps, dtype=torch.float32)
            vehicle = Observations(flat_simulator(sensors=False))
            vehicle.hold(0.0, 0.0, 3)
            truth = []
            for _ in range(steps):
                vehicle.hold(throttle, steer, 1)
                truth.append(plant_state(vehicle.sim))
            row = {'throttle': throttle, 'steer': steer,
                   'truth': cost(torch.stack(truth), actions)}
            for m in models:
                row[m.model_name] = cost(_predict(m, observed, start, throttle, steer, steps),
                                         actions)
            rows.append(row)
    return rows


def report(speeds: List[Dict], turns: List[Dict], plans: List[Dict], names: Sequence[str],
           command: str) -> str:
    """Return the Markdown of both tables."""
    times = ', '.join(f'{t:g}' for t in SPEED_TIMES)
    lines = ['# Constant commands on flat ground: models against the simulated vehicle', '',
             'SIMULATED (piaug_nav simulator). Produced by (repository root):', '',
             '```bash', command, '```', '',
             f'## Speed (m/s) at {times} s from rest, steer 0', '',
             '| throttle | truth | ' + ' | '.join(names) + ' |',
             '|---|---|' + '---|' * len(names)]
    for r in speeds:
        cells = [' '.join(f'{v:.2f}' for v in r[k]) for k in ['truth', *names]]
        lines.append(f"| {r['throttle']:.1f} | " + ' | '.join(cells) + ' |')
    lines += ['', f'## Heading change (rad) over {TURN_SECONDS:g} s, and predicted / true', '',
              '| start throttle (2 s) | throttle | steer | start speed (m/s) | truth | '
              + ' | '.join(names) + ' |', '|---|---|---|---|---|' + '---|' * len(names)]
    for r in turns:
        cells = [f"{r[k]:+.2f} ({r[k] / r['truth']:.2f})" for k in names]
        lines.append(f"| {r['start_throttle']:.2f} | {r['throttle']:.2f} | {r['steer']:+.1f} "
                     f"| {r['start_speed']:.2f} | {r['truth']:+.2f} | " + ' | '.join(cells)
                     + ' |')
    gx, gy = PLAN_GOAL
    lines += ['', f'## Cost of constant plans from rest, goal ({gx:g}, {gy:g}) radius 1 m '
              f'({cc.MPPIConfig().horizon} steps, default critics; lower is better)', '',
              '| throttle | steer | truth | ' + ' | '.join(names) + ' |',
              '|---|---|---|' + '---|' * len(names)]
    for r in plans:
        lines.append(f"| {r['throttle']:.2f} | {r['steer']:+.1f} | "
                     + ' | '.join(f'{r[k]:.1f}' for k in ['truth', *names]) + ' |')
    return '\n'.join(lines) + '\n'


def main(argv=None) -> int:
    """Entry point: ``python -m piaug_nav.tools.experiments.open_loop``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--models', type=argtypes.path, nargs='+', required=True)
    parser.add_argument('--out', type=argtypes.path, required=True)
    args = parser.parse_args(argv)
    torch.manual_seed(0)
    try:
        models = load_models(args.models)
    except UserError as exc:  # one line, exit 2
        print(f'error: {exc}', file=sys.stderr)
        return 2
    names = [m.model_name for m in models]
    speeds, turns, plans = speed_rows(models), turn_rows(models), plan_rows(models)
    command = ('python -m piaug_nav.tools.experiments.open_loop --models '
               + ' '.join(relative(p) for p in args.models) + f' --out {relative(args.out)}')
    args.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out / 'open_loop.json', json.dumps(
        {'command': command, 'speed': speeds, 'turning': turns, 'plans': plans}, indent=1))
    text = report(speeds, turns, plans, names, command)
    write_text_atomic(args.out / 'open_loop.md', text)
    print(text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
