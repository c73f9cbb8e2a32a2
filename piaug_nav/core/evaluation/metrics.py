"""Prediction errors of a rollout against the ground truth, averaged over the horizon (V-A).

Per sequence: position = mean over the T steps of the L2 norm of the (x, y) error; yaw = mean
|wrapped yaw error| (yaw of the 6-d rotation, atan2(r10, r00)); speed = mean |error of the
body forward speed v_x| (the KBM's v); final = the position error at step T.
"""

from typing import Dict

import torch
from torch import Tensor

from piaug_nav.core.dynamics.rotations import wrap_angle

METRICS = ('position', 'yaw', 'speed', 'final_position')
UNITS = {'position': 'm', 'yaw': 'rad', 'speed': 'm/s', 'final_position': 'm'}


def _yaw(states: Tensor) -> Tensor:
    return torch.atan2(states[..., 5], states[..., 3])


def errors(predicted: Tensor, truth: Tensor) -> Dict[str, Tensor]:
    """Return {metric: (B,)} of (B, T, 16) predictions against (B, T, 16) ground truth."""
    position = torch.linalg.vector_norm(predicted[..., :2] - truth[..., :2], dim=-1)
    dyaw = torch.remainder(_yaw(predicted) - _yaw(truth) + torch.pi, 2 * torch.pi) - torch.pi
    return {'position': position.mean(-1), 'yaw': dyaw.abs().mean(-1),
            'speed': (predicted[..., 9] - truth[..., 9]).abs().mean(-1),
            'final_position': position[..., -1]}


def heading_change(start: Tensor, states: Tensor) -> Tensor:
    """Return the (B,) wrapped yaw change from (B, 16) ``start`` to the last of (B, T, 16)."""
    return wrap_angle(_yaw(states[:, -1]) - _yaw(start))


def turn_ratio(predicted: Tensor, truth: Tensor, min_turn: float) -> float:
    """Return how much a model turns against the truth: > 1 tighter, < 1 wider turns.

    sum(predicted change * sign(true change)) / sum(|true change|) over the sequences whose
    true heading change (``heading_change``) exceeds ``min_turn`` rad; NaN if there are none.
    """
    keep = truth.abs() > min_turn
    if not bool(keep.any()):
        return float('nan')
    return float((predicted[keep] * truth[keep].sign()).sum() / truth[keep].abs().sum())
