"""The reach margin: plans may count a waypoint reached inside a fraction of its radius."""

import dataclasses

from helpers.toy_model import state_at, ToyModel
import numpy as np
import pytest
import torch

from piaug_nav.core.config import build
from piaug_nav.core.control import config as cc, critics
from piaug_nav.core.control.controller import Controller, ControllerConfig, Inputs, Status
from piaug_nav.core.control.mission import Mission
from piaug_nav.core.errors import ConfigError
from piaug_nav.core.waypoints import Waypoints


def _scene_radius(reach_fraction=None):
    """Return the goal radius the controller's plans aim at for a 3 m goal."""
    costs = cc.CostConfig()
    if reach_fraction is not None:
        costs = dataclasses.replace(costs, waypoints=dataclasses.replace(
            costs.waypoints, reach_fraction=reach_fraction))
    controller = Controller(ToyModel(), ControllerConfig(
        require_costmap=False, require_steering=False, costs=costs,
        mppi=cc.MPPIConfig(num_samples=32, horizon=10)))
    mission = Mission(Waypoints(np.array([[12.0, 4.0, 0.0]]), np.zeros(1), np.full(1, 3.0)))
    controller.set_mission(mission)
    seen = []
    command = controller.mppi.command
    controller.mppi.command = lambda obs, scene: seen.append(scene) or command(obs, scene)
    d = controller.step(0.0, Inputs(state=state_at(0.0, 0.0, 0.0, 2.0), state_time=0.0))
    assert d.status is Status.OK, d.reason
    assert mission.radius.tolist() == [3.0], 'the mission keeps the whole radius'
    return seen[0].radius.tolist()


def test_plans_aim_inside_reach_fraction_of_the_goal_radius_and_the_mission_keeps_it():
    assert _scene_radius() == [3.0]  # default 1: the whole radius
    assert _scene_radius(0.5) == [1.5]  # params/figure8_margin.yaml
    assert _scene_radius(0.25) == [0.75]


def test_a_plan_grazing_the_circle_is_not_a_reached_goal_with_the_margin():
    # one step at (0, 0.9): inside the 1 m circle about (0, 0), outside its 0.5 m core
    states = torch.zeros(1, 1, 16)
    states[0, 0, 1], states[0, 0, 3] = 0.9, 1.0
    rollout = critics.Rollout(states, torch.zeros(1, 1, 2), torch.zeros(2))
    cfg = cc.WaypointCost(lookahead=1, running_weight=0.0, turning_radius=0.0)
    goal = torch.tensor([[0.0, 0.0]])
    for radius, cost in ((1.0, 0.0), (0.5, 0.9)):  # reached: nothing to go; else 0.9 m
        scene = critics.Scene(goal, torch.tensor([radius]), None)
        assert float(critics.waypoint_cost(rollout, scene, cfg)[0]) == pytest.approx(cost)


@pytest.mark.parametrize('value', [0.0, -0.5, 1.5])
def test_a_reach_fraction_outside_0_1_is_refused_in_one_line(value):
    with pytest.raises(ConfigError, match='reach_fraction must be in') as info:
        build(cc.CostConfig, {'waypoints.reach_fraction': value})
    assert '\n' not in str(info.value)
