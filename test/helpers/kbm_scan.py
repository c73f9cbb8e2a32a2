"""The KBM tests' shared helpers: float64 values, constant actions, scan vs loop."""

import torch

from piaug_nav.core.dynamics import kbm as kbm_mod

F64 = torch.float64


def values64(*values):
    """Return a (5,) state, (2,) action or, for one value, a 0-d pitch (float64)."""
    return torch.tensor(values if len(values) > 1 else values[0], dtype=F64)


def constant_actions(t, throttle=0.0, steer=0.0):
    """Return (T, 2) float64 actions holding one throttle and steer."""
    return torch.tensor([[throttle, steer]], dtype=F64).expand(t, 2)


def scan_vs_loop(config, state, actions, pitch):
    """Return the max difference of ``kbm_scan`` from ``kbm_rollout`` (K, T, 5) and the loop.

    Also checks the scan's contract: psi, v and delta start with the initial state, and
    tan(delta) is returned with them.
    """
    c = config.constants()
    args = (config.dt, config.gravity, config.max_steer, config.min_speed, config.max_speed)
    x, y, *rest = kbm_mod.kbm_scan(state, actions.permute(2, 1, 0).contiguous(), pitch, c,
                                   *args)
    rest, tan_delta = rest[:3], rest[3]
    assert all(torch.equal(r[0], state[:, i].expand(r.shape[1])) for i, r in zip((2, 3, 4), rest))
    assert torch.allclose(tan_delta, torch.tan(rest[2]))
    scan = torch.stack([x, y] + [r[1:] for r in rest], -1).transpose(0, 1)
    loop = kbm_mod.kbm_rollout(state, actions, pitch.unsqueeze(-1), torch.tensor(c, dtype=F64),
                               *args)
    return (scan - loop).abs().amax(dim=(0, 1)), loop
