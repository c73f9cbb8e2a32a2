"""The losses of paper Eq. 2 and the augmentation of III-D, as pure functions.

Shapes: B sequences, T steps; network states (B, T, 16) (docs/conventions.md), KBM states
(B, T, 5) ``[x, y, psi, v, delta]``. Squared norms are taken on state differences divided
per dimension by a fixed scale: 1 (physical units, as Eq. 2 is written) or the spread of the
ground truth over the horizon in the training data (``TrainConfig.loss_units``); yaw
differences are wrapped.
"""

from typing import List, Sequence

import torch
from torch import Tensor

from piaug_nav.core.dynamics.kbm import kbm_rollout, KBMConfig
from piaug_nav.core.dynamics.network import heading_frame, PIAugNet
from piaug_nav.core.dynamics.rotations import wrap_angle
from piaug_nav.core.dynamics.state import kbm_to_network, network_to_kbm

VELOCITIES = slice(9, 15)  # v (3) and w (3) of the network state


def sample_scales(n: int, low: float, high: float, generator: torch.Generator) -> Tensor:
    """Return (n,) velocity scales s ~ U(low, high), one per sequence (III-D)."""
    return low + (high - low) * torch.rand(n, generator=generator, dtype=torch.float64)


def augment(state: Tensor, scales: Tensor) -> Tensor:
    """Return X_AUG: (B, 16) states with all linear and angular velocity components scaled.

    III-D: "the scaling is kept standard for all components of linear and angular velocity";
    position, rotation and wheel angle are unchanged (actions and observations are reused).
    """
    out = state.clone()
    out[:, VELOCITIES] = state[:, VELOCITIES] * scales.to(state.dtype)[:, None]
    return out


def kbm_labels(state: Tensor, actions: Tensor, constants: Tensor, kbm: KBMConfig) -> Tensor:
    """Return X^KBM (B, T, 5) of Eq. 2b: the KBM rolled out from (X_k)_KBM (Eq. 2c).

    Midpoint integration (``kbm_rollout``); the pitch of X_k is held over the horizon, as the
    KBM model file does. No gradient flows into the labels.
    """
    with torch.no_grad():
        x0, pitch, _ = network_to_kbm(state)
        return kbm_rollout(x0, actions, pitch.unsqueeze(-1), constants.to(state.dtype), kbm.dt,
                           kbm.gravity, kbm.max_steer, kbm.min_speed, kbm.max_speed)


def physics_path(state_p: Tensor, actions: Tensor, constants: Tensor,
                 kbm: KBMConfig) -> Tensor:
    """Return B_P as 16-d states (B, T + 1, 16): X_P, then its KBM rollout (Eq. 2b).

    The KBM states are mapped back with ``kbm_to_network`` (no slip, pitch, roll and z held);
    used for the normalisation statistics of the states the network is trained on.
    """
    labels = kbm_labels(state_p, actions, constants, kbm)
    _, pitch, roll = network_to_kbm(state_p)
    follow = kbm_to_network(labels, pitch[:, None], roll[:, None], state_p[:, 2:3],
                            kbm.wheelbase)
    return torch.cat([state_p.unsqueeze(1), follow.to(state_p.dtype)], dim=1)


def kbm_residual(predicted: Tensor, target: Tensor) -> Tensor:
    """Return KBM-state differences (..., 5) with the yaw difference wrapped to (-pi, pi]."""
    error = predicted - target
    return torch.cat([error[..., :2], wrap_angle(error[..., 2:3]), error[..., 3:]], dim=-1)


def physics_loss(predicted: Tensor, labels: Tensor, scale: Tensor) -> Tensor:
    """Eq. 2d: L_P = mean over B_P of ||(X^NN)_KBM - X^KBM||^2 (scaled, mean over T).

    :param predicted: (B, T, 16) network predictions on B_P
    :param labels: (B, T, 5) KBM rollouts (``kbm_labels``)
    :param scale: (5,) per-dimension scale of the KBM state
    """
    kbm = network_to_kbm(predicted)[0]  # Eq. 2c
    return (kbm_residual(kbm, labels) / scale).square().sum(-1).mean()


def data_loss(predicted: Tensor, targets: Tensor, scale: Tensor) -> Tensor:
    """Eq. 2e: L_D = mean over B_D of ||X^NN - Y||^2 (scaled, mean over T)."""
    return ((predicted - targets) / scale).square().sum(-1).mean()


def total_loss(l_d: Tensor, l_p: Tensor, lambda_pi: float) -> Tensor:
    """Eq. 2f: L = L_D + lambda_PI L_P."""
    return l_d + lambda_pi * l_p


def encode_shared(net: PIAugNet, states: Sequence[Tensor], image: Tensor,
                  maps: Tensor) -> List[Tensor]:
    """Return ``net.encode(state, image, maps)`` for several states sharing the observations.

    B_D and B_P use the same observations (III-D), so the image and map encoders run once;
    the result equals separate ``encode`` calls (a test checks it).
    """
    image = (image - net.image_mean[:, None, None]) / net.image_std[:, None, None]
    maps = (maps - net.maps_mean[:, None, None]) / net.maps_std[:, None, None]
    observed = torch.cat([net.image_encoder(image), net.maps_encoder(maps)], dim=-1)
    contexts = []
    for state in states:
        local, _, _ = heading_frame(state)
        encoded = net.state_encoder((local - net.state_mean) / net.state_std)
        contexts.append(net.fusion(torch.cat([observed, encoded], dim=-1)))
    return contexts
