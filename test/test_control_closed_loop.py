"""The controller reaches a sequence of waypoints with the KBM as both model and plant."""

import math

from helpers.toy_model import state_at
import numpy as np
import pytest
import torch

from piaug_nav.core import paths
from piaug_nav.core.control import config as cc
from piaug_nav.core.control.controller import (Controller, ControllerConfig, Inputs,
                                               over_limit, Status)
from piaug_nav.core.control.mission import Mission
from piaug_nav.core.dynamics.modelfile import load_model
from piaug_nav.core.waypoints import Waypoints


@pytest.fixture(scope='module')
def kbm():
    return load_model(paths.models_dir() / 'kbm_lab.pt')


def run_mission(model, points, steps=400, costs=cc.CostConfig(), stall=cc.StallConfig(),
                **mppi):
    cfg = ControllerConfig(require_costmap=False, require_steering=False, costs=costs,
                           mppi=cc.MPPIConfig(**{'num_samples': 256, 'horizon': 30, **mppi}),
                           stall=stall)
    controller = Controller(model, cfg)
    wps = Waypoints(np.array([[x, y, 0.0] for x, y in points]), np.zeros(len(points)),
                    np.full(len(points), 3.0))
    controller.set_mission(Mission(wps))
    state, trace = state_at(0.0, 0.0, 0.0), []
    context = torch.zeros(1, 1)
    for i in range(steps):
        decision = controller.step(0.1 * i, Inputs(state=state, state_time=0.1 * i))
        trace.append((decision, state[:2].clone()))
        if decision.status is Status.DONE:
            break
        assert decision.status is Status.OK, decision.reason
        action = torch.tensor([[[decision.throttle, decision.steer]]])
        state = model.rollout(context, state[None], action)[0, 0]  # the plant: one KBM step
    return controller, trace


def test_reaches_every_waypoint_of_a_course(kbm):
    points = [(12.0, 0.0), (22.0, 6.0), (30.0, 14.0), (24.0, 24.0)]
    controller, trace = run_mission(kbm, points)
    assert trace[-1][0].status is Status.DONE
    path = torch.stack([xy for _, xy in trace]).numpy()
    for p in points:  # every goal circle was entered
        assert np.linalg.norm(path - np.array(p), axis=1).min() < 3.0
    commands = np.array([(d.throttle, d.steer) for d, _ in trace])
    assert commands[:, 0].min() >= 0 and commands[:, 0].max() <= 1
    assert np.abs(commands[:, 1]).max() <= 1 and np.isfinite(commands).all()


def test_done_means_throttle_zero(kbm):
    controller, trace = run_mission(kbm, [(6.0, 0.0)])
    last = trace[-1][0]
    assert last.status is Status.DONE and last.publish and last.throttle == 0.0


@pytest.mark.parametrize('goal', [(0.0, 6.0), (-6.0, 2.0)])
def test_turns_back_for_a_goal_beside_or_behind_it(kbm, goal):
    """A goal inside the turning circle or behind needs a loop that first leads away.

    With the straight distance as cost-to-go no plan beats standing still (the seeded run
    below does not reach it). The forward-path length of ``turning_radius`` makes the loop
    cheaper, and the constant-turn primitives put it among the samples.
    """
    straight = cc.CostConfig(waypoints=cc.WaypointCost(turning_radius=0.0))
    plain, trace = run_mission(kbm, [goal], steps=150, costs=straight, horizon=50,
                               primitives=False, stall=cc.StallConfig(enabled=False))
    assert trace[-1][0].status is Status.OK  # not reached: the local minimum
    costs = cc.CostConfig(waypoints=cc.WaypointCost(turning_radius=5.5))
    controller, trace = run_mission(kbm, [goal], steps=300, costs=costs, horizon=50,
                                    primitives=True)
    assert trace[-1][0].status is Status.DONE, len(trace)
    path = torch.stack([xy for _, xy in trace]).numpy()
    assert np.linalg.norm(path - np.array(goal), axis=1).min() <= 3.0


def stuck_controller(**stall):
    """Return a controller whose vehicle never moves (the plant ignores every command).

    Its model (v = 5 throttle) and a 1 m/s target ask for a throttle near 0.2.
    """
    from helpers.toy_model import ToyModel
    cfg = ControllerConfig(require_costmap=False, require_steering=False,
                           costs=cc.CostConfig(speed=cc.SpeedCost(target=1.0, limit=1.5)),
                           mppi=cc.MPPIConfig(num_samples=64, horizon=10),
                           stall=cc.StallConfig(**stall))
    controller = Controller(ToyModel(), cfg)
    wps = Waypoints(np.array([[10.0, 0.0, 0.0]]), np.zeros(1), np.full(1, 2.0))
    controller.set_mission(Mission(wps))
    return controller


def test_stall_watchdog_reports_and_raises_the_throttle_floor():
    controller, state = stuck_controller(time=2.95), state_at(0.0, 0.0, 0.0)
    decisions = [controller.step(0.1 * i, Inputs(state=state, state_time=0.1 * i))
                 for i in range(100)]
    stalled = [i for i, d in enumerate(decisions) if d.reason.startswith('stalled')]
    assert all(d.status is Status.OK for d in decisions)
    # the first tick starts the clock at 0 s; more than 2.95 s: tick 30, then every 3 s
    assert stalled == [30, 60, 90] and controller.stalls == 3
    floor = max(d.throttle for d in decisions[:30]) + 0.1  # above what did not move it
    assert f'throttle floor {floor:.2f}' in decisions[30].reason
    assert min(d.throttle for d in decisions[31:60]) >= floor - 1e-6
    assert controller.mppi.throttle_floor == pytest.approx(  # and again, from the new one
        max(d.throttle for d in decisions[60:90]) + 0.1)


def test_stall_floor_is_released_after_hold_and_not_armed_while_stopped():
    controller, state = stuck_controller(time=2.95, hold=1.0), state_at(0.0, 0.0, 0.0)
    for i in range(31):
        controller.step(0.1 * i, Inputs(state=state, state_time=0.1 * i))
    assert controller.stalls == 1 and controller.mppi.throttle_floor > 0
    for i in range(31, 42):  # 1 s later the floor is gone
        controller.step(0.1 * i, Inputs(state=state, state_time=0.1 * i))
    assert controller.mppi.throttle_floor == 0.0
    stale = Inputs(state=state, state_time=0.0)  # odometry stale: stopped, not stalled
    for i in range(42, 100):
        assert controller.step(0.1 * i, stale).status is Status.STALE_INPUT
    assert controller.stalls == 1
    moving = state_at(0.0, 0.0, 0.0, v=1.0)
    for i in range(100, 150):
        assert not controller.step(0.1 * i, Inputs(state=moving, state_time=0.1 * i)).reason
    off = stuck_controller(enabled=False)
    for i in range(100):
        off.step(0.1 * i, Inputs(state=state, state_time=0.1 * i))
    assert off.stalls == 0 and off.mppi.throttle_floor == 0.0


def miss_controller(**miss):
    """Return a controller on two goals, (10, 0) and (30, 0) of radius 1, for scripted poses."""
    from helpers.toy_model import ToyModel
    cfg = ControllerConfig(require_costmap=False, require_steering=False,
                           mppi=cc.MPPIConfig(num_samples=32, horizon=5),
                           miss=cc.MissConfig(**miss))
    controller = Controller(ToyModel(), cfg)
    wps = Waypoints(np.array([[10.0, 0.0, 0.0], [30.0, 0.0, 0.0]]), np.zeros(2), np.ones(2))
    controller.set_mission(Mission(wps))
    scenes = []
    command = controller.mppi.command
    controller.mppi.command = lambda obs, scene: scenes.append(scene) or command(obs, scene)
    return controller, scenes


def drive_past(controller, scenes, xs, y):
    """Step through poses (x, y) for x in ``xs``; return (x, reason, speed limit) of each."""
    out = []
    for x in xs:
        t = 0.1 * len(scenes)
        d = controller.step(t, Inputs(state=state_at(float(x), y, 0.0, v=2.0), state_time=t))
        assert d.status is Status.OK, d.reason
        out.append((float(x), d.reason, scenes[-1].speed_limit))
    return out


def test_a_missed_goal_is_reported_and_with_a_factor_approached_again_slower():
    # the default reports the miss and changes nothing else
    controller, scenes = miss_controller()
    there = drive_past(controller, scenes, np.arange(0.0, 20.5, 0.5), 2.0)
    assert [x for x, reason, _ in there if reason] == [12.5]  # where, as below
    assert there[25][1] == ('missed goal: waypoint_index 0 (of 2) passed 2.00 m from its centre '
                            '(radius 1.00 m) (miss 1 of it, 1 in all)')
    assert {limit for _, _, limit in there} == {math.inf}
    controller, scenes = miss_controller(factor=0.6, min_speed=1.5)
    # along y = 2 past the goal (10, 0): closest 2 m at x = 10, a miss once the distance
    # is over 2 + margin 1, i.e. |x - 10| > 2.24: at x = 12.5; nothing more while receding
    there = drive_past(controller, scenes, np.arange(0.0, 20.5, 0.5), 2.0)
    missed = [(x, limit) for x, reason, limit in there if reason]
    assert [x for x, _ in missed] == [12.5]
    assert there[-1][2] == pytest.approx(3.0)  # speed limit 5 * 0.6 from the miss on
    assert all(limit == math.inf for x, _, limit in there if x < 12.5)
    assert there[25][1].startswith('missed goal: waypoint_index 0 (of 2) passed 2.00 m from its '
                                   'centre (radius 1.00 m); speed limit 3.00 m/s')
    # back the other way: a second approach, a second miss (x = 7.5), 3 * 0.6 = 1.8; a third
    # goes down to min_speed 1.5, not 1.08
    back = drive_past(controller, scenes, np.arange(20.0, -0.5, -0.5), 2.0)
    assert [x for x, reason, _ in back if reason] == [7.5]
    assert back[-1][2] == pytest.approx(1.8)
    third = drive_past(controller, scenes, np.arange(0.0, 20.5, 0.5), 2.0)
    assert third[-1][2] == pytest.approx(1.5) and controller.miss.misses == 3
    # the goal reached: the configured speeds again, for the next goal
    reached = drive_past(controller, scenes, [10.0, 12.0], 0.0)
    assert controller.mission.index == 1 and reached[-1][2] == math.inf
    # the default floor, 3 m/s, is reached at the first miss from the default limit 5
    controller, scenes = miss_controller(factor=0.6)
    drive_past(controller, scenes, np.arange(0.0, 20.5, 0.5), 2.0)
    back = drive_past(controller, scenes, np.arange(20.0, -0.5, -0.5), 2.0)
    assert controller.miss.misses == 2 and back[-1][2] == pytest.approx(3.0)


def test_no_miss_without_an_approach_or_beyond_near_or_when_off():
    controller, scenes = miss_controller()
    # starting 2 m from the goal and driving away (a goal behind): never approached
    away = drive_past(controller, scenes, np.arange(10.0, 25.0, 0.5), 2.0)
    assert not any(reason for _, reason, _ in away) and controller.miss.misses == 0
    controller, scenes = miss_controller(near=1.9)  # the closest approach, 2 m, is not near
    assert not any(r for _, r, _ in drive_past(controller, scenes, np.arange(0, 20.5, 0.5), 2.0))
    controller, scenes = miss_controller(enabled=False)
    passed = drive_past(controller, scenes, np.arange(0.0, 20.5, 0.5), 2.0)
    assert controller.miss.misses == 0 and {limit for _, _, limit in passed} == {math.inf}


# make models' PIAug at lambda_PI = 1 (not shipped): the model that circled this goal until
# the two-segment primitives and the CC cost-to-go, so the case that guards them.
CANDIDATE = 'docs/results/eval/defaults_2026-12-25/models/piaug.pt'


@pytest.mark.parametrize('path', ['models/kbm.pt', 'models/piaug.pt', CANDIDATE])
def test_from_rest_beside_a_goal_behind_it_reaches_it_within_15_s(path):
    """The simulator's truth vehicle (CVT dead band, throttle delay) as the plant, from rest.

    The goal lies behind and to the left, 5 m away, radius 1 m. The shipped model files (and
    the PIAug of ``make models`` at lambda_PI = 1, not shipped) with the default controller
    (turning-radius cost-to-go, constant and two-segment primitives, stall watchdog, the
    paper's 2048 samples); PIAug sees the simulator's camera image and the local maps that
    map_node's mapping core builds from its lidar, as in the figure-8 (``helpers.sim_plant``).
    Measured 2026-12-25 over MPPI seeds 0-7 (``tools/from_rest_seeds.py``): the shipped PIAug
    (lambda_PI = 0.5) arrives in 7.9-8.6 s, the lambda_PI = 1 candidate in 9.4-9.7 s, the PIAug
    shipped before in 11.2-12.0 s, the KBM in 7.7-7.9 s. Before the two-segment primitives and
    the CC cost-to-go the candidate circled the goal about 6 m from it in all 8 (never nearer
    than the 5 m it started at, 30 s; the goal lay inside its full-lock circle).
    """
    from helpers.sim_plant import drive
    model = load_model(paths.share_dir() / path)
    name = model.method
    cfg = ControllerConfig(require_costmap=False, require_steering=False)
    assert cfg.mppi.num_samples == 2048  # the default, as on the vehicle
    controller, decisions, xy, speed = drive(model, [(-4.0, 3.0)], 1.0, 15.0, cfg,
                                             observed=name != 'kbm')
    assert decisions[-1].status is Status.DONE, (
        f'not reached in 15 s: closest {np.linalg.norm(xy - (-4.0, 3.0), axis=1).min():.1f} m,'
        f' {controller.stalls} stall(s)')
    assert np.linalg.norm(xy[-1] - (-4.0, 3.0)) < 1.0
    assert all(d.status in (Status.OK, Status.DONE) for d in decisions)


def test_over_limit_is_the_timeout_up_to_float_rounding_either_way():
    limit = 0.5
    age = 0.1 * 6 - 0.1 * 1  # ticks 6 and 1 of a 10 Hz clock: 0.5000000000000001
    assert age > limit  # over it as floats, at it in nanoseconds
    assert not over_limit(age, limit) and not over_limit(limit, limit)
    assert over_limit(limit + 2e-6, limit)
    # a clock that jumped back makes the input stale by the size of the jump
    assert over_limit(-0.6, limit) and not over_limit(-0.4, limit)


def test_the_observed_plant_shows_the_network_a_camera_image_and_lidar_maps():
    """``helpers.sim_plant.Observations`` is not blank: the PIAug test above depends on it."""
    from helpers.sim_plant import flat_simulator, IMAGE, MAPS, Observations
    seen = Observations(flat_simulator())
    for _ in range(10):  # 0.5 s: five sweeps, five images
        seen.add(seen.sim.step(0.3, 0.0).messages)
    assert seen.image is not IMAGE and seen.maps is not MAPS
    assert seen.image.shape == IMAGE.shape and seen.maps.shape == MAPS.shape
    assert 0.05 < float(seen.image.mean()) < 0.95
    observed = seen.maps[:3].sum(0) > 0  # coloured cells of the RGB map
    assert 200 < int(observed.sum()) < 64 * 64
    heights = seen.maps[3:6][:, observed]  # min, max, mean of the flat ground: about 0
    assert float(heights.abs().max()) < 0.3
