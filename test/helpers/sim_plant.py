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

from piaug_nav.core.control.controller import Controller, ControllerConfig, Inputs, Status
from piaug_nav.core.control.mission import Mission
from piaug_nav.core.waypoints import Waypoints
from piaug_nav.tools.experiments.open_loop import (flat_simulator, IMAGE, MAPS, Observations,
                                                   plant_state)

__all__ = ['drive', 'IMAGE', 'MAPS', 'Observations', 'plant_state', 'flat_simulator']


def drive(model, goals, radius: float, seconds: float, cfg: ControllerConfig,
          observed: bool = False):
    """Drive from rest at the origin (heading +x) for ``seconds`` or until DONE.

    Image and local maps (for a model that uses them) are blank unless ``observed``.
    :return: (controller, decisions, true xy (N, 2), true speed (N,)), one entry per 0.1 s
    control step.
    """
    sim = flat_simulator(sensors=observed)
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
