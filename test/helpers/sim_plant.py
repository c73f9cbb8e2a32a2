"""The simulator's truth vehicle as the plant of an in-process closed loop.

The controller sees the true state (odometry without noise) at 10 Hz; the simulator holds each
command for two of its 20 Hz control periods. The vehicle is the simulator's (CVT dead band,
throttle delay, tyres), not the controller's model: a model that thinks a small throttle
moves the vehicle stands still here, as in the figure-8. With ``observed``, a network model
sees what it sees in the figure-8 and in its training data: the simulator's camera image and
local maps built from its lidar sweeps by map_node's mapping core, registered with the true
poses (the ``odometry`` registration of ``piaug extract``); otherwise blank ones.
"""

import math

import numpy as np
import torch

from piaug_nav.core import paths
from piaug_nav.core.control.controller import Controller, ControllerConfig, Inputs, Status
from piaug_nav.core.control.mission import Mission
from piaug_nav.core.dynamics.state import odometry_to_state
from piaug_nav.core.sim.config import SimConfig, WorldConfig
from piaug_nav.core.sim.kinematics import quaternion
from piaug_nav.core.sim.simulator import Simulator
from piaug_nav.core.sim.world import World
from piaug_nav.core.waypoints import Waypoints

IMAGE, MAPS = torch.zeros(3, 128, 128), torch.zeros(7, 64, 64)


def plant_state(sim: Simulator) -> torch.Tensor:
    """Return the (16,) network state of the simulator's true vehicle."""
    s = sim.snapshot()
    t = [torch.tensor(np.asarray(v, dtype=np.float64), dtype=torch.float32)
         for v in (s.position, quaternion(*s.euler), s.linear, s.angular)]
    return odometry_to_state(*t, torch.tensor(float(s.delta)))


class Observations:
    """The network's image and local maps from the simulator's camera and lidar messages."""

    def __init__(self, sim: Simulator) -> None:
        from piaug_nav.core.config import load_config
        from piaug_nav.core.data.maps import LidarMaps
        from piaug_nav.core.mapping.pipeline import MapNodeConfig
        config = load_config(paths.params_file('map_node.yaml'), 'map_node',
                             MapNodeConfig)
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
        from piaug_nav.core.dynamics.observations import image_to_tensor
        from piaug_nav.core.sim.messages import CameraImage, LidarScan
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


def drive(model, goals, radius: float, seconds: float, cfg: ControllerConfig,
          observed: bool = False):
    """Drive from rest at the origin (heading +x) for ``seconds`` or until DONE.

    Image and local maps (for a model that uses them) are blank unless ``observed``.
    :return: (controller, decisions, true xy (N, 2), true speed (N,)), one entry per 0.1 s
    control step.
    """
    sim = Simulator(SimConfig(), World.flat(WorldConfig(size=120.0)), (0.0, 0.0, 0.0),
                    sensors=observed)
    seen = Observations(sim) if observed else None
    controller = Controller(model, cfg)
    wps = Waypoints(np.array([[x, y, 0.0] for x, y in goals]), np.zeros(len(goals)),
                    np.full(len(goals), radius))
    controller.set_mission(Mission(wps))
    decisions, xy, speed = [], [], []
    for i in range(int(round(seconds / 0.1))):
        state = plant_state(sim)
        now = 0.1 * i
        image, maps = (seen.image, seen.maps) if seen else (IMAGE, MAPS)
        d = controller.step(now, Inputs(state=state, state_time=now, image=image,
                                        image_time=now, maps=maps, maps_time=now))
        decisions.append(d)
        xy.append(state[:2].numpy().copy())
        speed.append(math.hypot(float(state[9]), float(state[10])))
        if d.status is Status.DONE:
            break
        for _ in range(2):
            result = sim.step(d.throttle, d.steer)
            if seen:
                seen.add(result.messages)
    return controller, decisions, np.array(xy), np.array(speed)
