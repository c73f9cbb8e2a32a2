"""The MPPI update and its control-cost term (Williams et al. 2017) against a hand-made one."""

import math

from helpers.toy_model import state_at, ToyModel
import pytest
import torch

from piaug_nav.core.control import config as cc, critics
from piaug_nav.core.control.mppi import _ess, importance_weights, MPPI, Validation

SCENE = critics.Scene(torch.zeros(1, 2), torch.ones(1), None)


def _mppi(**cfg):
    config = cc.MPPIConfig(**{'num_samples': 12, 'horizon': 4, 'primitives': True,
                              'primitive_steers': (-1.0, 1.0), 'switch_fractions': (),
                              'temperature': 0.5,
                              'control_cost': 0.3, 'noise_sigma': (0.5, 0.25), **cfg})
    return MPPI(ToyModel(), config, cc.CostConfig(critics=()))  # no critic: only the term


def test_control_cost_term_and_the_importance_weighted_update():
    mppi = _mppi()
    mppi.nominal = torch.tensor([[0.3, -0.2], [0.4, 0.1], [0.5, 0.0], [0.2, 0.3]])
    before = mppi.nominal.clone()
    state = state_at(0.0, 0.0, 0.0, 2.0)[None]
    rng = mppi.generator.get_state()
    _, eps = mppi._sample()  # the noise _optimize will draw (same generator state)
    mppi.generator.set_state(rng)
    costs, _, _ = mppi._optimize(torch.zeros(1, 1), state, SCENE)
    sigma2 = torch.tensor([0.5 ** 2, 0.25 ** 2])
    # gamma * lambda * sum_t u_t^T Sigma^-1 eps_t for sample 0 (the nominal, its eps only
    # from the rate limit against the last command) and the Gaussian ones (from 2 + 2 on);
    # sample 1 (coast) is left out here: its rule is MPPIConfig's business
    want = 0.3 * 0.5 * torch.einsum('tj,ktj->k', before / sigma2, eps)
    torch.testing.assert_close(costs[4:], want[4:], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(costs[0], want[0], rtol=1e-5, atol=1e-6)
    assert want[4:].abs().min() > 1e-3, 'a term that can be told from 0'
    assert (costs[2:4] == 0.0).all(), 'the constant primitives carry no control cost'
    # the update: nominal + sum_k w_k eps_k with w_k = exp(-(c_k - min c) / lambda) / sum
    w = torch.softmax(-(costs - costs.min()) / 0.5, dim=0)
    torch.testing.assert_close(mppi.nominal, before + torch.einsum('k,ktj->tj', w, eps),
                               rtol=1e-5, atol=1e-6)


def test_importance_weights_by_hand_and_stable_for_huge_costs():
    lam = 0.5
    costs = torch.tensor([1e6, 1e6 + lam * math.log(2.0), 1e6 + 50.0], dtype=torch.float64)
    w = importance_weights(costs, lam)  # exp(-0), exp(-log 2), exp(-100): no overflow
    torch.testing.assert_close(w, torch.tensor([2.0 / 3.0, 1.0 / 3.0, 0.0],
                                               dtype=torch.float64), atol=1e-9, rtol=0)
    assert _ess(torch.full((8,), 1.0 / 8)) == pytest.approx(8.0)
    assert _ess(torch.tensor([1.0, 0.0])) == pytest.approx(1.0)
    assert _ess(torch.tensor([math.nan, 0.5])) == 0.0


def test_validate_bounds_have_a_1e_6_tolerance_and_nan_is_non_finite():
    mppi = _mppi()
    states = torch.zeros(4, 16)
    ok = torch.tensor([[1.0 + 5e-7, -1.0 - 5e-7]]).expand(4, 2)
    assert mppi.validate(states, ok, SCENE) is Validation.OK
    for bad in ([[1.0 + 2e-6, 0.0]], [[-2e-6, 0.0]], [[0.5, 1.0 + 2e-6]], [[0.5, -1.0 - 2e-6]]):
        actions = torch.tensor(bad).expand(4, 2)
        assert mppi.validate(states, actions, SCENE) is Validation.OUT_OF_BOUNDS, bad
    nan = torch.zeros(4, 2)
    nan[2, 1] = math.nan
    assert mppi.validate(states, nan, SCENE) is Validation.NON_FINITE
    states[3, 0] = math.inf
    assert mppi.validate(states, torch.zeros(4, 2), SCENE) is Validation.NON_FINITE


def test_stop_keeps_the_steer_and_zeroes_the_throttle_of_the_warm_start():
    mppi = _mppi()
    mppi.nominal = torch.tensor([[0.3, -0.2], [0.4, 0.1], [0.5, 0.0], [0.2, 0.3]])
    mppi.prev_action = torch.tensor([0.6, 0.4])
    mppi.stop()
    assert mppi.prev_action.tolist() == pytest.approx([0.0, 0.4])
    assert mppi.nominal[:, 0].tolist() == [0.0] * 4
    assert mppi.nominal[:, 1].tolist() == pytest.approx([-0.2, 0.1, 0.0, 0.3])
    mppi.stop(torch.tensor([0.7, -0.9]))
    assert mppi.prev_action.tolist() == pytest.approx([0.0, -0.9])
