"""MPPI benchmark (paper Table 2 for the whole optimizer step) against pytorch_mppi 0.9.1.

One row per (device, K, case); each time is the median of one ``command`` call per repeat
after warm-up, the cases of each target called round-robin (``bench.common.median_times``;
``GROUPS``: the KBM pair apart from the network cases); memory is the
peak allocated by PyTorch during one call (``bench.common.peak_memory``). T = 50 by default.
- KBM: our ``MPPI.command`` (1 iteration) over the KBM model file with the lab constants;
- KBM fused: the same through ``FusedMPPI`` (``control/fused.py``, ``mppi.fused``): the
  fused step compiled by AOTInductor before timing (its cold start is the row's
  ``cold_start_s``; a rerun loads the packages from the disk cache); off with ``--no-fused``;
- pytorch_mppi: ``pytorch_mppi.MPPI.command`` over the same compiled KBM step (the KBM file's
  TorchScript ``KinematicBicycle``, called once per horizon step as pytorch_mppi does) and a
  comparable running cost per step (distance to the next waypoint, the same footprint circles
  looked up in the same costmap grid, built once per command as ours is, the same speed
  terms), same K, T, noise, temperature and bounds;
- PIAug NN_OPT: our ``command`` over the network file, one encoding for all K samples;
- PIAug NN_OPT int8: NN_OPT over the same network exported with dynamic int8 quantisation
  (``piaug export --precision int8``; CPU only);
- PIAug NN: the same with K encodings of repeated inputs (skipped above ``--nn-max-k``);
- PIAug rollout: the network file's ``rollout`` alone (shared context, K x T actions), the
  floor that NN_OPT's whole step is compared with.
The network's weights do not change its cost: ``--model`` (default models/piaug.pt when it
exists; re-exported with the current code first, as ``piaug export --from`` does) or an
untrained PIAugNet with a fixed seed. Targets at K = 2048 (or the largest K run):
KBM fused step <= 0.25 x pytorch_mppi's; PIAug NN_OPT step <= 1.3 x the rollout alone.
``--fit-ms`` (default 80: the 100 ms tick less 20 ms for the node) also searches, for KBM
(eager, or fused with ``--fit-fused``), PIAug NN_OPT and PIAug NN_OPT int8, the largest K (a
multiple of 64) whose median step fits: doubling from 64, then bisection (``fit`` in the
JSON; 0 = off).
"""

import argparse
import math
import os
import sys
import tempfile
from typing import Any, Callable, Dict, List, Tuple

from piaug_nav.core.control.config import MAX_SAMPLES, MPPIConfig, primitive_table
from piaug_nav.tools.commands import argtypes

CASES = ('KBM', 'KBM fused', 'pytorch_mppi', 'PIAug NN_OPT', 'PIAug NN_OPT int8', 'PIAug NN',
         'PIAug rollout')
# timed round-robin within a group only: the network cases' ~250 MB working set would
# otherwise evict the KBM cases' caches before every call (the vehicle runs one model)
GROUPS = (('KBM', 'KBM fused', 'pytorch_mppi'),
          ('PIAug NN_OPT', 'PIAug NN_OPT int8', 'PIAug rollout', 'PIAug NN'))
MIN_K = 2 + len(primitive_table(MPPIConfig()))  # the nominal, the coast, the primitives
STAGED = ('KBM', 'PIAug NN_OPT')  # cases whose steps --stages breaks down (record_function)
TARGETS = (  # name, numerator case, denominator case, limit on numerator / denominator
    ('KBM fused step / pytorch_mppi step', 'KBM fused', 'pytorch_mppi', 0.25),
    ('KBM step / pytorch_mppi step', 'KBM', 'pytorch_mppi', 0.25),
    ('PIAug NN_OPT step / PIAug rollout', 'PIAug NN_OPT', 'PIAug rollout', 1.3),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the benchmark options."""
    parser.add_argument('--K', type=argtypes.integer(MIN_K, MAX_SAMPLES), nargs='+',
                        default=[1024, 2048, 4096],
                        help='numbers of samples (default 1024 2048 4096)')
    parser.add_argument('--T', type=argtypes.integer(1, 10000), default=50,
                        help='horizon in steps (default 50)')
    parser.add_argument('--device', choices=('auto', 'cpu', 'cuda'), default='auto',
                        help='auto = cpu, and cuda too when available')
    parser.add_argument('--model', default='', help='network model file (default: '
                        'models/piaug.pt if present, else an untrained PIAugNet)')
    parser.add_argument('--nn-max-k', type=argtypes.samples, default=2048,
                        help='largest K for the unoptimised NN case (K image encodings)')
    parser.add_argument('--repeats', type=argtypes.integer(1, 100000), default=5,
                        help='timed calls per case')
    parser.add_argument('--warmup', type=argtypes.integer(0, 100000), default=2,
                        help='untimed calls per case')
    parser.add_argument('--quick', action='store_true',
                        help='K 64 128, T 10, 2 repeats, 1 warm-up, no fused case, fit up to '
                             'K 128 (for tests)')
    parser.add_argument('--stages', type=argtypes.integer(0, 100000), default=10, metavar='N',
                        help='profile N steps of the KBM and NN_OPT cases at the target K and '
                             'report the time of each stage (0 = off; default 10)')
    parser.add_argument('--no-fused', action='store_true',
                        help='skip the KBM fused case (it compiles once per process)')
    parser.add_argument('--fit-ms', type=argtypes.nonnegative, default=80.0, metavar='MS',
                        help='search the largest K whose step fits MS ms (0 = off; default 80)')
    parser.add_argument('--fit-fused', action='store_true',
                        help='fit the KBM fused step instead of the eager one (it compiles '
                             'again for the second K: minutes on a loaded CPU)')
    parser.add_argument('--fit-max-k', type=argtypes.integer(64, MAX_SAMPLES), default=65536,
                        help='upper end of the --fit-ms search, which steps by 64 (default '
                             '65536)')
    parser.add_argument('--json', default='', metavar='PATH', help='also write the results')


def _models(tmp: str, device: str, model_path: str) -> Dict[str, Any]:
    import torch

    from piaug_nav.core import paths
    from piaug_nav.core.dynamics.kbm import KBMModelFile
    from piaug_nav.core.dynamics.modelfile import export_model, load_model
    from piaug_nav.core.dynamics.network import PIAugNet
    export_model(KBMModelFile(), f'{tmp}/kbm.pt', dt=0.1, method='kbm', model_name='kbm',
                 metadata={})
    path = model_path or str(paths.models_dir() / 'piaug.pt')
    if model_path or paths.resolve(path).is_file():
        # re-exported with the current code (piaug export --from): an older file carries
        # the rollout code it was exported with
        from piaug_nav.tools.commands.export import _from_file
        fp32, dt, method, meta = _from_file(str(paths.resolve(path)), '--model')
        name = load_model(paths.resolve(path)).model_name
    else:
        torch.manual_seed(0)
        fp32, dt, method, name = PIAugNet().eval(), 0.1, 'piaug', 'untrained'
        meta = fp32.describe()
    export_model(fp32, f'{tmp}/nn.pt', dt=dt, method=method, model_name=name, metadata=meta)
    models = {'kbm': load_model(f'{tmp}/kbm.pt', device),
              'net': load_model(f'{tmp}/nn.pt', device)}
    if device == 'cpu':  # dynamic int8: CPU kernels only
        from piaug_nav.core.dynamics.network import QuantizedPIAugNet
        export_model(QuantizedPIAugNet(fp32), f'{tmp}/nn_int8.pt', dt=dt, method=method,
                     model_name=f'{name}_int8', metadata={**meta, 'precision': 'int8'})
        models['net_int8'] = load_model(f'{tmp}/nn_int8.pt', device)
    return models


def _scene(device: str):
    import torch

    from piaug_nav.core.control.critics import CostGrid, Scene
    cells = torch.zeros(200, 200)
    cells[90:110, 150:160] = 100.0  # a lethal block 25 m ahead, off to the side of the route
    grid = CostGrid(cells.to(device), torch.tensor([-50.0, -50.0], device=device), 0.5)
    wps = torch.tensor([[10.0, 0.0], [20.0, 5.0], [30.0, 5.0], [40.0, 0.0]], device=device)
    return Scene(wps, torch.full((4,), 4.0, device=device), grid)


def _observation(device: str):
    from piaug_nav.core.control.mppi import Observation
    from piaug_nav.core.dynamics.modelfile import probe_inputs
    p = probe_inputs(device)
    return Observation(p['state'][0], p['image'][0], p['maps'][0])


def _ours(model, k: int, t: int, scene, obs, device: str, shared: bool = True,
          fused: bool = False) -> Callable:
    from piaug_nav.core.control import config as cc
    from piaug_nav.core.control.fused import FusedMPPI
    from piaug_nav.core.control.mppi import MPPI
    cfg = cc.MPPIConfig(num_samples=k, horizon=t, shared_encoding=shared)
    if fused:
        mppi = FusedMPPI(model, cfg, cc.CostConfig(), device=device, background=False,
                         log=lambda text: print(f'  K={k} {text}', file=sys.stderr))
        if mppi.state != 'compiled':
            raise RuntimeError(f'fused step did not compile: {mppi.reason}')
        fn = lambda: mppi.command(obs, scene)  # noqa: E731
        fn.cold_start_s = mppi.compile_s
        return fn
    mppi = MPPI(model, cfg, cc.CostConfig(), device=device)
    return lambda: mppi.command(obs, scene)


def _pytorch_mppi(k: int, t: int, scene, obs, device: str) -> Callable:
    """pytorch_mppi over the compiled KBM step with a comparable per-step running cost."""
    import torch
    from pytorch_mppi import MPPI as TorchMPPI

    from piaug_nav.core.control import config as cc, critics
    from piaug_nav.core.dynamics.kbm import KinematicBicycle
    from piaug_nav.core.dynamics.state import network_to_kbm
    cfg, costs = cc.MPPIConfig(num_samples=k, horizon=t), cc.CostConfig()
    kbm = torch.jit.script(KinematicBicycle()).to(device)
    x0, pitch, _ = network_to_kbm(obs.state[None].to(device))
    pitch_k = pitch.expand(k).contiguous()
    goal, speed, cm = scene.waypoints[0], costs.speed, costs.costmap
    # the footprint cost grid is built once per command, as our critic does
    per_cell = critics._cell_costs(scene.costmap.cells, cm)
    lookup = critics._footprint_grid(per_cell, scene.costmap.resolution, cm, cm.unknown_cost)

    def dynamics(x, u):
        return kbm(x, u, pitch_k[:x.shape[0]])

    def running_cost(x, u):
        states = torch.zeros(x.shape[0], 1, 16, device=x.device)  # poses for the footprint
        states[:, 0, 0], states[:, 0, 1] = x[:, 0], x[:, 1]
        states[:, 0, 3], states[:, 0, 5] = torch.cos(x[:, 2]), torch.sin(x[:, 2])
        footprint = sum(critics._lookup(lookup, i).sum(0)
                        for i in critics._cell_index(states, scene.costmap, cm))
        v = x[:, 3]
        return ((x[:, :2] - goal).norm(dim=1) + footprint + speed.target_weight *
                (v - speed.target) ** 2 + speed.limit_weight * torch.relu(v.abs() - speed.limit)
                ** 2)
    sigma = torch.tensor(cfg.noise_sigma, device=device)
    ctrl = TorchMPPI(dynamics, running_cost, nx=5, noise_sigma=torch.diag(sigma ** 2),
                     num_samples=k, horizon=t, device=device, lambda_=cfg.temperature,
                     u_min=torch.tensor([0.0, -1.0], device=device),
                     u_max=torch.tensor([1.0, 1.0], device=device))
    state = x0[0]
    return lambda: ctrl.command(state)


def _cases(models, k: int, t: int, nn_max_k: int, device: str, fused: bool = True
           ) -> Dict[str, Callable]:
    import torch
    with torch.inference_mode(False):  # ordinary tensors, as a node builds them per message
        scene, obs = _scene(device), _observation(device)
    net = models['net']
    state = obs.state[None].to(device)
    context = net.encode(state, obs.image[None].to(device), obs.maps[None].to(device))
    actions = torch.rand(k, t, 2, generator=torch.Generator().manual_seed(k)).to(device)
    actions[..., 1] = 2 * actions[..., 1] - 1
    cases = {'KBM': _ours(models['kbm'], k, t, scene, obs, device),
             'pytorch_mppi': _pytorch_mppi(k, t, scene, obs, device),
             'PIAug NN_OPT': _ours(net, k, t, scene, obs, device),
             'PIAug rollout': lambda: net.rollout(context, state, actions)}
    if fused:
        cases['KBM fused'] = _ours(models['kbm'], k, t, scene, obs, device, fused=True)
    if 'net_int8' in models:
        cases['PIAug NN_OPT int8'] = _ours(models['net_int8'], k, t, scene, obs, device)
    if k <= nn_max_k:
        cases['PIAug NN'] = _ours(net, k, t, scene, obs, device, shared=False)
    return cases


def measure(args: argparse.Namespace) -> List[Dict[str, Any]]:
    """Return one row per (device, K, case) with time and peak memory."""
    import torch

    from piaug_nav.tools.bench.common import median_times, peak_memory, stage_times
    from piaug_nav.tools.bench.rollout import _devices
    rows = []
    target_k = 2048 if 2048 in args.K else max(args.K)
    with tempfile.TemporaryDirectory() as tmp, torch.inference_mode():
        for device in _devices(args.device):
            models = _models(tmp, device, args.model)
            for k in args.K:
                cases = _cases(models, k, args.T, args.nn_max_k, device, not args.no_fused)
                timings = {}
                for group in GROUPS:  # each target's cases interleaved, the groups apart
                    timings.update(median_times({n: cases[n] for n in group if n in cases},
                                                repeats=args.repeats, warmup=args.warmup,
                                                device=device))
                for name, fn in cases.items():
                    rows.append({'case': name, 'device': device, 'K': k, 'T': args.T,
                                 'time_s': timings[name].median_s,
                                 'time_samples_s': timings[name].samples_s,
                                 'peak_mem_bytes': peak_memory(fn, device)})
                    if hasattr(fn, 'cold_start_s'):
                        rows[-1]['cold_start_s'] = fn.cold_start_s
                    if args.stages > 0 and k == target_k and name in STAGED:
                        rows[-1]['stages_ms'] = stage_times(fn, args.stages, 'mppi.', device)
                    print(f'  {device} K={k} {name}: {timings[name].median_s:.4f} s',
                          file=sys.stderr)
    return rows


FIT_CASES = (('KBM', 'kbm', False), ('KBM fused', 'kbm', True), ('PIAug NN_OPT', 'net', False),
             ('PIAug NN_OPT int8', 'net_int8', False))


def largest_fitting(step_s: Callable[[int], float], budget: float,
                    max_k: int) -> Tuple[int, bool]:
    """Return (the largest multiple of 64 up to ``max_k`` whose ``step_s`` fits, capped).

    Doubling from 64, then bisection on multiples of 64; no K above ``max_k`` is tried
    (the bisection after a doubling past the cap tried one: --quick's cap 128 gave 192).
    ``capped``: every K tried fitted, up to the largest multiple of 64 <= ``max_k``.
    """
    good, bad = 0, 64
    while bad <= max_k and step_s(bad) <= budget:  # doubling
        good, bad = bad, bad * 2
    if bad > max_k:  # the bisection's upper end: one step of 64 above the largest K allowed
        bad = min(bad, max_k // 64 * 64 + 64)
    while good and bad - good > 64:  # bisection on multiples of 64
        mid = (good + bad) // 128 * 64
        good, bad = (mid, bad) if step_s(mid) <= budget else (good, mid)
    return good, bad > max_k


def fit(args: argparse.Namespace) -> List[Dict[str, Any]]:
    """Return, per case of FIT_CASES, the largest K (multiple of 64) whose step fits."""
    import torch

    from piaug_nav.tools.bench.common import median_time
    out = []
    budget = args.fit_ms / 1e3
    with tempfile.TemporaryDirectory() as tmp, torch.inference_mode():
        for device in _fit_devices(args.device):
            models = _models(tmp, device, args.model)
            with torch.inference_mode(False):
                scene, obs = _scene(device), _observation(device)
            for case, key, fused in FIT_CASES:
                if key not in models or (case.startswith('KBM') and fused != args.fit_fused):
                    continue
                probes: Dict[int, float] = {}

                def step_s(k: int) -> float:
                    if k not in probes:
                        fn = _ours(models[key], k, args.T, scene, obs, device, fused=fused)
                        probes[k] = median_time(fn, repeats=3, warmup=1, device=device).median_s
                        print(f'  fit {device} {case} K={k}: {probes[k] * 1e3:.1f} ms',
                              file=sys.stderr)
                    return probes[k]
                good, capped = largest_fitting(step_s, budget, args.fit_max_k)
                out.append({'case': case, 'device': device, 'T': args.T, 'budget_ms': args.fit_ms,
                            'largest_K': good, 'capped': capped,
                            'probes_ms': {str(k): v * 1e3 for k, v in sorted(probes.items())},
                            'load_average_1min': round(os.getloadavg()[0], 2)})
    return out


def _fit_devices(choice: str) -> List[str]:
    from piaug_nav.tools.bench.rollout import _devices
    return _devices(choice)


def targets(rows: List[Dict[str, Any]], device: str) -> List[Dict[str, Any]]:
    """Return the target ratios at K = 2048 (or the largest K) on ``device``."""
    ks = sorted({r['K'] for r in rows if r['device'] == device})
    k = 2048 if 2048 in ks else ks[-1]
    time_s = {r['case']: r['time_s'] for r in rows if r['device'] == device and r['K'] == k}
    out = []
    for name, num, den, limit in TARGETS:
        if num not in time_s or den not in time_s:
            continue
        ratio = time_s[num] / time_s[den] if time_s[den] > 0 else math.inf
        out.append({'name': name, 'device': device, 'K': k, 'ratio': ratio, 'limit': limit,
                    'met': ratio <= limit})
    return out


def table(rows: List[Dict[str, Any]]) -> str:
    """Return a Markdown table: one row per case and device, time and memory per K."""
    from piaug_nav.tools.bench.common import markdown_table
    ks = sorted({r['K'] for r in rows})
    headers = ['case'] + [f'{c} K={k}' for k in ks for c in ('time s', 'mem MB')]
    body = []
    for device in dict.fromkeys(r['device'] for r in rows):
        for case in CASES:
            cells = {r['K']: r for r in rows if r['device'] == device and r['case'] == case}
            if cells:
                body.append([f'{case} ({device})'] + [
                    ('n/a' if k not in cells else f'{cells[k]["time_s"]:.4f}' if c == 't'
                     else f'{cells[k]["peak_mem_bytes"] / 2 ** 20:.1f}')
                    for k in ks for c in ('t', 'm')])
    return markdown_table(headers, body)


def stages_table(rows: List[Dict[str, Any]]) -> str:
    """Return a Markdown table of the stage times (ms per step) of the profiled rows."""
    from piaug_nav.tools.bench.common import markdown_table
    names = sorted({n for r in rows for n in r['stages_ms']})
    headers = ['stage (ms per step)'] + [f'{r["case"]} ({r["device"]}, K={r["K"]})'
                                         for r in rows]
    return markdown_table(headers, [[n] + [f'{r["stages_ms"].get(n, 0.0):.2f}' for r in rows]
                                    for n in names])


def run(args: argparse.Namespace) -> int:
    """Measure, print the table and the targets, write JSON."""
    from piaug_nav.core.errors import UserError
    from piaug_nav.tools.bench.common import environment, write_json
    if args.quick:
        args.K, args.T, args.repeats, args.warmup = [64, 128], 10, 2, 1
        args.fit_max_k, args.no_fused = min(args.fit_max_k, 128), True  # fused: its own tests
    if min(args.K) < MIN_K or args.T < 1 or args.repeats < 1 or args.warmup < 0 or \
            args.stages < 0:  # argparse checks these; a Namespace built in code may not
        raise UserError(f'--K must be >= {MIN_K}, --T >= 1, --repeats >= 1, --warmup >= 0, '
                        '--stages >= 0')
    rows = measure(args)
    fits = fit(args) if args.fit_ms > 0 else []
    checks = [t for device in dict.fromkeys(r['device'] for r in rows)
              for t in targets(rows, device)]
    print(table(rows))
    staged = [r for r in rows if 'stages_ms' in r]
    if staged:
        print(stages_table(staged))
    for f in fits:
        print(f'largest K with a step <= {f["budget_ms"]:g} ms ({f["case"]}, {f["device"]}, '
              f'T={f["T"]}): {f["largest_K"]}' + (' (search cap)' if f['capped'] else '')
              + f'; load {f["load_average_1min"]}')
    for t in checks:
        print(f'target {t["name"]} ({t["device"]}, K={t["K"]}): {t["ratio"]:.3f} '
              f'(limit {t["limit"]}) {"met" if t["met"] else "MISSED"}')
    if args.json:
        write_json(args.json, {'benchmark': 'mppi', 'T': args.T, 'K': args.K,
                               'repeats': args.repeats, 'warmup': args.warmup,
                               'environment': environment(rows[-1]['device']),
                               'rows': rows, 'targets': checks, 'fit': fits})
    return 0
