"""The extended kinematic bicycle model (paper Eq. 1), integrated with the midpoint method.

Symbols: state ``X = [x, y, psi, v, delta]`` (..., 5); action ``U = [throttle, steer]``
(..., 2) exactly as on ``/cmd``; pitch theta (rad, nose up > 0) is an input; T steps of dt.
Everything is batched over any leading dims ``...``, runs on any device in float32 or
float64, is differentiable (also in the constants, for identification) and compiles with
TorchScript.
"""

import dataclasses
from typing import List, Tuple

import torch
from torch import nn, Tensor

from piaug_nav.dynamics.contract import check_rollout
from piaug_nav.dynamics.state import kbm_to_network, network_to_kbm

# order of the constants tensor used by the functional core and the identification
CONSTANT_NAMES = ('wheelbase', 'k_throttle', 'k_brake', 'k_friction', 'k_gravity', 'k_steer',
                  'steer_gain')


@dataclasses.dataclass(frozen=True)
class KBMConfig:
    """
    Constants of Eq. 1 and the limits of the model; defaults are the lab's fitted values.

    The lab's ``GravityThrottleKBM`` (torch_mpc, TARTANDRIVE.md §3.2) is Eq. 1 with
    ``a_i = exp(p_i)``. We take ``configs/old/kbm_50.yaml`` (p = -0.044, 0.5665, -2.0924,
    -1.5005, 2.0, -0.7938), not ``kbm_20.yaml``: it was fitted for the 5 s (T = 50) horizon
    that our controller uses, and the lab kept it in its later ``costmap_speedmap.yaml``.
    Mapping: Ks = exp(p0), Kt = exp(p1), Kb = exp(p2), Kf = exp(p3), Kg = exp(p5); p4 (a
    return-to-centre steering gain) is not part of Eq. 1 and is dropped. L = 3.0 m is the
    wheelbase of the PIAug-era (2022-23) configs; steer_gain = -0.52 rad is torch_mpc's
    ``delta = -0.52 * steer_cmd`` (sign uncertain, fitted by ``identify.fit_kbm``); speed
    limits are the configs' ``vel_clip: +-20``, the steering limit is +-30 degrees.
    """

    wheelbase: float = 3.0  # L, m
    k_throttle: float = 1.7621  # Kt, m/s^2 per unit throttle
    k_brake: float = 0.1234  # Kb, 1/s (engine braking and drag, proportional to v)
    k_friction: float = 0.2230  # Kf, m/s^2
    k_gravity: float = 0.4521  # Kg, dimensionless
    k_steer: float = 0.9570  # Ks, 1/s (first-order steering actuator)
    steer_gain: float = -0.52  # rad per unit steer command: delta_target = steer_gain * steer
    gravity: float = 9.81  # g, m/s^2
    dt: float = 0.1  # s
    max_steer: float = 0.52  # |delta| and |delta_target| limit, rad
    min_speed: float = -20.0  # m/s
    max_speed: float = 20.0  # m/s

    def __post_init__(self) -> None:
        if self.wheelbase <= 0 or self.dt <= 0 or self.max_steer <= 0:
            raise ValueError('wheelbase, dt and max_steer must be positive')
        if min(self.k_throttle, self.k_brake, self.k_friction, self.k_gravity,
               self.k_steer) < 0:
            raise ValueError('k_throttle, k_brake, k_friction, k_gravity, k_steer must be >= 0')
        if not self.min_speed < self.max_speed:
            raise ValueError('min_speed must be below max_speed')

    def constants(self) -> List[float]:
        """Return the constants in ``CONSTANT_NAMES`` order."""
        return [float(getattr(self, name)) for name in CONSTANT_NAMES]


def _rates(v: Tensor, delta: Tensor, accel: Tensor, friction: Tensor, target: Tensor,
           inv_l: Tensor, k_brake: Tensor, k_steer: Tensor) -> Tuple[Tensor, Tensor, Tensor]:
    """Eq. (1a-c) for psi, v, delta; accel = Kt*T - Kg*g*sin(theta), friction = Kf*cos(theta)."""
    dv = accel - k_brake * v - friction * torch.sign(v)  # Eq. (1b)
    return v * torch.tan(delta) * inv_l, dv, k_steer * (target - delta)  # Eq. (1a), (1c)


def _position_rates(psi: Tensor, v: Tensor) -> Tuple[Tensor, Tensor]:
    """Eq. (1a) for (x, y)."""
    return v * torch.cos(psi), v * torch.sin(psi)


def kbm_derivative(state: Tensor, action: Tensor, pitch: Tensor, constants: Tensor,
                   gravity: float = 9.81) -> Tensor:
    """Return dX/dt (..., 5) of Eq. 1 (no limits) for state (..., 5), action (..., 2)."""
    c = constants.to(state.dtype)
    accel = c[1] * action[..., 0] - c[4] * gravity * torch.sin(pitch)
    dx, dy = _position_rates(state[..., 2], state[..., 3])
    dpsi, dv, dd = _rates(state[..., 3], state[..., 4], accel, c[3] * torch.cos(pitch),
                          c[6] * action[..., 1], 1.0 / c[0], c[2], c[5])
    return torch.stack([dx, dy, dpsi, dv, dd], dim=-1)


def kbm_rollout(state: Tensor, actions: Tensor, pitch: Tensor, constants: Tensor, dt: float,
                gravity: float, max_steer: float, min_speed: float, max_speed: float) -> Tensor:
    """
    Roll Eq. 1 out over T steps with the midpoint method (Eq. 2b).

    Actions are clamped to throttle [0, 1], steer [-1, 1]; after each step v and delta are
    clamped to their limits.
    :param state: (..., 5) initial KBM state
    :param actions: (..., T, 2)
    :param pitch: (..., T) pitch at each step (broadcastable)
    :param constants: (7,) in ``CONSTANT_NAMES`` order
    :return: (..., T, 5) states after each step (the initial state is not included)
    """
    c = constants.to(state.dtype)
    # time-major (T, ...) contiguous inputs: every step then reads contiguous memory
    u = actions.movedim(-2, 0).contiguous()
    pitch = pitch.movedim(-1, 0)
    throttle = torch.clamp(u[..., 0], 0.0, 1.0)
    target = torch.clamp(c[6] * torch.clamp(u[..., 1], -1.0, 1.0), -max_steer, max_steer)
    # trigonometry of pitch at its own (usually (T, 1)) shape, before broadcasting
    accel = c[1] * throttle - c[4] * gravity * torch.sin(pitch)  # Kt T - Kg g sin(theta)
    friction = (c[3] * torch.cos(pitch)).expand_as(accel)  # Kf cos(theta)
    target = target.expand_as(accel)
    batch = torch.broadcast_tensors(state[..., 0], accel[0])[0].shape
    x, y, psi, v, delta = [s.expand(batch) for s in state.unbind(-1)]
    inv_l, k_brake, k_steer = 1.0 / c[0], c[2], c[5]
    half = 0.5 * dt
    out: List[Tensor] = []
    for t in range(accel.shape[0]):
        a, f, g = accel[t], friction[t], target[t]
        dpsi, dv, dd = _rates(v, delta, a, f, g, inv_l, k_brake, k_steer)
        # tensor * float, not float * tensor: TorchScript copies a leading float to a tensor
        psi_m, v_m, delta_m = psi + dpsi * half, v + dv * half, delta + dd * half
        dx, dy = _position_rates(psi_m, v_m)
        dpsi, dv, dd = _rates(v_m, delta_m, a, f, g, inv_l, k_brake, k_steer)
        x, y, psi = x + dx * dt, y + dy * dt, psi + dpsi * dt
        v = torch.clamp(v + dv * dt, min_speed, max_speed)
        delta = torch.clamp(delta + dd * dt, -max_steer, max_steer)
        out += [x, y, psi, v, delta]
    # (T * 5, ...) -> (..., T, 5): one transposing copy
    stacked = torch.stack(out).view((len(out) // 5, 5) + x.shape)
    return stacked.movedim(0, -1).movedim(0, -1).contiguous()


class KinematicBicycle(nn.Module):
    """The extended KBM as a module: ``forward`` = one step (state, action -> next); rollout."""

    def __init__(self, config: KBMConfig = KBMConfig()) -> None:
        super().__init__()
        self.register_buffer('constants', torch.tensor(config.constants(), dtype=torch.float64))
        self.dt = config.dt
        self.gravity = config.gravity
        self.max_steer = config.max_steer
        self.min_speed = config.min_speed
        self.max_speed = config.max_speed

    def rollout(self, state: Tensor, actions: Tensor, pitch: Tensor) -> Tensor:
        """Return (..., T, 5) states of (..., 5) state, (..., T, 2) actions, constant pitch."""
        return kbm_rollout(state, actions, pitch.unsqueeze(-1), self.constants, self.dt,
                           self.gravity, self.max_steer, self.min_speed, self.max_speed)

    def forward(self, state: Tensor, action: Tensor, pitch: Tensor) -> Tensor:
        """Return the (..., 5) state one dt after (..., 5) ``state`` under (..., 2) ``action``."""
        return self.rollout(state, action.unsqueeze(-2), pitch)[..., 0, :]


class KBMModelFile(nn.Module):
    """
    The KBM behind the model-file contract (``contract.py``); image and maps are ignored.

    Pitch and roll come from the state's rotation and z from its position, all held constant
    over the rollout (the KBM has no pitch, roll or z dynamics).
    """

    def __init__(self, config: KBMConfig = KBMConfig()) -> None:
        super().__init__()
        self.kbm = KinematicBicycle(config)
        self.wheelbase = config.wheelbase

    @torch.jit.export
    def encode(self, state: Tensor, image: Tensor, maps: Tensor) -> Tensor:
        """Return context (B, 1): the pitch theta of the state (informational)."""
        return network_to_kbm(state)[1].unsqueeze(-1)

    @torch.jit.export
    def rollout(self, context: Tensor, state: Tensor, actions: Tensor) -> Tensor:
        """Return (K, T, 16) states for state (B, 16), B in {1, K}, and actions (K, T, 2)."""
        check_rollout(context, state, actions)
        x0, pitch, roll = network_to_kbm(state)  # Eq. (2c)
        traj = self.kbm.rollout(x0, actions, pitch)  # (K, T, 5)
        return kbm_to_network(traj, pitch.unsqueeze(-1), roll.unsqueeze(-1), state[:, 2:3],
                              self.wheelbase)

    def forward(self, context: Tensor, state: Tensor, actions: Tensor) -> Tensor:
        """Return ``rollout(context, state, actions)``."""
        return self.rollout(context, state, actions)
