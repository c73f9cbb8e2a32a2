"""A tiny model of the model-file contract for controller tests (not a vehicle model).

Speed follows throttle instantly (v = 5 * throttle) and the yaw rate is v * tan(delta) / L
with delta = -0.52 * steer: enough to steer towards waypoints, cheap to roll out.
"""

import math

import torch
from torch import nn, Tensor


class ToyModel(nn.Module):
    """encode/rollout as in docs/conventions.md; ``nan`` makes every output NaN."""

    def __init__(self, nan: bool = False, dt: float = 0.1) -> None:
        super().__init__()
        self.nan = nan
        self.dt = dt

    def encode(self, state: Tensor, image: Tensor, maps: Tensor) -> Tensor:
        return torch.zeros(state.shape[0], 1)

    def rollout(self, context: Tensor, state: Tensor, actions: Tensor) -> Tensor:
        k, t, _ = actions.shape
        x = state[:, 0].expand(k).clone()
        y = state[:, 1].expand(k).clone()
        yaw = torch.atan2(state[:, 5], state[:, 3]).expand(k).clone()
        out = torch.zeros(k, t, 16)
        for i in range(t):
            v = 5.0 * actions[:, i, 0]
            delta = -0.52 * actions[:, i, 1]
            yaw = yaw + self.dt * v * torch.tan(delta) / 2.0
            x = x + self.dt * v * torch.cos(yaw)
            y = y + self.dt * v * torch.sin(yaw)
            out[:, i, 0], out[:, i, 1] = x, y
            out[:, i, 3], out[:, i, 5] = torch.cos(yaw), torch.sin(yaw)
            out[:, i, 4], out[:, i, 6] = -torch.sin(yaw), torch.cos(yaw)
            out[:, i, 9], out[:, i, 15] = v, delta
        return out * math.nan if self.nan else out


def state_at(x: float, y: float, yaw: float, v: float = 0.0) -> Tensor:
    """Return a 16-d network state at a planar pose."""
    s = torch.zeros(16)
    s[0], s[1] = x, y
    s[3], s[4], s[5], s[6], s[8] = math.cos(yaw), -math.sin(yaw), math.sin(yaw), math.cos(yaw), 1
    s[9] = v
    return s
