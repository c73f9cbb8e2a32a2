"""NO_PLAN means throttle 0: each of the controller's three ways to have no usable plan."""

import math

from helpers.toy_model import state_at, ToyModel
import numpy as np
import pytest
import torch

from piaug_nav.core.control import config as cc
from piaug_nav.core.control.controller import Controller, ControllerConfig, Inputs, Status
from piaug_nav.core.control.critics import CostGrid
from piaug_nav.core.control.mission import Mission
from piaug_nav.core.control.mppi import Validation
from piaug_nav.core.waypoints import Waypoints


def _driving(model, **cfg):
    """Return a controller that has just sent an OK command with throttle > 0 (and steer)."""
    config = ControllerConfig(require_costmap=False, require_steering=False,
                              mppi=cc.MPPIConfig(num_samples=64, horizon=15), **cfg)
    controller = Controller(model, config)
    controller.set_mission(Mission(Waypoints(np.array([[12.0, 4.0, 0.0]]), np.zeros(1),
                                             np.full(1, 3.0))))
    ok = None
    for i in range(5):
        ok = controller.step(0.1 * i, Inputs(state=state_at(0.0, 0.0, 0.0, 2.0),
                                             state_time=0.1 * i))
        assert ok.status is Status.OK, ok.reason
    assert ok.throttle > 0.0 and ok.steer != 0.0, 'the set-up must be driving and steering'
    return controller, ok


def _assert_stopped(decision, ok, controller, reason):
    assert decision.status is Status.NO_PLAN and reason in decision.reason, decision.reason
    assert decision.publish and decision.throttle == 0.0, 'NO_PLAN publishes throttle 0'
    assert decision.steer == ok.steer and math.isfinite(decision.steer), 'steer is held'
    # MPPI is told: the next solve starts from a stopped vehicle, not from the old throttle
    assert float(controller.mppi.prev_action[0]) == 0.0
    assert (controller.mppi.nominal[:, 0] == 0.0).all()


def test_solve_failed_is_no_plan_with_throttle_0():
    model = ToyModel()
    controller, ok = _driving(model)

    def fails(context, state, actions):
        raise RuntimeError('the model broke at run time\nsecond line of the trace')

    model.rollout = fails
    d = controller.step(0.5, Inputs(state=state_at(0.0, 0.0, 0.0, 2.0), state_time=0.5))
    _assert_stopped(d, ok, controller, 'solve failed: the model broke at run time')
    assert '\n' not in d.reason and d.plan is None


@pytest.mark.parametrize('cause', ['non_finite', 'lethal'])
def test_plan_failing_validation_is_no_plan_with_throttle_0(cause):
    model = ToyModel()
    controller, ok = _driving(model)
    x = Inputs(state=state_at(0.0, 0.0, 0.0, 2.0), state_time=0.5)
    if cause == 'non_finite':
        model.nan = True  # every predicted state is NaN
    else:  # a wall of lethal cells all around the vehicle: no plan clears it
        x.costmap = CostGrid(torch.full((80, 80), 100.0), torch.tensor([-20.0, -20.0]), 0.5)
        x.costmap_time = 0.5
    d = controller.step(0.5, x)
    _assert_stopped(d, ok, controller, f'plan failed validation: {cause}')
    assert d.plan is not None and d.plan.validation is Validation[cause.upper()]


def test_non_finite_command_is_no_plan_with_throttle_0():
    controller, ok = _driving(ToyModel())
    real = controller.mppi.command

    def nan_action(obs, scene):  # a valid plan whose action is not finite (defence in depth)
        plan = real(obs, scene)
        return plan._replace(action=torch.tensor([math.nan, 0.2]),
                             validation=Validation.OK)

    controller.mppi.command = nan_action
    d = controller.step(0.5, Inputs(state=state_at(0.0, 0.0, 0.0, 2.0), state_time=0.5))
    _assert_stopped(d, ok, controller, 'non-finite command')
    assert controller.last_steer == ok.steer, 'the NaN steer is not remembered'


def test_a_vehicle_outside_its_costmap_is_not_driven():
    """Odometry far from the costmap (a stray fix, a relocation): throttle 0 with the reason.

    Inside the grid it drives; outside, every cell it would score is unknown, so it stops
    (STALE_INPUT, published, steer held) until the two agree again.
    """
    config = ControllerConfig(require_costmap=True, require_steering=False,
                              mppi=cc.MPPIConfig(num_samples=64, horizon=15))
    controller = Controller(ToyModel(), config)
    controller.set_mission(Mission(Waypoints(np.array([[12.0, 4.0, 0.0]]), np.zeros(1),
                                             np.full(1, 3.0))))
    grid = CostGrid(torch.zeros(100, 100), torch.tensor([-25.0, -25.0]), 0.5)  # 50 x 50 m

    def step(i, x, y):
        return controller.step(0.1 * i, Inputs(state=state_at(x, y, 0.0, 2.0), state_time=0.1 * i,
                                               costmap=grid, costmap_time=0.1 * i))
    for i in range(3):
        assert step(i, 0.0, 0.0).status is Status.OK
    assert step(3, 24.9, -24.9).status is Status.OK  # still on the grid (its corner cell)
    far = step(4, 9e4, 0.0)
    assert far.status is Status.STALE_INPUT and far.publish and far.throttle == 0.0
    assert far.reason == ('vehicle at (90000.0, 0.0) m outside the costmap [-25.0, 25.0] x '
                          '[-25.0, 25.0] m')
    assert step(5, 25.1, 0.0).status is Status.STALE_INPUT  # just off its edge
    assert step(6, 0.0, 0.0).status is Status.OK  # back on it


def test_a_human_intervention_pauses_the_output_and_resets_the_plan():
    """Intervention: nothing published (the human drives), STOPPED, no stall, plan reset."""
    controller, ok = _driving(ToyModel())
    controller._still_since = 0.4  # as if standing still: an intervention is no stall
    paused = controller.step(0.5, Inputs(state=state_at(0.0, 0.0, 0.0, 2.0), state_time=0.5,
                                         intervention=True))
    assert paused.status is Status.STOPPED and not paused.publish
    assert (paused.throttle, paused.steer) == (0.0, 0.0)
    assert 'human intervention' in paused.reason
    assert (controller.mppi.nominal == 0.0).all(), 'the nominal plan starts again from zero'
    assert controller._still_since is None and controller.stalls == 0
    resumed = controller.step(0.6, Inputs(state=state_at(0.0, 0.0, 0.0, 2.0), state_time=0.6))
    assert resumed.status is Status.OK and resumed.publish


@pytest.mark.parametrize('name, stale', [
    ('odometry', {'state_time': -1.0}),
    ('steering feedback', {'steering_time': -1.0}),
    ('costmap', {'costmap_time': -1.0}),
])
def test_check_stops_on_each_stale_input_and_waits_on_each_missing_one(name, stale):
    """``check`` (the watchdog's and the recheck after a solve): pure, throttle 0."""
    config = ControllerConfig(require_costmap=True, require_steering=True,
                              mppi=cc.MPPIConfig(num_samples=64, horizon=15))
    controller = Controller(ToyModel(), config)
    controller.set_mission(Mission(Waypoints(np.array([[12.0, 4.0, 0.0]]), np.zeros(1),
                                             np.full(1, 3.0))))
    controller.last_steer = 0.3
    grid = CostGrid(torch.zeros(10, 10), torch.tensor([-2.5, -2.5]), 0.5)
    fresh = {'state': state_at(0.0, 0.0, 0.0, 2.0), 'state_time': 1.0, 'steering_time': 1.0,
             'costmap': grid, 'costmap_time': 1.0}
    assert controller.check(1.05, Inputs(**fresh)) is None
    nominal = controller.mppi.nominal.clone()
    stop = controller.check(1.05, Inputs(**{**fresh, **stale}))
    assert stop.status is Status.STALE_INPUT and stop.publish
    assert stop.throttle == 0.0 and stop.steer == 0.3, 'throttle 0, the steer held'
    assert stop.reason == f'stale input: {name} 2.05 s old'
    assert torch.equal(controller.mppi.nominal, nominal), 'check touches no MPPI state'
    missing = {'odometry': {'state': None}, 'steering feedback': {'steering_time': -math.inf},
               'costmap': {'costmap': None}}[name]
    wait = controller.check(1.05, Inputs(**{**fresh, **missing}))
    assert wait.status is Status.STALE_INPUT and not wait.publish and wait.throttle == 0.0
    assert wait.reason == f'waiting for {name}'


@torch.jit.script
def _interpreter_error(x: torch.Tensor) -> torch.Tensor:
    raise RuntimeError('the scripted rollout refuses')


def test_a_torchscript_error_at_run_time_is_no_plan_with_its_own_line():
    """torch.jit.Error is no RuntimeError; its first line only says that one happened."""
    model = ToyModel()
    controller, ok = _driving(model)
    model.rollout = lambda context, state, actions: _interpreter_error(state)
    d = controller.step(0.5, Inputs(state=state_at(0.0, 0.0, 0.0, 2.0), state_time=0.5))
    _assert_stopped(d, ok, controller,
                    'solve failed: TorchScript: builtins.RuntimeError: the scripted rollout '
                    'refuses')
    assert '\n' not in d.reason


@pytest.mark.parametrize('wrong', ['steps', 'samples', 'width', 'dtype'])
def test_a_rollout_of_another_shape_at_run_time_is_no_plan(wrong):
    """Checked at every solve, not only at load (a file of 5 steps drove on towards a wall)."""
    model = ToyModel()
    controller, ok = _driving(model)
    honest = model.rollout

    def cut(context, state, actions):
        states = honest(context, state, actions)
        return {'steps': states[:, :5], 'samples': states[:1], 'width': states[..., :15],
                'dtype': states.double()}[wrong]

    model.rollout = cut
    d = controller.step(0.5, Inputs(state=state_at(0.0, 0.0, 0.0, 2.0), state_time=0.5))
    _assert_stopped(d, ok, controller, "solve failed: the model's rollout gave")
    assert '15, 16) float32' in d.reason and d.plan is None
