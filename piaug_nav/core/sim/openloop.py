"""Open-loop manoeuvres on inclined planes, for the KBM check (``sim.kbm_check``).

A human (or the ``low``/``balanced`` driver) holds its speed on a slope with the throttle, so
closed-loop data hide how the vehicle answers the throttle on a slope. MPPI's sampled action
sequences do not compensate the slope, so the model must predict that too. Each run: on a
plane inclined by ``slope`` rad along x, drive up or down it, reach ``speed`` with a speed
controller (8 s), then apply 5 s of Ornstein-Uhlenbeck throttle (around the throttle that
held the speed) and steer; the 5 s are one window for the KBM.
"""

import dataclasses
from typing import Dict, List

import numpy as np

LEAD_IN = 8.0  # s of speed control before the open-loop window (settles the speed)


def plane(slope: float, size: float = 300.0):
    """Return a world that rises by tan(slope) per metre along +x (one surface: dirt)."""
    from piaug_nav.core.sim.config import WorldConfig
    from piaug_nav.core.sim.world import World
    flat = World.flat(WorldConfig(size=size))
    n = flat.heights.shape[0]
    x = flat.origin[0] + np.arange(n) * flat.config.resolution
    heights = np.broadcast_to(np.tan(slope) * x, (n, n)).astype(np.float32)
    grad = np.zeros_like(flat.grad)
    grad[0] = np.tan(slope)
    return dataclasses.replace(flat, heights=np.ascontiguousarray(heights), grad=grad)


def run(world, uphill: bool, speed: float, rng: np.random.Generator) -> Dict[str, np.ndarray]:
    """Drive one lead-in plus open-loop window; return the ground truth."""
    from piaug_nav.core.sim.config import SimConfig
    from piaug_nav.core.sim.driver import OrnsteinUhlenbeck
    from piaug_nav.core.sim.simulator import Simulator
    config = SimConfig()
    start = (-100.0, 0.0, 0.0) if uphill else (100.0, 0.0, np.pi)
    sim = Simulator(config, world, start=start, sensors=False)
    dt = 1.0 / config.control_rate_hz
    throttle, integral = 0.3, 0.0
    for _ in range(int(round(LEAD_IN / dt))):
        error = speed - sim.snapshot().linear[0]
        integral += error * dt
        throttle = float(np.clip(0.3 + 0.2 * error + 0.1 * integral, 0.0, 1.0))
        sim.step(throttle, 0.0, float(np.clip(-0.3 * error - 0.1, 0.0, 1.0)))
    gas = OrnsteinUhlenbeck(0.15, 1.0, rng)
    wheel = OrnsteinUhlenbeck(0.1, 1.0, rng)
    for _ in range(int(round(5.2 / dt))):
        sim.step(float(np.clip(throttle + gas.sample(dt), 0.0, 1.0)),
                 float(np.clip(wheel.sample(dt), -1.0, 1.0)))
    return sim.truth()


def manoeuvres(slopes=(0.0, 0.1, 0.2), speeds=(2.0, 6.0), runs: int = 12,
               seed: int = 0) -> List[dict]:
    """Return [{slope, uphill, speed, truth}] for every condition and run."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 31]))
    out = []
    for slope in slopes:
        world = plane(slope)
        for uphill in ((True,) if slope == 0 else (True, False)):
            for speed in speeds:
                for _ in range(runs):
                    out.append({'slope': slope, 'uphill': uphill, 'speed': speed,
                                'truth': run(world, uphill, speed, rng)})
    return out
