"""Identify the extended KBM's constants (Eq. 1) by least squares on multi-step rollouts.

Every sequence is cut into windows of ``horizon`` steps; from each window's first measured
state the KBM (midpoint method, Eq. 2b, with the first state's pitch held over the window:
the rule of the model file, ``evaluate``, MPPI and the L_P labels, docs/conventions.md)
predicts the rest,
and the constants minimise the squared error of all predicted states, each state dimension
scaled by how much it moves over a window (yaw error wrapped). Positive constants are fitted
as logarithms; the steering gain's sign is not trusted (TARTANDRIVE.md §2): both signs are
fitted and the better one is kept. L-BFGS in float64.
"""

import dataclasses
from typing import Dict, Sequence, Tuple

import torch
from torch import Tensor

from piaug_nav.core.dynamics.kbm import CONSTANT_NAMES, kbm_rollout, KBMConfig
from piaug_nav.core.dynamics.rotations import wrap_angle

STATE_NAMES = ('x', 'y', 'psi', 'v', 'delta')


@dataclasses.dataclass(frozen=True)
class KBMFit:
    """The result of :func:`fit_kbm`: fitted config and its error on the fitting windows."""

    config: KBMConfig
    rmse: Dict[str, float]  # per KBM state, over every predicted step of every window
    final_rmse: Dict[str, float]  # per KBM state, at the last step of the windows
    loss: float  # the minimised scaled mean squared error
    steer_sign_flipped: bool  # the fitted steer_gain has the opposite sign of the initial one
    windows: int
    horizon: int


def make_windows(states: Tensor, actions: Tensor, pitch: Tensor, horizon: int, stride: int
                 ) -> Tuple[Tensor, Tensor, Tensor, Tensor]:
    """
    Cut sequences into windows: (x0 (W, 5), actions (W, H, 2), pitch (W, H), targets (W, H, 5)).

    The pitch of a window is its first state's, held over the window (docs/conventions.md).

    :param states: (N, S, 5) measured KBM states
    :param actions: (N, S - 1, 2) or (N, S, 2); action i acts from state i to i + 1
    :param pitch: (N, S) or (N, S - 1) pitch at each state (rad, nose up > 0)
    """
    n, s = states.shape[0], states.shape[1]
    if states.dim() != 3 or states.shape[2] != 5 or actions.shape[:1] != (n,) \
            or actions.shape[1] < s - 1 or pitch.shape[0] != n or pitch.shape[1] < s - 1:
        raise ValueError('need states (N, S, 5), actions (N, S-1, 2), pitch (N, S)')
    if not 1 <= horizon <= s - 1 or stride < 1:
        raise ValueError(f'horizon must be in [1, {s - 1}] and stride >= 1')
    x = states.unfold(1, horizon + 1, stride).permute(0, 1, 3, 2)  # (N, nw, H + 1, 5)
    nw = x.shape[1]
    u = actions[:, :s - 1].unfold(1, horizon, stride)[:, :nw].permute(0, 1, 3, 2)
    th = pitch[:, :s - 1].unfold(1, horizon, stride)[:, :nw, :1].expand(-1, -1, horizon)
    return (x[:, :, 0].reshape(-1, 5), u.reshape(-1, horizon, 2), th.reshape(-1, horizon),
            x[:, :, 1:].reshape(-1, horizon, 5))


def _residuals(predicted: Tensor, targets: Tensor) -> Tensor:
    error = predicted - targets
    return torch.cat([error[..., :2], wrap_angle(error[..., 2:3]), error[..., 3:]], dim=-1)


def _fit_one_sign(data: Tuple[Tensor, Tensor, Tensor, Tensor], init: KBMConfig,
                  fit: Sequence[str], sign: float, scale: Tensor, iterations: int
                  ) -> Tuple[KBMConfig, float]:
    x0, u, th, y = data
    values = dict(zip(CONSTANT_NAMES, init.constants()))
    logs = {name: torch.tensor(max(abs(values[name]), 1e-3), dtype=torch.float64).log()
            .requires_grad_() for name in fit}

    gain_sign = sign if 'steer_gain' in logs else (1.0 if values['steer_gain'] >= 0 else -1.0)

    def constants() -> Tensor:
        c = [logs[n].exp() if n in logs else torch.tensor(abs(values[n]), dtype=torch.float64)
             for n in CONSTANT_NAMES]
        c[-1] = c[-1] * gain_sign  # steer_gain, last in CONSTANT_NAMES
        return torch.stack(c)

    def loss() -> Tensor:
        predicted = kbm_rollout(x0, u, th, constants(), init.dt, init.gravity, init.max_steer,
                                init.min_speed, init.max_speed)
        return (_residuals(predicted, y) / scale).square().mean()

    optimiser = torch.optim.LBFGS(list(logs.values()), lr=1.0, max_iter=iterations,
                                  line_search_fn='strong_wolfe', tolerance_grad=1e-12,
                                  tolerance_change=1e-15, history_size=20)

    def closure() -> Tensor:
        optimiser.zero_grad()
        value = loss()
        value.backward()
        return value
    optimiser.step(closure)
    with torch.no_grad():
        fitted = dict(zip(CONSTANT_NAMES, constants().tolist()))
        return dataclasses.replace(init, **fitted), float(loss())


def fit_kbm(states: Tensor, actions: Tensor, pitch: Tensor, init: KBMConfig = KBMConfig(), *,
            horizon: int = 10, stride: int = 5, fit: Sequence[str] = CONSTANT_NAMES,
            iterations: int = 200) -> KBMFit:
    """
    Fit the constants named in ``fit`` (others stay as in ``init``) to measured sequences.

    :param states: (N, S, 5) KBM states [x, y, psi, v, delta] every dt = ``init.dt``
    :param actions: (N, S - 1, 2) [throttle, steer] commands
    :param pitch: (N, S) pitch (rad, nose up > 0)
    :return: the fit and its RMSE per state (metres, rad, m/s) on the windows
    """
    unknown = set(fit) - set(CONSTANT_NAMES)
    if unknown:
        raise ValueError(f'cannot fit {sorted(unknown)}; choose from {CONSTANT_NAMES}')
    data = make_windows(states.double(), actions.double(), pitch.double(), horizon, stride)
    x0, u, th, y = data
    scale = _residuals(y, x0.unsqueeze(1).expand_as(y)).std(dim=(0, 1)).clamp(min=1e-6)
    init_sign = 1.0 if init.steer_gain >= 0 else -1.0
    signs = (init_sign, -init_sign) if 'steer_gain' in fit else (init_sign,)
    results = [_fit_one_sign(data, init, fit, sign, scale, iterations) for sign in signs]
    config, best = min(results, key=lambda r: r[1])
    with torch.no_grad():
        predicted = kbm_rollout(x0, u, th, torch.tensor(config.constants(), dtype=torch.float64),
                                config.dt, config.gravity, config.max_steer, config.min_speed,
                                config.max_speed)
        error = _residuals(predicted, y)
    rmse = error.square().mean(dim=(0, 1)).sqrt().tolist()
    final = error[:, -1].square().mean(dim=0).sqrt().tolist()
    return KBMFit(config=config, rmse=dict(zip(STATE_NAMES, rmse)),
                  final_rmse=dict(zip(STATE_NAMES, final)), loss=best,
                  steer_sign_flipped=(config.steer_gain >= 0) != (init.steer_gain >= 0),
                  windows=x0.shape[0], horizon=horizon)
