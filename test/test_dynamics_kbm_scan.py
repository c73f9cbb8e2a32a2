"""The KBM model file's closed-form rollout: which path it takes, clamps, network states.

Kept apart from test_dynamics_kbm.py and listed first for the kbm module in
``tools/mutation.py``, so that a mutant these fast tests kill is not run through the slower
file first.
"""

import dataclasses

from helpers.kbm_scan import constant_actions as _actions, F64, scan_vs_loop, \
    values64 as _state
import pytest
import torch

from piaug_nav.core.dynamics import kbm as kbm_mod
from piaug_nav.core.dynamics.kbm import KBMConfig, KBMModelFile, KinematicBicycle
from piaug_nav.core.dynamics.state import kbm_to_network, network_to_kbm


def test_scan_takes_the_closed_form_unless_kappa_is_negative(monkeypatch):
    # the closed form is the point of kbm_scan: the step loop runs only as the fall-back
    calls = []
    loop = kbm_mod.kbm_rollout
    monkeypatch.setattr(kbm_mod, 'kbm_rollout', lambda *a: calls.append(1) or loop(*a))
    state = torch.tensor([[0.0, 0.0, 0.1, 3.0, 0.1]], dtype=F64)
    actions = torch.tensor([[[0.5, -0.4]]], dtype=F64).expand(4, 6, 2)
    for k_steer, falls_back in ((KBMConfig().k_steer, False), (4.0, False), (25.0, True)):
        calls.clear()
        config = dataclasses.replace(KBMConfig(), k_steer=k_steer)
        error, _ = scan_vs_loop(config, state, actions, torch.zeros(1, dtype=F64))
        assert error.max() < 1e-9 and len(calls) == 1 + falls_back, k_steer  # +1: the oracle


def test_steer_commands_are_clamped_to_one_before_the_gain():
    # |steer_gain| below max_steer: a command beyond [-1, 1] would ask for more steering
    model = KinematicBicycle(dataclasses.replace(KBMConfig(), steer_gain=-0.3))
    for wild, sane in ((-7.0, -1.0), (1.8, 1.0)):
        out = model.rollout(_state(0, 0, 0, 3.0, 0.0), _actions(10, 0.5, wild), _state(0.0))
        ref = model.rollout(_state(0, 0, 0, 3.0, 0.0), _actions(10, 0.5, sane), _state(0.0))
        assert torch.equal(out, ref) and out[-1, 4].abs() < 0.3 + 1e-12


@pytest.mark.parametrize('layout', ['sample_major', 'time_major'])
def test_model_file_rollout_is_the_kbm_rollout_as_network_states(layout):
    # KBMModelFile (scan + time-major conversion) against kbm_rollout + kbm_to_network
    g = torch.Generator().manual_seed(11)
    config = dataclasses.replace(KBMConfig(), wheelbase=2.3, k_steer=4.0)
    k, t = 7, 9
    yaw, pitch, roll = (torch.rand(k, generator=g, dtype=F64) * 2 - 1 for _ in range(3))
    pitch, roll = 0.2 * pitch, 0.15 * roll
    pose = torch.zeros(k, 16, dtype=F64)  # R = Rz(yaw) Ry(-pitch) Rx(roll), ZYX
    cy, sy, cp, sp = torch.cos(yaw), torch.sin(yaw), torch.cos(-pitch), torch.sin(-pitch)
    cr, sr = torch.cos(roll), torch.sin(roll)
    pose[:, 3], pose[:, 4], pose[:, 5] = cy * cp, cy * sp * sr - sy * cr, sy * cp
    pose[:, 6], pose[:, 7], pose[:, 8] = sy * sp * sr + cy * cr, -sp, cp * sr
    pose[:, 0:3] = torch.randn(k, 3, generator=g, dtype=F64)
    pose[:, 9] = 1.0 + 4.0 * torch.rand(k, generator=g, dtype=F64)
    pose[:, 15] = 0.4 * torch.rand(k, generator=g, dtype=F64) - 0.2
    actions = torch.rand(k, t, 2, generator=g, dtype=F64)
    actions[..., 1] = 2.0 * actions[..., 1] - 1.0
    if layout == 'time_major':  # K samples contiguous per step, as MPPI samples them
        actions = actions.permute(1, 0, 2).contiguous().permute(1, 0, 2)
    model = KBMModelFile(config).double()
    out = model.rollout(model.encode(pose, torch.zeros(k, 3, 4, 4), torch.zeros(k, 7, 4, 4)),
                        pose, actions)
    x0, p, r = network_to_kbm(pose)
    assert torch.allclose(p, pitch) and torch.allclose(r, roll)
    ref = kbm_mod.kbm_rollout(x0, actions, p.unsqueeze(-1),
                              torch.tensor(config.constants(), dtype=F64), config.dt,
                              config.gravity, config.max_steer, config.min_speed,
                              config.max_speed)
    expected = kbm_to_network(ref, p[:, None], r[:, None], pose[:, 2:3], config.wheelbase)
    assert out.shape == (k, t, 16)
    torch.testing.assert_close(out, expected.to(out.dtype), rtol=1e-9, atol=1e-9)
    assert model.encode(pose, None, None).squeeze(-1).tolist() == pytest.approx(p.tolist())
