"""The simulator's truth vehicle (no sensors) as the plant of an in-process closed loop.

The controller sees the true state (odometry without noise) at 10 Hz; the simulator holds each
command for two of its 20 Hz control periods. The vehicle is the simulator's (CVT dead band,
throttle delay, tyres), not the controller's model: a model that thinks a small throttle
moves the vehicle stands still here, as in the figure-8.
"""

import math

import numpy as np
import torch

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


def drive(model, goals, radius: float, seconds: float, cfg: ControllerConfig):
    """Drive from rest at the origin (heading +x) for ``seconds`` or until DONE.

    Image and local maps (for a model that uses them) are blank. :return: (decisions,
    true xy (N, 2), true speed (N,)), one entry per 0.1 s control step.
    """
    sim = Simulator(SimConfig(), World.flat(WorldConfig(size=120.0)), (0.0, 0.0, 0.0),
                    sensors=False)
    controller = Controller(model, cfg)
    wps = Waypoints(np.array([[x, y, 0.0] for x, y in goals]), np.zeros(len(goals)),
                    np.full(len(goals), radius))
    controller.set_mission(Mission(wps))
    decisions, xy, speed = [], [], []
    for i in range(int(round(seconds / 0.1))):
        state = plant_state(sim)
        now = 0.1 * i
        d = controller.step(now, Inputs(state=state, state_time=now, image=IMAGE,
                                        image_time=now, maps=MAPS, maps_time=now))
        decisions.append(d)
        xy.append(state[:2].numpy().copy())
        speed.append(math.hypot(float(state[9]), float(state[10])))
        if d.status is Status.DONE:
            break
        for _ in range(2):
            sim.step(d.throttle, d.steer)
    return controller, decisions, np.array(xy), np.array(speed)
