"""MPPI over a model file (Williams et al. 2017, information-theoretic MPPI; paper IV).

``MPPI.command(obs, scene)`` encodes the shared state and observations once (NN_OPT, paper
V-C), samples K action sequences around the warm-started nominal, rolls all of them out with
the model file's ``rollout``, scores them with the critics plus the control-cost term, and
moves the nominal by the importance-weighted noise. The chosen plan is validated apart from
producing it. Symbols K, T, nx, nu as in ``piaug_nav.core.control``.
"""

import enum
import math
import time
from typing import Dict, NamedTuple, Optional

import torch
from torch import Tensor
from torch.profiler import record_function

from piaug_nav.core.control import config as cc, critics


class Observation(NamedTuple):
    """Current network state (16,), FPV image (3, H, W) and local maps (C, h, w)."""

    state: Tensor
    image: Tensor
    maps: Tensor


class Validation(enum.Enum):
    """Outcome of checking the chosen plan (Nav2's OptimalTrajectoryValidator)."""

    OK = 0
    NON_FINITE = 1
    OUT_OF_BOUNDS = 2
    LETHAL = 3


class Plan(NamedTuple):
    """The result of one control step: the action to send and what explains it."""

    action: Tensor  # (2,) throttle, steer
    actions: Tensor  # (T, 2) the new nominal sequence
    states: Tensor  # (T, 16) its predicted states
    validation: Validation
    min_cost: float
    mean_cost: float
    effective_sample_size: float
    encode_ms: float
    solve_ms: float
    breakdown: Dict[str, float]
    samples: Optional[Tensor] = None  # (n, T, 16) lowest-cost sampled rollouts, if kept
    sample_costs: Optional[Tensor] = None  # (n,) their costs, ascending


def importance_weights(costs: Tensor, temperature: float) -> Tensor:
    """Return w_k = exp(-(c_k - min c) / lambda) / sum (Williams et al. Eq. 9), stable."""
    return torch.softmax(-(costs - costs.min()) / temperature, dim=0)


def ar1_filter(horizon: int, alpha: float) -> Tensor:
    """
    Return the (T, T) filter F that turns white noise n into AR(1) noise ``F @ n``.

    ``x_0 = n_0, x_i = alpha x_(i-1) + sqrt(1 - alpha^2) n_i``: the marginal variance is kept.
    """
    i = torch.arange(horizon)
    lag = (i[:, None] - i[None, :]).clamp(min=0).double()
    scale = torch.full((horizon,), math.sqrt(1.0 - alpha * alpha), dtype=torch.float64)
    scale[0] = 1.0
    f = torch.where(i[:, None] >= i[None, :], alpha ** lag * scale[None, :],
                    torch.zeros((), dtype=torch.float64))
    return f.float()


@torch.jit.script
def _rate_limit(raw: Tensor, prev: Tensor, rate: Tensor, low: Tensor, high: Tensor) -> Tensor:
    """Clamp each step of time-major (T, 2, K) to [low, high] and to within ``rate``.

    The first step is limited against ``prev``, every later one against its predecessor.
    """
    out = torch.empty(raw.shape, dtype=raw.dtype, device=raw.device)
    r, lo, hi = rate[:, None], low[:, None], high[:, None]
    p = prev[:, None].expand(2, raw.shape[2])
    p = torch.clamp(raw[0], p - r, p + r).clamp_(lo, hi)  # prev may be out of bounds
    out[0] = p
    # with p in bounds, clamping to the bounds first and to the rate after is the same
    inside = raw.clamp(lo, hi)
    for i in range(1, raw.shape[0]):  # min/max: cheaper than clamp with tensor bounds
        p = torch.maximum(torch.minimum(inside[i], p + r), p - r, out=out[i])
    return out


def _ess(weights: Tensor) -> float:
    """Effective sample size 1 / sum(w^2); 0 when the weights are not finite."""
    ess = float(1.0 / (weights ** 2).sum())
    return ess if math.isfinite(ess) else 0.0


class MPPI:
    """Sampling MPPI controller over a model of the model-file contract (DESIGN.md)."""

    def __init__(self, model, cfg: cc.MPPIConfig, costs: cc.CostConfig,
                 validation: cc.ValidationConfig = cc.ValidationConfig(),
                 device: str = 'cpu') -> None:
        critics.check_names(costs)
        self.model, self.cfg, self.costs, self.vcfg = model, cfg, costs, validation
        self.device = torch.device(device)
        self.sigma = torch.tensor(cfg.noise_sigma, device=self.device)
        self.low = torch.tensor([cfg.throttle_limits[0], cfg.steer_limits[0]], device=self.device)
        self.high = torch.tensor([cfg.throttle_limits[1], cfg.steer_limits[1]],
                                 device=self.device)
        self.rate = torch.tensor(cfg.max_rate, device=self.device)
        self.correlation = ar1_filter(cfg.horizon, cfg.noise_alpha).to(self.device)
        # primitive samples 2 .. P + 1 (MPPIConfig.primitives): their steer (T, P) per step
        self.primitive_steers = torch.tensor(cc.primitive_table(cfg),
                                             device=self.device).reshape(-1, cfg.horizon).t()
        # samples 1 .. fixed_samples - 1 are not Gaussian: coast, then the primitives
        self.fixed_samples = 2 + self.primitive_steers.shape[1]
        self.generator = torch.Generator(device=self.device)
        self.keep_samples = 0  # lowest-cost sampled rollouts to return (visualisation)
        self.reset()

    def reset(self) -> None:
        """Forget the warm start and the last command (throttle 0, steer 0); reseed."""
        self.generator.manual_seed(self.cfg.seed)
        self.low[0] = self.cfg.throttle_limits[0]  # no stall floor
        self.nominal = torch.zeros(self.cfg.horizon, 2, device=self.device)
        self.prev_action = torch.zeros(2, device=self.device)

    def command(self, obs: Observation, scene: critics.Scene) -> Plan:
        """Solve one control step; return the plan (its ``action`` is for the vehicle)."""
        t0 = time.perf_counter()
        with torch.no_grad():
            with record_function('mppi.encode'):  # stage labels: piaug bench mppi --stages
                state, context = self._encode(obs)
            encode_ms = 1e3 * (time.perf_counter() - t0)
            for attempt in range(self.cfg.retry_limit + 1):
                costs, breakdown, samples = self._optimize(context, state, scene)
                with record_function('mppi.plan_and_validate'):
                    plan_states = self.rollout(context[:1], state[:1], self.nominal[None])[0]
                    validation = self.validate(plan_states, self.nominal, scene)
                if validation is Validation.OK:
                    break
                self.nominal.zero_()  # retry from scratch: a fresh solve, not a bent old one
            weights = importance_weights(costs, self.cfg.temperature)
        action = self.nominal[0].clone()
        plan = Plan(action, self.nominal.clone(), plan_states, validation,
                    float(costs.min()), float(costs.mean()), _ess(weights),
                    encode_ms, 1e3 * (time.perf_counter() - t0),
                    {k: float(v.mean()) for k, v in breakdown.items()},
                    *(samples if samples is not None else (None, None)))
        self._shift(action)
        return plan

    def rollout(self, context: Tensor, state: Tensor, actions: Tensor) -> Tensor:
        """Return the model file's rollout of ``actions`` (B, T, 2): (B, T, 16), or raise.

        Checked on every call, not only when the file is loaded: a rollout of fewer steps
        than asked would shorten the plan and its lethal check without a word (outside audit
        2026-12-25: a file that passed the load-time probe returned 5 of 20 steps and drove
        on towards a wall).
        """
        states = self.model.rollout(context, state, actions)
        want = (actions.shape[0], actions.shape[1], 16)
        if not isinstance(states, Tensor) or tuple(states.shape) != want \
                or states.dtype != torch.float32:
            got = (f'{tuple(states.shape)} {states.dtype}' if isinstance(states, Tensor)
                   else type(states).__name__)
            raise RuntimeError(f"the model's rollout gave {got}, not {want} float32")
        return states

    def _encode(self, obs: Observation):
        """Return (state (B, 16), context (B, Z)): B = 1 with NN_OPT, else B = K copies."""
        b = 1 if self.cfg.shared_encoding else self.cfg.num_samples
        state = obs.state.to(self.device, torch.float32)[None].expand(b, -1)
        image = obs.image.to(self.device, torch.float32)[None].expand(b, -1, -1, -1)
        maps = obs.maps.to(self.device, torch.float32)[None].expand(b, -1, -1, -1)
        return state, self.model.encode(state, image.contiguous(), maps.contiguous())

    def _optimize(self, context: Tensor, state: Tensor, scene: critics.Scene):
        k, t = self.cfg.num_samples, self.cfg.horizon
        for _ in range(self.cfg.iterations):
            with record_function('mppi.sample'):
                actions, eps = self._sample()
            with record_function('mppi.rollout'):
                states = self.rollout(context, state, actions)  # (K, T, 16)
            breakdown: Dict[str, Tensor] = {}
            costs = critics.evaluate(critics.Rollout(states, actions, self.prev_action), scene,
                                     self.costs, breakdown)
            with record_function('mppi.update'):
                # the (T 2, K) view of the time-major noise: GEMVs below, no copies
                flat = eps.permute(1, 2, 0).reshape(2 * t, k)
                costs = costs + self.control_cost(flat)
                costs = torch.nan_to_num(costs, nan=math.inf)
                if not torch.isfinite(costs).any():
                    break
                weights = importance_weights(costs, self.cfg.temperature)
                self.nominal = self.nominal + torch.mv(flat, weights).view(t, 2)
        samples = None  # (states, costs) of the lowest-cost rollouts, for visualisation
        if self.keep_samples > 0:
            order = torch.argsort(costs)[:self.keep_samples]
            samples = (states[order], costs[order])
        return costs, breakdown, samples

    def control_cost(self, flat: Tensor) -> Tensor:
        """Return the control-cost term (K,) of the (T 2, K) noise view ``flat``.

        Williams et al. 2017's control cost gamma * lambda * sum_t u_t^T Sigma^-1 eps_t (u the
        nominal, eps the applied perturbation) for the Gaussian samples (0, the nominal, and
        ``fixed_samples`` .. K - 1). The samples that are not Gaussian perturbations get no
        term: the coast sample 1 (its eps_throttle = -u_throttle would make the term
        -gamma lambda sum_t u_t^2 / sigma^2, a bonus for coasting: -1.5 at throttle 0.5
        over 50 steps with the defaults) and the primitives 2 .. P + 1 (constant and
        two-segment, ``config.primitive_table``).
        """
        control = torch.mv(flat.t(), (self.nominal / self.sigma ** 2).reshape(-1))
        control[1:self.fixed_samples] = 0.0
        return control.mul_(self.cfg.control_cost * self.cfg.temperature)

    def set_throttle_floor(self, floor: float) -> None:
        """Raise the throttle's lower bound to ``floor`` (the stall watchdog); 0 = the limit.

        Every sample, the coast sample and the primitives included, is clamped to it, and
        the nominal is lifted to it, so the next plan starts from a throttle that moves.
        """
        low = max(float(self.cfg.throttle_limits[0]),
                  min(float(floor), float(self.cfg.throttle_limits[1])))
        self.low[0] = low
        self.nominal[:, 0].clamp_(min=low)

    @property
    def throttle_floor(self) -> float:
        """The throttle's current lower bound."""
        return float(self.low[0])

    def _sample(self):
        """Return K action sequences (K, T, 2) within bounds and rate limits, and their noise.

        Sample 0 is the nominal itself and sample 1 coasts (throttle 0), so a plan that
        keeps or stops the current course is always among the candidates; then the
        primitives (``MPPIConfig.primitives``: constant, then two-segment), if on. Both
        results are views of time-major (T, 2, K) memory: each step's two channels are
        contiguous K-rows.
        """
        k, t = self.cfg.num_samples, self.cfg.horizon
        white = torch.randn(t, 2 * k, generator=self.generator, device=self.device)
        # time-correlated with the same marginal sigma: one (T, T) x (T, 2 K) product
        noise = torch.mm(self.correlation, white).view(t, 2, k).mul_(self.sigma[:, None])
        noise[:, :, 0] = 0.0
        nominal = self.nominal[:, :, None]  # (T, 2, 1)
        raw = noise.add_(nominal)
        raw[:, 0, 1] = 0.0
        n = self.primitive_steers.shape[1]
        raw[:, 0, 2:2 + n] = self.cfg.primitive_throttle
        raw[:, 1, 2:2 + n] = self.primitive_steers
        actions = _rate_limit(raw, self.prev_action, self.rate, self.low, self.high)
        return actions.permute(2, 0, 1), (actions - nominal).permute(2, 0, 1)

    def validate(self, states: Tensor, actions: Tensor, scene: critics.Scene) -> Validation:
        """Check the chosen plan: finite, in bounds, and clear of lethal cells near-term."""
        if not (torch.isfinite(states).all() and torch.isfinite(actions).all()):
            return Validation.NON_FINITE
        if ((actions < self.low - 1e-6) | (actions > self.high + 1e-6)).any():
            return Validation.OUT_OF_BOUNDS
        if scene.costmap is not None and 'costmap' in self.costs.critics:
            near = states[None, :self.vcfg.lethal_check_steps]
            cells = critics.footprint_cells(near, scene.costmap, self.costs.costmap)
            if (cells >= self.costs.costmap.lethal_threshold).any():
                return Validation.LETHAL
        return Validation.OK

    def _shift(self, action: Tensor) -> None:
        """Warm start: drop the executed step, repeat the last one (pytorch_mppi shift)."""
        self.prev_action = action
        self.nominal = torch.cat([self.nominal[1:], self.nominal[-1:]], dim=0)

    def stop(self, action: Optional[Tensor] = None) -> None:
        """Record that the vehicle was sent a stop command (throttle 0, steer kept)."""
        steer = self.prev_action[1] if action is None else action[1]
        self.prev_action = torch.stack([torch.zeros_like(steer), steer])
        self.nominal[:, 0] = 0.0
