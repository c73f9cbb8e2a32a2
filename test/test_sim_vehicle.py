"""Physics of the truth vehicle model (piaug_nav.core.sim.vehicle): plain expectations of a car."""

import dataclasses
import math

import numpy as np
import pytest

from piaug_nav.core.sim.config import SimConfig, VehicleParams, WorldConfig
from piaug_nav.core.sim.simulator import Simulator
from piaug_nav.core.sim.vehicle import (DELTA, flat_contact, G, PEDAL, R, STATE_SIZE, TruthModel,
                                        VX, VY)
from piaug_nav.core.sim.world import World

DT = 0.01


def _state(vx=0.0, vy=0.0, r=0.0, delta=0.0, pedal=0.0):
    s = [0.0] * STATE_SIZE
    s[VX], s[VY], s[R], s[DELTA], s[PEDAL] = vx, vy, r, delta, pedal
    return s


def _run(model, s, seconds, throttle=0.0, delta_target=0.0, contact=None, brake=0.0):
    contact = contact or flat_contact()
    out = [s]
    for _ in range(int(round(seconds / DT))):
        s = model.step(s, throttle, delta_target, contact, DT, brake)
        out.append(s)
    return np.array(out)


def _kinetic(p, traj):
    return 0.5 * p.mass * (traj[:, VX] ** 2 + traj[:, VY] ** 2) \
        + 0.5 * p.yaw_inertia * traj[:, R] ** 2


def test_coasting_decelerates_monotonically_to_rest():
    traj = _run(TruthModel(), _state(vx=8.0), 30.0)
    speed = traj[:, VX]
    assert np.all(np.diff(speed) <= 1e-12)
    assert speed[-1] < 0.2 and speed[len(speed) // 10] < 8.0 - 1.0


def test_uphill_is_slower_than_flat_is_slower_than_downhill():
    model, s = TruthModel(), _state(vx=5.0, pedal=0.5)
    end = {name: _run(model, s, 5.0, 0.5, contact=flat_contact(pitch_up=pitch))[-1, VX]
           for name, pitch in (('up', 0.15), ('flat', 0.0), ('down', -0.15))}
    assert end['up'] < end['flat'] - 1.0
    assert end['down'] > end['flat'] + 1.0


def _steady_turn(model, speed, delta, mu=0.7, seconds=12.0):
    """Hold a wheel angle and a speed (PI on the throttle); return (lat. accel, yaw rate)."""
    s, contact, integral = _state(vx=speed, delta=delta, pedal=0.3), flat_contact(mu=mu), 0.0
    rates = []
    for k in range(int(seconds / DT)):
        error = speed - s[VX]
        integral += error * DT
        throttle = min(max(0.3 + 0.3 * error + 0.3 * integral, 0.0), 1.0)
        s = model.step(s, throttle, delta, contact, DT)
        if k * DT > seconds - 2.0:
            rates.append(s[R])
    r = float(np.mean(rates))
    return s[VX] * r, r


def test_understeer_gradient_is_positive():
    """Steady turns at one wheel angle: the path widens with lateral acceleration (K_us > 0)."""
    model, delta = TruthModel(), 0.08
    wb = model.params.wheelbase
    excess = []  # delta - L * curvature, the steer needed beyond the kinematic (KBM) angle
    accels = []
    for speed in (2.0, 5.0, 8.0):
        ay, r = _steady_turn(model, speed, delta)
        accels.append(ay)
        excess.append(delta - wb * r / speed)
    gradient = np.polyfit(accels, excess, 1)[0]  # rad per m/s^2
    assert abs(excess[0]) < 0.01  # at walking pace the KBM's geometry holds
    assert gradient > 0.002 and excess[2] > excess[1] > excess[0]


def test_lower_friction_lowers_the_cornering_limit():
    model = TruthModel()
    limit = {mu: abs(_steady_turn(model, 9.0, 0.35, mu=mu)[0]) for mu in (0.35, 0.7)}
    assert limit[0.35] < 0.8 * limit[0.7]
    for mu, ay in limit.items():
        assert ay <= 1.02 * mu * G  # no more grip than the friction coefficient gives


def test_no_energy_from_nothing_on_flat_ground_without_throttle():
    model = TruthModel()
    s = _state(vx=6.0, vy=0.8, r=0.4, delta=0.1)
    rng = np.random.default_rng(0)
    contact = flat_contact()
    traj = [s]
    for k in range(1500):
        target = 0.5 * math.sin(0.7 * k * DT) + 0.1 * rng.standard_normal()
        s = model.step(s, 0.0, target, contact, DT)
        traj.append(s)
    energy = _kinetic(model.params, np.array(traj))
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])
    assert energy[-1] < 0.5 * energy[0]


def test_a_slide_does_not_create_energy_either():
    """A hard, near-limit turn on mud: the tyres slide, kinetic energy still only falls."""
    model = TruthModel()
    traj = _run(model, _state(vx=10.0, delta=0.0), 6.0, 0.0, 0.5, flat_contact(mu=0.35))
    energy = _kinetic(model.params, traj)
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])
    assert np.max(np.abs(traj[:, VY])) > 0.3  # it did slide


@pytest.fixture(scope='module')
def small_sim_config():
    return SimConfig(world=WorldConfig(size=60.0), seed=3)


def test_throttle_acts_after_the_delay_and_steering_is_rate_limited(small_sim_config):
    world = World.flat(small_sim_config.world)
    sim = Simulator(small_sim_config, world, sensors=False)
    for _ in range(20):  # 1 s
        sim.step(1.0, 1.0)
    truth = sim.truth()
    t, applied, vx = truth['t'], truth['throttle_applied'], truth['vx']
    delay = small_sim_config.vehicle.throttle_delay
    assert np.all(applied[t < delay - 1e-9] == 0.0) and np.all(applied[t > delay + 0.011] == 1)
    assert np.all(np.abs(vx[t <= delay]) < 1e-6) and vx[-1] > 0.1
    rate = np.abs(np.diff(truth['delta'])) / np.diff(t)
    assert rate.max() <= small_sim_config.vehicle.steer_rate + 1e-6
    assert truth['delta'][-1] == pytest.approx(-0.4, abs=0.02)  # steer +1 turns right


def test_parameters_are_validated():
    with pytest.raises(ValueError):
        VehicleParams(cg_to_rear=3.0)
    with pytest.raises(ValueError):
        dataclasses.replace(SimConfig(), integration_dt=0.05)
