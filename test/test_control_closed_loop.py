"""The controller reaches a sequence of waypoints with the KBM as both model and plant."""

from helpers.toy_model import state_at
import numpy as np
import pytest
import torch

from piaug_nav.core import paths
from piaug_nav.core.control import config as cc
from piaug_nav.core.control.controller import Controller, ControllerConfig, Inputs, Status
from piaug_nav.core.control.mission import Mission
from piaug_nav.core.dynamics.modelfile import load_model
from piaug_nav.core.waypoints import Waypoints


@pytest.fixture(scope='module')
def kbm():
    return load_model(paths.models_dir() / 'kbm_lab.pt')


def run_mission(model, points, steps=400, costs=cc.CostConfig(), **mppi):
    cfg = ControllerConfig(require_costmap=False, require_steering=False, costs=costs,
                           mppi=cc.MPPIConfig(**{'num_samples': 256, 'horizon': 30, **mppi}))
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
    plain, trace = run_mission(kbm, [goal], steps=150, horizon=50)
    assert trace[-1][0].status is Status.OK  # not reached: the local minimum
    costs = cc.CostConfig(waypoints=cc.WaypointCost(turning_radius=5.5))
    controller, trace = run_mission(kbm, [goal], steps=300, costs=costs, horizon=50,
                                    primitives=True)
    assert trace[-1][0].status is Status.DONE, len(trace)
    path = torch.stack([xy for _, xy in trace]).numpy()
    assert np.linalg.norm(path - np.array(goal), axis=1).min() <= 3.0
