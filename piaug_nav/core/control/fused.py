"""The fused KBM MPPI step: sampling, KBM rollout, critics and update in compiled kernels.

``MPPI`` (``control/mppi.py``) runs one iteration as ~40 tensor passes over (T, K) memory:
AR(1) noise, rate limits, the KBM file's rollout, four critics, the control cost and the
update. For the KBM model file all of that is pointwise over the K samples and sequential
over the T steps, so :class:`FusedKBMStep` writes it as one loop over T of (K,) vectors and
inductor (its C++ backend on CPU, Triton on CUDA) fuses one time step into one kernel that
keeps each sample's state in registers. The numbers are those of the eager step:
the same white noise (drawn eagerly from the controller's generator), the same AR(1) filter
(paper IV, Williams et al. 2017), the same rate limits, the KBM of paper Eq. 1 with the
midpoint method (Eq. 2b, step by step as ``kbm_rollout``; the eager file uses ``kbm_scan``,
the same numbers up to float rounding), the same critics and the same update (Williams et al.
Eq. 9 weights; control cost gamma * lambda * u^T Sigma^-1 eps for the Gaussian samples only:
the coast sample and the turn primitives are not Gaussian perturbations and get none).

The step is compiled ahead of time by AOTInductor (``torch.export`` + inductor, the
ahead-of-time mode of the ``torch.compile`` stack), not by ``torch.compile`` at call time: the
step calls its per-step kernel T = 50 times, and a ``torch.compile``'d function costs 50-150 us
more per call than the same work eager on these CPUs, in TorchDynamo before any kernel runs;
a call through the AOTInductor package's runner costs 10-20 us (``tools/bench_fused_overhead.py``).

:class:`FusedMPPI` is ``MPPI`` with ``_optimize`` replaced; it compiles in a background thread
at construction (node start-up), runs the eager step until the compiled one is ready, and
keeps the eager step as the fallback when compilation fails. The compiled packages (``.pt2``)
are cached on disk (``TORCHINDUCTOR_CACHE_DIR``, by default ``~/.cache/piaug_nav/inductor``),
named by a digest of everything they were compiled from (torch version, this module's and the
critics' source, the configurations, K, T, device), so a later start-up only loads them; an
unreadable package is removed and compiled again. ``make_mppi`` picks the class from
``MPPIConfig.fused``.
"""

import dataclasses
import hashlib
import math
import os
import pathlib
import threading
import time
from typing import Callable, Dict, List, Optional, Tuple

import torch
from torch import Tensor
from torch.profiler import record_function

from piaug_nav.core.control import config as cc, critics
from piaug_nav.core.control.mppi import MPPI
from piaug_nav.core.dynamics.kbm import KBMConfig
from piaug_nav.core.dynamics.state import network_to_kbm

Log = Callable[[str], None]
_DUMMY_GRID = (5, 7)  # warm-up costmap cells: distinct sizes, so both dims stay symbolic
_SOURCES = (pathlib.Path(__file__), pathlib.Path(critics.__file__))  # the code compiled


def cache_dir() -> pathlib.Path:
    """Return the on-disk compile cache: $TORCHINDUCTOR_CACHE_DIR or the user cache dir."""
    env = os.environ.get('TORCHINDUCTOR_CACHE_DIR')
    if env:
        return pathlib.Path(env)
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return pathlib.Path(base) / 'piaug_nav' / 'inductor'


def kbm_config(model) -> Optional[KBMConfig]:
    """Return the KBM constants of a KBM model file (from its metadata), else None."""
    if getattr(model, 'method', '') != 'kbm':
        return None
    meta = getattr(model, 'metadata', {}) or {}
    constants = meta.get('constants') if isinstance(meta, dict) else None
    if not isinstance(constants, dict):
        return KBMConfig()  # files exported with empty metadata use the defaults
    try:
        return KBMConfig(**constants)
    except TypeError:
        return None


N_ROWS = 16  # rows of the per-sample state the fused step carries from one time step on


class FusedKBMStep:
    """
    One MPPI iteration over the KBM as a loop over T of one fused per-step function.

    ``body`` advances every sample by one time step: sample (AR(1) noise already filtered,
    the nominal, coast and primitives, the rate limits of ``mppi._rate_limit``), the KBM of
    paper Eq. 1 by one midpoint step (Eq. 2b, ``kbm._midpoint``), and the running parts of
    the critics (``critics._progress`` one step at a time, the footprint cells, speed,
    smoothness) and of the control cost. It reads and returns a (16, K) state: rows x, y,
    psi, v, delta, throttle, steer, pursued waypoint, summed distance, speed cost, squared
    throttle and steer changes, control cost, footprint cells, heading cos and sin.
    ``finish`` adds the cost-to-go, weighs the critics (Nav2's ``(weight * cost) ** power``),
    the control cost (Gaussian samples only) and moves the nominal (Williams et al. Eq. 9).
    Both are compiled separately (``compile_parts``): one step's graph compiles in seconds where
    the T-step unrolled loop took minutes. Configuration values are compile-time constants;
    the costmap's size is the one dynamic shape.
    """

    def __init__(self, cfg: cc.MPPIConfig, costs: cc.CostConfig, kbm: KBMConfig,
                 device: torch.device) -> None:
        self.cfg, self.costs, self.kbm = cfg, costs, kbm
        k = cfg.num_samples
        table = cc.primitive_table(cfg)  # (P, T): each primitive's steer per step
        n_prim = len(table)
        idx = torch.arange(k, device=device)
        prim = (idx >= 2) & (idx < 2 + n_prim)
        # per-sample kinds: noisy (all but the nominal, sample 0), coast (sample 1), primitive,
        # the primitive's steer (0 here; per step in step_kinds), Gaussian (control cost)
        self.kinds = torch.stack([(idx != 0).float(), (idx == 1).float(), prim.float(),
                                  torch.zeros(k, device=device),
                                  (~((idx == 1) | prim)).float()])
        self.step_kinds = self.kinds[None].repeat(cfg.horizon, 1, 1)  # (T, 5, K)
        if n_prim:
            self.step_kinds[:, 3, 2:2 + n_prim] = torch.tensor(table, device=device).t()
        self.first = torch.ones((), device=device)
        self.later = torch.zeros((), device=device)
        self.use_costmap = 'costmap' in costs.critics
        self.body: Callable = self._body
        self.finish: Callable = self._finish

    def compile_parts(self, inputs: Tuple[Tensor, ...], log: Log) -> Dict[str, str]:
        """
        Replace ``body`` and ``finish`` by AOTInductor packages; return where each came from.

        ``inputs`` are example inputs of ``__call__`` (their shapes are compiled in, but the
        costmap's). A package in the cache (``cache_dir``) with the same digest is loaded;
        one that cannot be loaded is removed and compiled again.
        """
        white, _, nominal, prev, x0, trig, wps, radius, count, remaining, lookup, grid, \
            bounds = inputs
        k, t_len = self.cfg.num_samples, self.cfg.horizon
        st = self._initial(x0, prev)
        body_args = (st, white.new_zeros(2, k), nominal[0], self.first, self.kinds, trig, wps,
                     radius, count, lookup, grid, bounds)
        rows, cols = torch.export.Dim('rows', min=3), torch.export.Dim('cols', min=3)
        body_dynamic = (tuple([None] * 9 + [{0: rows, 1: cols}, None, None]),)  # forward(*args)
        run_body, origin_body = self._package('body', _Part(self._body), body_args,
                                              body_dynamic, log)
        finish_args = (st, white.new_zeros(t_len, 2, k), nominal, self.kinds, wps, count,
                       remaining)
        run_finish, origin_finish = self._package('finish', _Part(self._finish_flat),
                                                  finish_args, None, log)
        self.body = lambda *args: run_body(*args)[0]

        def finish(*args):
            new, total, finite, *parts = run_finish(*args)
            return new, total, finite, tuple(parts)
        self.finish = finish
        return {'body': origin_body, 'finish': origin_finish}

    def _digest(self, part: str, args: Tuple[Tensor, ...]) -> str:
        """Return a digest of everything a compiled part depends on."""
        h = hashlib.sha256()
        for source in _SOURCES:
            h.update(source.read_bytes())
        shapes = [(tuple(a.shape), str(a.dtype), str(a.device)) for a in args]
        # the fields the compiled parts never read: a run with another seed reuses a package
        cfg = dataclasses.replace(self.cfg, seed=0, iterations=1, retry_limit=0, fused=True,
                                  shared_encoding=True)
        h.update(repr((torch.__version__, part, cfg, self.costs, self.kbm, shapes)).encode())
        return h.hexdigest()[:24]

    def _package(self, part: str, module: torch.nn.Module, args: Tuple[Tensor, ...],
                 dynamic, log: Log) -> Tuple[Callable[..., List[Tensor]], str]:
        """Return (runner, 'cache' | 'compiled') of one part, compiled or from the cache."""
        path = cache_dir() / f'fused_kbm_{part}_{self._digest(part, args)}.pt2'
        if path.is_file():
            try:
                return _load_package(path), 'cache'
            except Exception as exc:  # truncated, corrupt, another format: compile again
                log(f'MPPI step: cached {path.name} unreadable ({type(exc).__name__}), '
                    f'compiling it again')
                path.unlink(missing_ok=True)
        program = torch.export.export(module, args, dynamic_shapes=dynamic)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f'{path.stem}.{os.getpid()}.{threading.get_ident()}.tmp.pt2')
        try:  # written aside and renamed: a node starting meanwhile never loads half a file
            torch._inductor.aoti_compile_and_package(program, package_path=str(tmp))
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        return _load_package(path), 'compiled'

    def _initial(self, x0: Tensor, prev: Tensor) -> Tensor:
        """Return the (16, K) state before the first step: x0 and the last command sent."""
        st = x0.new_zeros(N_ROWS, self.cfg.num_samples)
        st[:5] = x0[:, None]
        st[5:7] = prev[:, None]
        return st

    def __call__(self, white: Tensor, filt: Tensor, nominal: Tensor, prev: Tensor, x0: Tensor,
                 trig: Tensor, wps: Tensor, radius: Tensor, count: Tensor, remaining: Tensor,
                 lookup: Tensor, grid: Tensor, bounds: Tensor):
        """
        Return (nominal', costs, finite, actions, breakdown) of one iteration.

        Inputs: white (T, 2K) standard normal, filt (T, T) the AR(1) filter (``ar1_filter``),
        nominal (T, 2), prev (2,) last command sent, x0 (5,) KBM state, trig (2,) (sin, cos)
        of the pitch theta, wps (L, 2) and radius (L,) the next waypoints padded to L =
        lookahead, count () the real number of them, remaining (L,) the path length after
        each, lookup (H + 2, W + 2) the footprint cost grid (``critics.footprint_grid``),
        grid (3,) origin x, y and 1 / resolution, bounds (3, 2) the rows low and high of the
        actions (throttle, steer) (``MPPI.low`` and ``high``: the stall watchdog's throttle
        floor moves the low throttle at run time) and the speed critic's (target, limit)
        (``critics.speed_targets``: the missed-goal watchdog lowers them), inputs rather than
        constants because they change while the controller runs. Outputs: the
        new nominal (T, 2), costs (K,), whether any cost is finite (), the sampled actions
        (T, 2, K) and the critics' weighted costs (K,) in ``costs.critics`` order.
        """
        t_len, k = self.cfg.horizon, self.cfg.num_samples
        # AR(1) noise with the marginal sigma: one (T, T) x (T, 2 K) product (MPPI._sample)
        noise = torch.mm(filt, white).view(t_len, 2, k)
        st = self._initial(x0, prev)
        acts = []
        for t in range(t_len):
            st = self.body(st, noise[t], nominal[t], self.first if t == 0 else self.later,
                           self.step_kinds[t], trig, wps, radius, count, lookup, grid, bounds)
            acts.append(st[5:7])
        actions = torch.stack(acts)  # (T, 2, K)
        new, total, finite, parts = self.finish(st, actions, nominal, self.kinds, wps, count,
                                                remaining)
        return new, total, finite, actions, parts

    def _body(self, st: Tensor, noise: Tensor, nom: Tensor, first: Tensor, kinds: Tensor,
              trig: Tensor, wps: Tensor, radius: Tensor, count: Tensor, lookup: Tensor,
              grid: Tensor, bounds: Tensor) -> Tensor:
        cfg, kbm, costs = self.cfg, self.kbm, self.costs
        sig, rate = cfg.noise_sigma, cfg.max_rate
        low, high = bounds[0], bounds[1]  # (throttle, steer) each
        x, y, psi, v, delta, p_thr, p_str, pursued, running, speed, du_thr, du_str, control, \
            cells, c, s = st.unbind(0)
        keep, coast, prim, prim_steer = kinds[0] > 0.5, kinds[1] > 0.5, kinds[2] > 0.5, kinds[3]
        nom_thr, nom_str = nom[0], nom[1]
        raw_thr = torch.where(keep, noise[0] * sig[0], 0.0) + nom_thr
        raw_str = torch.where(keep, noise[1] * sig[1], 0.0) + nom_str
        raw_thr = torch.where(prim, cfg.primitive_throttle, torch.where(coast, 0.0, raw_thr))
        raw_str = torch.where(prim, prim_steer, raw_str)
        # rate limits (mppi._rate_limit): the first step against prev, later ones chained
        is_first = first > 0.5
        a_thr = torch.where(
            is_first,
            torch.clamp(torch.clamp(raw_thr, p_thr - rate[0], p_thr + rate[0]), low[0], high[0]),
            torch.maximum(torch.minimum(raw_thr.clamp(low[0], high[0]), p_thr + rate[0]),
                          p_thr - rate[0]))
        a_str = torch.where(
            is_first,
            torch.clamp(torch.clamp(raw_str, p_str - rate[1], p_str + rate[1]), low[1], high[1]),
            torch.maximum(torch.minimum(raw_str.clamp(low[1], high[1]), p_str + rate[1]),
                          p_str - rate[1]))
        du_thr = du_thr + (a_thr - p_thr) * (a_thr - p_thr)
        du_str = du_str + (a_str - p_str) * (a_str - p_str)
        # Williams et al. control cost u^T Sigma^-1 eps, eps = action - nominal
        control = (control + (a_thr - nom_thr) * (nom_thr / (sig[0] * sig[0]))
                   + (a_str - nom_str) * (nom_str / (sig[1] * sig[1])))
        # KBM, paper Eq. 1, one midpoint step (Eq. 2b) with the limits after it (_midpoint)
        inv_l, kb, ks, dt = 1.0 / kbm.wheelbase, kbm.k_brake, kbm.k_steer, kbm.dt
        half = 0.5 * dt
        steer_limit = min(abs(kbm.steer_gain), kbm.max_steer)
        sin_p, cos_p = trig[0], trig[1]
        accel = kbm.k_throttle * a_thr.clamp(0.0, 1.0) - (kbm.k_gravity * kbm.gravity) * sin_p
        friction = kbm.k_friction * cos_p
        target = (a_str * kbm.steer_gain).clamp(-steer_limit, steer_limit)
        dv = accel - kb * v - friction * torch.sign(v)  # Eq. (1b)
        dpsi, dd = v * torch.tan(delta) * inv_l, ks * (target - delta)  # Eq. (1a), (1c)
        psi_m, v_m, delta_m = psi + dpsi * half, v + dv * half, delta + dd * half
        dx, dy = v_m * torch.cos(psi_m), v_m * torch.sin(psi_m)
        dv = accel - kb * v_m - friction * torch.sign(v_m)
        dpsi, dd = v_m * torch.tan(delta_m) * inv_l, ks * (target - delta_m)
        x, y, psi = x + dx * dt, y + dy * dt, psi + dpsi * dt
        v = torch.clamp(v + dv * dt, kbm.min_speed, kbm.max_speed)
        delta = torch.clamp(delta + dd * dt, -kbm.max_steer, kbm.max_steer)
        # heading of the network state: (r00, r10) = (cos, sin)(psi) cos(theta), unit
        r00, r10 = torch.cos(psi) * cos_p, torch.sin(psi) * cos_p
        inv = torch.rsqrt((r00 * r00 + r10 * r10).clamp_min(1e-18))
        c, s = r00 * inv, r10 * inv
        names = costs.critics
        if 'waypoints' in names:  # critics._progress, one step at a time
            j = pursued.long().clamp(max=wps.shape[0] - 1)
            ddx, ddy = x - wps[:, 0][j], y - wps[:, 1][j]
            d = torch.sqrt(ddx * ddx + ddy * ddy)
            active = pursued < count
            running = running + torch.where(active, d, 0.0)
            pursued = pursued + (active & (d < radius[j])).float()
        if 'speed' in names:
            scfg = costs.speed
            over = torch.relu(v.abs() - bounds[2, 1])
            err = v - bounds[2, 0]
            speed = speed + (scfg.target_weight * err * err + scfg.limit_weight * over * over)
        if self.use_costmap:  # critics._cell_index + costmap_cost
            w_cells, h_cells = lookup.shape[1] - 2, lookup.shape[0] - 2
            flat = lookup.reshape(-1)
            gx = torch.nan_to_num((x - grid[0]) * grid[2] + 1.0, 0.0)
            gy = torch.nan_to_num((y - grid[1]) * grid[2] + 1.0, 0.0)
            cn, sn = torch.nan_to_num(c, 0.0), torch.nan_to_num(s, 0.0)
            for off in costs.costmap.footprint_x:
                col = (gx + cn * (off * grid[2])).clamp(0.0, w_cells + 1.0).to(torch.int64)
                row = (gy + sn * (off * grid[2])).clamp(0.0, h_cells + 1.0).to(torch.int64)
                cells = cells + flat[row * (w_cells + 2) + col]
        return torch.stack([x, y, psi, v, delta, a_thr, a_str, pursued, running, speed, du_thr,
                            du_str, control, cells, c, s])

    def _finish(self, st: Tensor, actions: Tensor, nominal: Tensor, kinds: Tensor, wps: Tensor,
                count: Tensor, remaining: Tensor):
        cfg, costs = self.cfg, self.costs
        t_len, k = cfg.horizon, cfg.num_samples
        x, y, _, _, _, _, _, pursued, running, speed, du_thr, du_str, control, cells, c, s = \
            st.unbind(0)
        out: Dict[str, Tensor] = {}
        if 'waypoints' in costs.critics:
            wcfg = costs.waypoints
            j = pursued.long().clamp(max=wps.shape[0] - 1)
            gx, gy = wps[:, 0][j], wps[:, 1][j]
            if wcfg.turning_radius > 0:
                final = critics.dubins_to_point(x, y, c, s, gx, gy, wcfg.turning_radius)
            else:
                final = torch.sqrt((x - gx) * (x - gx) + (y - gy) * (y - gy))
            to_go = torch.where(pursued < count, final + remaining[j], 0.0)
            out['waypoints'] = to_go + wcfg.running_weight * running / t_len
        out['costmap'] = cells
        out['speed'] = speed / t_len
        out['smoothness'] = costs.smoothness.throttle * du_thr + costs.smoothness.steer * du_str
        total = torch.zeros_like(running)
        breakdown = []
        for name in costs.critics:
            ccfg = getattr(costs, name)
            cost = (ccfg.weight * out[name]).pow(ccfg.power)
            breakdown.append(cost)
            total = total + cost
        gamma_lambda = cfg.control_cost * cfg.temperature
        total = total + gamma_lambda * torch.where(kinds[4] > 0.5, control, 0.0)
        total = torch.nan_to_num(total, nan=math.inf)
        finite = torch.isfinite(total).any()
        weights = torch.softmax(-(total - total.min()) / cfg.temperature, dim=0)  # Eq. 9
        update = torch.mv((actions - nominal[:, :, None]).reshape(2 * t_len, k), weights)
        new = torch.where(finite, nominal + update.view(t_len, 2), nominal)
        return new, total, finite, tuple(breakdown)

    def _finish_flat(self, *args: Tensor) -> Tuple[Tensor, ...]:
        new, total, finite, parts = self._finish(*args)
        return (new, total, finite) + parts


class _Part(torch.nn.Module):
    """A step part as the module ``torch.export`` takes (its inputs are all tensors)."""

    def __init__(self, fn: Callable) -> None:
        super().__init__()
        self.fn = fn

    def forward(self, *args: Tensor):
        return self.fn(*args)


def _load_package(path: pathlib.Path) -> Callable[..., List[Tensor]]:
    """Return a runner of an AOTInductor package: flat tensors in, a list of tensors out."""
    model = torch._inductor.aoti_load_package(str(path))
    run = getattr(getattr(model, 'loader', None), 'run', None)
    if run is None:  # the public call: it flattens its inputs and outputs on every call
        return lambda *args: torch.utils._pytree.tree_leaves(model(*args))
    return lambda *args: run(list(args))  # the runner itself: 10-19 us a call, not 52-86


class FusedMPPI(MPPI):
    """MPPI whose iteration is the fused KBM step for KBM model files (module docstring)."""

    def __init__(self, model, cfg: cc.MPPIConfig, costs: cc.CostConfig,
                 validation: cc.ValidationConfig = cc.ValidationConfig(),
                 device: str = 'cpu', log: Optional[Log] = None, background: bool = True,
                 compiled: bool = True) -> None:
        super().__init__(model, cfg, costs, validation, device)
        self.log = log or (lambda text: None)
        self.kbm = kbm_config(model)
        self.step_fn: Optional[Callable] = None
        self.compiled: Optional[Callable] = None
        self.state = 'eager'  # eager | compiling | compiled | fused (uncompiled) | failed
        self.reason = ''
        self.compile_s = math.nan
        self._thread: Optional[threading.Thread] = None
        if self.kbm is None:
            self.reason = f'model method {getattr(model, "method", "?")!r} is not kbm'
            self.log(f'MPPI step: eager ({self.reason})')
            return
        self.step_fn = FusedKBMStep(cfg, costs, self.kbm, self.device)
        if not compiled:
            self.state = 'fused'
            self.log('MPPI step: fused, uncompiled (hand-fused loop, eager tensors)')
            return
        self.state = 'compiling'
        if background:
            self._thread = threading.Thread(target=self._warm_up, name='mppi-compile',
                                            daemon=True)
            self._thread.start()
        else:
            self._warm_up()

    @property
    def warming_up(self) -> bool:
        """True while the compiled step is being built (the eager step runs meanwhile)."""
        return self.state == 'compiling'

    def wait(self, timeout: Optional[float] = None) -> bool:
        """Wait for the background compilation; return True when it has finished."""
        if self._thread is not None:
            self._thread.join(timeout)
            return not self._thread.is_alive()
        return True

    def _warm_up(self) -> None:
        """Compile the step and run it once on inputs of the real shapes; time it."""
        t0 = time.perf_counter()
        try:
            os.environ.setdefault('TORCHINDUCTOR_CACHE_DIR', str(cache_dir()))
            # compile in this thread, no worker pool (2 shared cores; safe off the main thread)
            os.environ.setdefault('TORCHINDUCTOR_COMPILE_THREADS', '1')
            fn = FusedKBMStep(self.cfg, self.costs, self.kbm, self.device)
            with torch.no_grad():
                inputs = self._dummy_inputs()
                origin = fn.compile_parts(inputs, self.log)
                fn(*inputs)
            self.compiled = fn
            self.compile_s = time.perf_counter() - t0
            self.state = 'compiled'
            how = ('loaded from the cache' if set(origin.values()) == {'cache'} else
                   'compiled by AOTInductor (torch.export + inductor)')
            self.log(f'MPPI step: fused KBM step {how} in {self.compile_s:.1f} s, cache '
                     f'{cache_dir()}')
        except Exception as exc:  # no compiler, inductor error, ...: the eager step stays
            self.compile_s = time.perf_counter() - t0
            self.reason = f'{type(exc).__name__}: {str(exc).strip().splitlines()[0][:200]}' \
                if str(exc).strip() else type(exc).__name__
            self.state = 'failed'
            self.log(f'MPPI step: eager (fused step compilation failed: {self.reason})')

    def _dummy_inputs(self) -> Tuple[Tensor, ...]:
        t, k, dev = self.cfg.horizon, self.cfg.num_samples, self.device
        lookahead = self.costs.waypoints.lookahead
        lookup = torch.zeros(_DUMMY_GRID[0] + 2, _DUMMY_GRID[1] + 2, device=dev)
        return (torch.randn(t, 2 * k, device=dev), self.correlation, torch.zeros(t, 2, device=dev),
                torch.zeros(2, device=dev), torch.zeros(5, device=dev),
                torch.tensor([0.0, 1.0], device=dev), torch.zeros(lookahead, 2, device=dev),
                torch.ones(lookahead, device=dev), torch.tensor(1, device=dev),
                torch.zeros(lookahead, device=dev), lookup,
                torch.tensor([0.0, 0.0, 1.0], device=dev), self._bounds(math.inf))

    def _bounds(self, speed_limit: float) -> Tensor:
        """Return the step's (3, 2) bounds: action low, high, speed (target, limit) now.

        The low throttle includes the stall floor; the speeds are capped by ``speed_limit``.
        """
        speeds = critics.speed_targets(self.costs.speed, speed_limit)
        return torch.stack([self.low, self.high, torch.tensor(speeds, device=self.device)])

    def _scene_inputs(self, state: Tensor, scene: critics.Scene) -> Tuple[Tensor, ...]:
        """Return the step's state and scene inputs (x0 .. grid) from a Scene."""
        dev = self.device
        x0, pitch, _ = network_to_kbm(state[:1].float())
        trig = torch.stack([torch.sin(pitch[0]), torch.cos(pitch[0])])
        lookahead = self.costs.waypoints.lookahead
        wps = scene.waypoints[:lookahead].to(dev, torch.float32)
        radius = scene.radius[:lookahead].to(dev, torch.float32)
        m = wps.shape[0]
        legs = torch.cat([(wps[1:] - wps[:-1]).norm(dim=-1), wps.new_zeros(1)])
        remaining = legs.flip(0).cumsum(0).flip(0)
        pad = lookahead - m
        if pad > 0:  # padded to the lookahead: one compiled shape for every mission stage
            wps = torch.cat([wps, wps[-1:].expand(pad, 2)])
            radius = torch.cat([radius, radius[-1:].expand(pad)])
            remaining = torch.cat([remaining, remaining.new_zeros(pad)])
        grid = scene.costmap
        if grid is not None and 'costmap' in self.costs.critics:
            lookup = critics.footprint_grid(grid, self.costs.costmap, cost=True)
            origin = grid.origin.tolist()
            geo = torch.tensor([origin[0], origin[1], 1.0 / grid.resolution], device=dev)
        else:  # no costmap: every cell costs 0
            lookup = torch.zeros(_DUMMY_GRID[0] + 2, _DUMMY_GRID[1] + 2, device=dev)
            geo = torch.tensor([0.0, 0.0, 1.0], device=dev)
        return (x0[0], trig, wps, radius, torch.tensor(m, device=dev), remaining, lookup, geo)

    def _optimize(self, context: Tensor, state: Tensor, scene: critics.Scene):
        fn = self.compiled if self.state == 'compiled' else (
            self.step_fn if self.state == 'fused' else None)
        if fn is None:
            return super()._optimize(context, state, scene)
        k, t = self.cfg.num_samples, self.cfg.horizon
        inputs = self._scene_inputs(state, scene) + (self._bounds(scene.speed_limit),)
        for _ in range(self.cfg.iterations):
            with record_function('mppi.sample'):
                white = torch.randn(t, 2 * k, generator=self.generator, device=self.device)
            with record_function('mppi.fused_step'):
                new, costs, finite, actions, parts = fn(white, self.correlation, self.nominal,
                                                        self.prev_action, *inputs)
            if not bool(finite):
                break
            self.nominal = new
        breakdown = dict(zip(self.costs.critics, parts))
        samples = None
        if self.keep_samples > 0:  # the few published rollouts, from the model file itself
            best = torch.argsort(costs)[:self.keep_samples]
            chosen = actions.permute(2, 0, 1).index_select(0, best)
            samples = self.rollout(context[:1], state[:1], chosen)
        return costs, breakdown, samples


def make_mppi(model, cfg: cc.MPPIConfig, costs: cc.CostConfig,
              validation: cc.ValidationConfig = cc.ValidationConfig(), device: str = 'cpu',
              log: Optional[Log] = None) -> MPPI:
    """Return the controller's MPPI: ``FusedMPPI`` when ``cfg.fused`` is on, else ``MPPI``."""
    if getattr(cfg, 'fused', False):
        return FusedMPPI(model, cfg, costs, validation, device, log=log)
    if log is not None:
        log('MPPI step: eager (mppi.fused is off)')
    return MPPI(model, cfg, costs, validation, device)
