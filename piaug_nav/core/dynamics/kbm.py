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

from piaug_nav.core.dynamics.contract import check_rollout
from piaug_nav.core.dynamics.state import network_to_kbm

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


def _inputs(actions: Tensor, pitch: Tensor, c: Tensor, gravity: float,
            max_steer: float) -> Tuple[Tensor, Tensor, Tensor]:
    """Return (Kt T - Kg g sin(theta), Kf cos(theta), delta_target) of (..., 2) actions.

    Throttle is clamped to [0, 1], steer to [-1, 1]; the pitch trigonometry is done at its
    own (usually small) shape, before broadcasting.
    """
    throttle = torch.clamp(actions[..., 0], 0.0, 1.0)
    target = torch.clamp(c[6] * torch.clamp(actions[..., 1], -1.0, 1.0), -max_steer, max_steer)
    accel = c[1] * throttle - c[4] * gravity * torch.sin(pitch)
    return accel, c[3] * torch.cos(pitch), target


def _midpoint(x: Tensor, y: Tensor, psi: Tensor, v: Tensor, delta: Tensor, a: Tensor,
              f: Tensor, g: Tensor, c: Tensor, dt: float, max_steer: float, min_speed: float,
              max_speed: float) -> List[Tensor]:
    """One midpoint step (Eq. 2b) of Eq. 1; v and delta clamped to their limits after it."""
    inv_l, k_brake, k_steer, half = 1.0 / c[0], c[2], c[5], 0.5 * dt
    dpsi, dv, dd = _rates(v, delta, a, f, g, inv_l, k_brake, k_steer)
    # tensor * float, not float * tensor: TorchScript copies a leading float to a tensor
    psi_m, v_m, delta_m = psi + dpsi * half, v + dv * half, delta + dd * half
    dx, dy = _position_rates(psi_m, v_m)
    dpsi, dv, dd = _rates(v_m, delta_m, a, f, g, inv_l, k_brake, k_steer)
    return [x + dx * dt, y + dy * dt, psi + dpsi * dt,
            torch.clamp(v + dv * dt, min_speed, max_speed),
            torch.clamp(delta + dd * dt, -max_steer, max_steer)]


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
    accel, friction, target = _inputs(u, pitch, c, gravity, max_steer)
    friction, target = friction.expand_as(accel), target.expand_as(accel)
    batch = torch.broadcast_tensors(state[..., 0], accel[0])[0].shape
    x, y, psi, v, delta = [s.expand(batch) for s in state.unbind(-1)]
    out: List[Tensor] = []
    for t in range(accel.shape[0]):
        x, y, psi, v, delta = _midpoint(x, y, psi, v, delta, accel[t], friction[t], target[t],
                                        c, dt, max_steer, min_speed, max_speed)
        out += [x, y, psi, v, delta]
    # (T * 5, ...) -> (..., T, 5): one transposing copy
    stacked = torch.stack(out).view((len(out) // 5, 5) + x.shape)
    return stacked.movedim(0, -1).movedim(0, -1).contiguous()


def kbm_step(state: Tensor, action: Tensor, pitch: Tensor, constants: Tensor, dt: float,
             gravity: float, max_steer: float, min_speed: float, max_speed: float) -> Tensor:
    """
    One midpoint step (Eq. 2b) of Eq. 1: ``kbm_rollout`` with T = 1, without its reshaping.

    :param state: (..., 5); :param action: (..., 2); :param pitch: (...) (broadcastable)
    :return: (..., 5) the state after dt
    """
    c = constants.to(state.dtype)
    accel, friction, target = _inputs(action, pitch, c, gravity, max_steer)
    x, y, psi, v, delta = state.unbind(-1)
    out = _midpoint(x, y, psi, v, delta, accel, friction, target, c, dt, max_steer, min_speed,
                    max_speed)
    return torch.stack(torch.broadcast_tensors(out[0], out[1], out[2], out[3], out[4]), -1)


def _lower_powers(base: float, n: int, like: Tensor) -> Tensor:
    """Return the (n, n) lower-triangular matrix ``base ** (i - j)`` (i >= j), else 0."""
    i = torch.arange(n, dtype=torch.float64, device=like.device)
    lag = i[:, None] - i[None, :]
    powers = torch.pow(torch.full_like(lag, base), lag.clamp(min=0.0))
    return torch.where(lag >= 0, powers, torch.zeros_like(lag)).to(like.dtype)


def _midpoint_speed(v: Tensor, accel: Tensor, friction: Tensor, kb: float,
                    half: float) -> Tensor:
    """Return v + half * dv of Eq. (1b), ``dv = accel - Kb v - friction sign(v)``."""
    dv = torch.add(accel, v, alpha=1.0 / half - kb)  # v / half + accel - Kb v
    return torch.addcmul(dv, friction, torch.sign(v), value=-1.0).mul_(half)


def kbm_scan(state: Tensor, u: Tensor, pitch: Tensor, c: List[float], dt: float,
             gravity: float, max_steer: float, min_speed: float,
             max_speed: float) -> List[Tensor]:
    """
    ``kbm_rollout`` for a shared horizon, time-major, with few large kernels (same numbers).

    Under the midpoint method Eq. (1c) is the linear recurrence ``delta' = (1 - kappa) delta
    + kappa target`` (kappa = h (1 - h / 2), h = dt Ks), a convex combination for
    0 <= kappa <= 1, so after the clamped first step the limits never bind; while v and its
    midpoint stay positive and within the speed limits, Eq. (1b) is ``v' = beta v + gamma
    (accel - friction)``. Both are solved for all T steps at once with one lower-triangular
    matrix product each; samples whose speed leaves that regime (sign(v) flips, a clamp
    binds) are integrated exactly step by step from the first step where any does. psi, x
    and y of Eq. (1a) are then prefix sums of their midpoint increments (also products with a
    triangular matrix). Falls back to ``kbm_rollout`` when kappa is outside [0, 1].
    :param state: (B, 5) initial KBM states, B in {1, K}
    :param u: (2, T, K) actions: throttle and steer, each (T, K) with contiguous rows
    :param pitch: (B,) pitch held over the horizon
    :param c: the 7 constants in ``CONSTANT_NAMES`` order
    :return: x, y (T, K) after each step; psi, v, delta, tan(delta) (T + 1, K) from the
        initial state
    """
    t_len, k = u.shape[1], u.shape[2]
    kt, kb, kf, kg, ks, gain = c[1], c[2], c[3], c[4], c[5], c[6]
    inv_l, half = 1.0 / c[0], 0.5 * dt
    h = dt * ks
    kappa = h * (1.0 - 0.5 * h)  # <= 1/2 for every h; < 0 once h > 2
    if kappa < 0.0:  # not a convex step: the clamp after each step does not commute with it
        ref = kbm_rollout(state, u.permute(2, 1, 0), pitch.unsqueeze(-1),
                          torch.tensor(c, dtype=u.dtype, device=u.device), dt, gravity,
                          max_steer, min_speed, max_speed).transpose(0, 1)
        first = state.expand(k, 5).unsqueeze(0)
        out = [ref[..., 0], ref[..., 1]] + [torch.cat([first[..., i], ref[..., i]])
                                            for i in (2, 3, 4)]
        return out + [torch.tan(out[4])]
    hb = dt * kb
    beta, gamma = 1.0 - hb + 0.5 * hb * hb, dt * (1.0 - 0.5 * hb)
    throttle = u[0].clamp(0.0, 1.0)
    limit = min(abs(gain), max_steer)  # clamp(clamp(s, -1, 1) * gain, -max, max)
    target = (u[1] * gain).clamp(-limit, limit)  # (T, K)
    accel = throttle * kt - torch.sin(pitch) * (kg * gravity)  # Kt T - Kg g sin(theta)
    friction = torch.cos(pitch) * kf  # (B,): Kf cos(theta)
    x0, y0, psi0, v0, d0 = state.unbind(-1)
    n = t_len + 1
    # delta (T + 1, K): [delta_0, delta_1 .. delta_T]; delta_1 clamped, then convex steps
    q = torch.empty(n, k, dtype=u.dtype, device=u.device)
    torch.mul(target, kappa, out=q[1:])
    q[1] = (d0 * (1.0 - kappa) + target[0] * kappa).clamp(-max_steer, max_steer)
    delta = torch.empty_like(q)
    delta[0] = d0
    torch.mm(_lower_powers(1.0 - kappa, t_len, u), q[1:], out=delta[1:])
    # v (T + 1, K) in the positive-speed regime: v_(t+1) = beta v_t + gamma (a_t - f)
    q[0] = v0
    torch.mul(accel - friction, gamma, out=q[1:])
    v = torch.mm(_lower_powers(beta, n, u), q)
    vs = v[:-1]
    vm = _midpoint_speed(vs, accel, friction, kb, half)
    rows = ((torch.minimum(vs.amin(0), vm.amin(0)) <= 0.0) | (v[1:].amax(0) > max_speed)
            | (v[1:].amin(0) < min_speed))
    if bool(rows.any()):
        bad = (vs <= 0.0) | (vm <= 0.0) | (v[1:] > max_speed) | (v[1:] < min_speed)
        first = int(bad.any(1).nonzero()[0, 0])
        idx = rows.nonzero().squeeze(1)
        a = accel[first:].index_select(1, idx)
        a_half, a_dt = a * half, a * dt
        f = friction.expand(k).index_select(0, idx)
        f_half, f_dt = f * half, f * dt
        w = v[first].index_select(0, idx)
        out = torch.empty(t_len - first, idx.shape[0], dtype=u.dtype, device=u.device)
        for t in range(t_len - first):  # Eq. (1b) exactly, as in kbm_rollout, in fewer ops
            w_m = torch.addcmul(torch.add(a_half[t], w, alpha=1.0 - kb * half), f_half,
                                torch.sign(w), value=-1.0)
            w = torch.addcmul(torch.add(w + a_dt[t], w_m, alpha=-kb * dt), f_dt,
                              torch.sign(w_m), value=-1.0)
            w = torch.clamp(w, min_speed, max_speed, out=out[t])
        v[first + 1:].index_copy_(1, idx, out)
        vm = _midpoint_speed(vs, accel, friction, kb, half)
    ds = delta[:-1]
    dm = torch.lerp(ds, target, ks * half)  # delta + half * Ks (target - delta)
    tan_delta = torch.tan(delta)
    # prefix sums with the initial value as the first term
    tri = _lower_powers(1.0, n, u)
    q[0] = psi0
    torch.mul(vm * torch.tan(dm), inv_l * dt, out=q[1:])
    psi = torch.mm(tri, q)
    psi_m = torch.addcmul(psi[:-1], vs, tan_delta[:-1], value=inv_l * half)
    step = vm * dt
    q[0] = x0
    torch.mul(step, torch.cos(psi_m), out=q[1:])
    x = torch.mm(tri[1:], q)
    q[0] = y0
    torch.mul(step, torch.sin(psi_m), out=q[1:])
    y = torch.mm(tri[1:], q)
    return [x, y, psi, v, delta, tan_delta]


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

    @torch.jit.export
    def rollout(self, state: Tensor, actions: Tensor, pitch: Tensor) -> Tensor:
        """Return (..., T, 5) states of (..., 5) state, (..., T, 2) actions, constant pitch."""
        return kbm_rollout(state, actions, pitch.unsqueeze(-1), self.constants, self.dt,
                           self.gravity, self.max_steer, self.min_speed, self.max_speed)

    def forward(self, state: Tensor, action: Tensor, pitch: Tensor) -> Tensor:
        """Return the (..., 5) state one dt after (..., 5) ``state`` under (..., 2) ``action``."""
        return kbm_step(state, action, pitch, self.constants, self.dt, self.gravity,
                        self.max_steer, self.min_speed, self.max_speed)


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
        self.consts: List[float] = config.constants()

    @torch.jit.export
    def encode(self, state: Tensor, image: Tensor, maps: Tensor) -> Tensor:
        """Return context (B, 1): the pitch theta of the state (informational)."""
        return network_to_kbm(state)[1].unsqueeze(-1)

    @torch.jit.export
    def rollout(self, context: Tensor, state: Tensor, actions: Tensor) -> Tensor:
        """
        Return (K, T, 16) states for state (B, 16), B in {1, K}, and actions (K, T, 2).

        The result is a view of (16, T, K) memory: each state component is one contiguous
        (T, K) block (what the critics read); actions whose K samples are contiguous (as
        MPPI samples them, time-major) are read without a copy.
        """
        check_rollout(context, state, actions)
        x0, pitch, roll = network_to_kbm(state)  # Eq. (2c)
        kbm = self.kbm
        u = actions.permute(2, 1, 0)  # (2, T, K)
        if u.stride(2) != 1:  # the scan reads K-rows; MPPI's samples already have them
            u = u.contiguous()
        x, y, psi, v, delta, tan_delta = kbm_scan(
            x0, u, pitch, self.consts, kbm.dt, kbm.gravity, kbm.max_steer, kbm.min_speed,
            kbm.max_speed)
        return _network_time_major(x, y, psi[1:], v[1:], delta[1:], tan_delta[1:], pitch,
                                   roll, state[:, 2], self.wheelbase).permute(2, 1, 0)

    def forward(self, context: Tensor, state: Tensor, actions: Tensor) -> Tensor:
        """Return ``rollout(context, state, actions)``."""
        return self.rollout(context, state, actions)


def _network_time_major(x: Tensor, y: Tensor, psi: Tensor, v: Tensor, delta: Tensor,
                        tan_delta: Tensor, pitch: Tensor, roll: Tensor, z: Tensor,
                        wheelbase: float) -> Tensor:
    """Return (16, T, K) network states of (T, K) KBM components, as ``kbm_to_network``.

    ``pitch``, ``roll`` and ``z`` are (B,), B in {1, K}: held over the horizon. Each
    component is written once into its (T, K) block.
    """
    cp, sp = torch.cos(pitch), -torch.sin(pitch)  # of the ZYX pitch -theta
    cr, sr = torch.cos(roll), torch.sin(roll)
    cy, sy = torch.cos(psi), torch.sin(psi)
    out = torch.empty((16,) + x.shape, dtype=x.dtype, device=x.device)
    out[0], out[1], out[2], out[9], out[15] = x, y, z, v, delta
    torch.mul(cy, cp, out=out[3])
    torch.mul(sy, cp, out=out[5])
    torch.sub(cy * (sp * sr), sy * cr, out=out[4])
    torch.add(sy * (sp * sr), cy * cr, out=out[6])
    row2 = torch.stack([-sp, cp * sr, cp * cr]).unsqueeze(1)  # R[2, :] (ZYX), (3, 1, B)
    out[7:9] = row2[:2]
    out[10:12] = 0.0
    # w_body = yaw rate v tan(delta) / L (Eq. 1a, about world z) times R[2, :]
    torch.mul(v * tan_delta, row2 * (1.0 / wheelbase), out=out[12:15])
    return out
