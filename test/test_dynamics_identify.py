"""KBM identification: recovers known constants from KBM-made data, whatever the steer sign."""

import dataclasses

import pytest
import torch

from piaug_nav.core.dynamics.identify import fit_kbm, make_windows
from piaug_nav.core.dynamics.kbm import CONSTANT_NAMES, kbm_rollout, KBMConfig

TRUE = KBMConfig(wheelbase=2.6, k_throttle=2.1, k_brake=0.2, k_friction=0.35, k_gravity=0.8,
                 k_steer=1.6, steer_gain=-0.45)


def _smooth(g, n, s, low, high):
    """Random-walk commands in [low, high]."""
    steps = torch.randn(n, s, generator=g, dtype=torch.float64) * 0.25 * (high - low)
    span = high - low
    walk = torch.rand(n, 1, generator=g, dtype=torch.float64) * span + low + steps.cumsum(1)
    return low + torch.abs(torch.remainder(walk - low, 2 * span) - span).flip(-1)  # reflect


def _dataset(config, n=32, s=31, seed=0):
    g = torch.Generator().manual_seed(seed)
    x0 = torch.stack([torch.zeros(n, dtype=torch.float64), torch.zeros(n, dtype=torch.float64),
                      torch.rand(n, generator=g, dtype=torch.float64) * 6 - 3,
                      torch.rand(n, generator=g, dtype=torch.float64) * 7 + 1,
                      torch.rand(n, generator=g, dtype=torch.float64) * 0.4 - 0.2], -1)
    actions = torch.stack([_smooth(g, n, s - 1, 0.0, 1.0), _smooth(g, n, s - 1, -1.0, 1.0)], -1)
    # One pitch per sequence: the fit holds a window's first pitch (docs/conventions.md).
    # Within +-0.1 rad no sequence climbs to a stand-still (sign(v) friction chatters there).
    pitch = (torch.rand(n, 1, generator=g, dtype=torch.float64) * 0.2 - 0.1).repeat(1, s)
    c = torch.tensor(config.constants(), dtype=torch.float64)
    future = kbm_rollout(x0, actions, pitch[:, :-1], c, config.dt, config.gravity,
                         config.max_steer, config.min_speed, config.max_speed)
    return torch.cat([x0.unsqueeze(1), future], 1), actions, pitch


def _assert_recovered(fit, truth):
    for name in CONSTANT_NAMES:
        assert getattr(fit.config, name) == pytest.approx(getattr(truth, name), rel=0.02), name
    assert max(fit.rmse.values()) < 1e-3 and fit.windows == 32 * 5


def test_recovers_known_constants_within_two_percent():
    fit = fit_kbm(*_dataset(TRUE), init=KBMConfig())
    _assert_recovered(fit, TRUE)
    assert not fit.steer_sign_flipped and set(fit.final_rmse) == {'x', 'y', 'psi', 'v', 'delta'}


def test_robust_to_a_sign_flip_of_the_steer_command():
    flipped = dataclasses.replace(TRUE, steer_gain=0.45)
    fit = fit_kbm(*_dataset(flipped, seed=1), init=KBMConfig())
    _assert_recovered(fit, flipped)
    assert fit.steer_sign_flipped and fit.config.steer_gain > 0


def test_fixed_constants_stay_and_bad_inputs_are_rejected():
    states, actions, pitch = _dataset(TRUE)
    fit = fit_kbm(states, actions, pitch, init=dataclasses.replace(KBMConfig(), wheelbase=2.6),
                  fit=('k_steer', 'steer_gain'), iterations=50)
    assert fit.config.wheelbase == 2.6 and fit.config.k_throttle == KBMConfig().k_throttle
    assert fit.config.k_steer == pytest.approx(TRUE.k_steer, rel=0.02)
    with pytest.raises(ValueError, match='cannot fit'):
        fit_kbm(states, actions, pitch, fit=('mass',))
    with pytest.raises(ValueError, match='horizon'):
        make_windows(states, actions, pitch, horizon=40, stride=5)
    with pytest.raises(ValueError, match='need states'):
        make_windows(states[..., :4], actions, pitch, horizon=5, stride=5)


def test_a_window_holds_its_first_pitch():
    # docs/conventions.md: pitch held from X_k over the rollout, in the fit as in the model
    states, actions, _ = _dataset(TRUE, n=2, s=11)
    pitch = torch.arange(22, dtype=torch.float64).reshape(2, 11) * 0.01
    _, _, th, _ = make_windows(states, actions, pitch, horizon=4, stride=3)
    starts = torch.tensor([0, 3, 6, 0, 3, 6])
    rows = torch.tensor([0, 0, 0, 1, 1, 1])
    assert torch.equal(th, pitch[rows, starts].unsqueeze(1).expand(6, 4))
