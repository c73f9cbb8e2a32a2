"""Rollout benchmark (paper Table 2): KBM, NN, NN_OPT (fp32, int8) against the GEMM floor.

One MPPI rollout stage per row, through the model files exactly as the controller loads them
(exported to a temporary directory, then ``load_model``), under ``torch.inference_mode``:
- KBM: ``encode`` + ``rollout`` of the KBM file (lab constants);
- NN: the state, image and maps repeated K times, ``encode`` (B = K) + ``rollout``;
- NN_OPT: ``encode`` once (B = 1) + ``rollout`` with the context shared by all K samples;
- NN_OPT int8: NN_OPT of the same network exported with dynamic int8 quantisation
  (``QuantizedPIAugNet``, ``piaug export --precision int8``; CPU only);
- GRU: a bare ``torch.nn.GRU`` with the network's input and hidden sizes, batch K, T steps,
  time-major (the faster layout on CPU), inputs prepared outside the timed call;
- GEMM floor: the GRU's matrix products alone as plain matmuls, the input projection
  (T K, A) x (A, 3H) for all steps at once and the recurrent (K, H) x (H, 3H) once per step,
  each into an output allocated before the timed call: the arithmetic floor of any GRU
  rollout (an output allocated in the call would add the page faults of 157 MB of fresh
  memory at K = 2048, T = 50, which are not arithmetic).
The network is untrained (random weights, fixed seed): time and memory do not depend on the
weights. Time is the median of the repeats after warm-up, KBM, NN_OPT and GRU called
round-robin (``bench.common.median_times``) so that load from other processes hits them
alike; the slow naive NN (seconds, GBs) gets its own ``--nn-repeats`` calls after them.
Memory is the peak allocated by PyTorch during one call (``bench.common.peak_memory``).
Targets are ratios at K = 2048 (or the largest K run) from this one run: NN_OPT <= 1.3 x the
GEMM floor's time; NN_OPT <= 1/4 of NN memory; KBM >= 10 x faster than NN_OPT.
"""

import argparse
import os
import sys
import tempfile
from typing import Any, Callable, Dict, List

from piaug_nav.core.control.config import MAX_SAMPLES
from piaug_nav.tools.commands import argtypes

MODELS = ('KBM', 'NN', 'NN_OPT', 'NN_OPT int8', 'GRU', 'GEMM floor')
TARGETS = (  # name, numerator (model, field), denominator (model, field), limit
    ('NN_OPT time / GEMM floor time', ('NN_OPT', 'time_s'), ('GEMM floor', 'time_s'), 1.3),
    ('NN_OPT memory / NN memory', ('NN_OPT', 'peak_mem_bytes'), ('NN', 'peak_mem_bytes'), 0.25),
    ('KBM time / NN_OPT time', ('KBM', 'time_s'), ('NN_OPT', 'time_s'), 0.1),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the benchmark options."""
    parser.add_argument('--K', type=argtypes.integer(1, MAX_SAMPLES), nargs='+', default=[1024,
                        2048, 4096],
                        help='numbers of sampled action sequences (default 1024 2048 4096)')
    parser.add_argument('--T', type=argtypes.integer(1, 10000), default=50,
                        help='horizon in steps (default 50)')
    parser.add_argument('--device', choices=('auto', 'cpu', 'cuda'), default='auto',
                        help='auto = cpu, and cuda too when available')
    parser.add_argument('--repeats', type=argtypes.integer(1, 100000), default=5,
                        help='timed calls per row')
    parser.add_argument('--warmup', type=argtypes.integer(0, 100000), default=3,
                        help='untimed calls per row (TorchScript optimises after the first)')
    parser.add_argument('--nn-repeats', type=argtypes.integer(1, 100000), default=3,
                        help='timed calls of the slow naive NN rows (1 warm-up)')
    parser.add_argument('--quick', action='store_true',
                        help='K 32 64, T 10, 2 repeats, 1 warm-up (for tests)')
    parser.add_argument('--json', default='', metavar='PATH', help='also write the results')


def _models(tmp: str, device: str) -> Dict[str, Any]:
    import torch

    from piaug_nav.core.dynamics.kbm import KBMModelFile
    from piaug_nav.core.dynamics.modelfile import export_model, load_model
    from piaug_nav.core.dynamics.network import PIAugNet
    torch.manual_seed(0)
    net = PIAugNet()
    export_model(KBMModelFile(), f'{tmp}/kbm.pt', dt=0.1, method='kbm', model_name='kbm',
                 metadata={})
    export_model(net, f'{tmp}/nn.pt', dt=0.1, method='piaug', model_name='nn', metadata={})
    gru = torch.nn.GRU(net.config.action_hidden, net.config.gru_hidden).to(device).eval()
    models = {'kbm': load_model(f'{tmp}/kbm.pt', device),
              'nn': load_model(f'{tmp}/nn.pt', device),
              'gru': gru, 'sizes': (net.config.action_hidden, net.config.gru_hidden)}
    if device == 'cpu':  # dynamic int8 kernels (fbgemm / x86) are CPU only
        from piaug_nav.core.dynamics.network import QuantizedPIAugNet
        export_model(QuantizedPIAugNet(net.eval()), f'{tmp}/nn_int8.pt', dt=0.1,
                     method='piaug', model_name='nn_int8', metadata={'precision': 'int8'})
        models['nn_int8'] = load_model(f'{tmp}/nn_int8.pt', device)
    return models


def gemm_floor(k: int, t: int, inputs: int, hidden: int, device: str, seed: int = 0
               ) -> Callable:
    """Return the GRU's GEMMs alone: (T K, A) x (A, 3H) once, (K, H) x (H, 3H) T times."""
    import torch
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(t * k, inputs, generator=g).to(device)
    h = torch.randn(k, hidden, generator=g).to(device)
    w_ih = torch.randn(3 * hidden, inputs, generator=g).to(device)
    w_hh = torch.randn(3 * hidden, hidden, generator=g).to(device)
    b_ih = torch.randn(3 * hidden, generator=g).to(device)
    gi = torch.empty(t * k, 3 * hidden, device=device)
    gh = torch.empty(k, 3 * hidden, device=device)

    def run() -> Any:
        torch.addmm(b_ih, x, w_ih.t(), out=gi)
        for _ in range(t):
            torch.mm(h, w_hh.t(), out=gh)
        return gi, gh
    return run


def _cases(models: Dict[str, Any], k: int, t: int, device: str) -> Dict[str, Callable]:
    import torch
    from piaug_nav.core.dynamics.modelfile import probe_inputs
    g = torch.Generator().manual_seed(k)
    p = probe_inputs(device)
    state, image, maps = p['state'], torch.rand(p['image'].shape, generator=g).to(device), \
        torch.rand(p['maps'].shape, generator=g).to(device)
    actions = (torch.rand(k, t, 2, generator=g) * torch.tensor([1.0, 2.0])
               - torch.tensor([0.0, 1.0])).to(device)
    kbm, nn, gru = models['kbm'], models['nn'], models['gru']
    inputs, hidden = models['sizes']
    x = torch.randn(t, k, inputs, generator=g).to(device)
    h0 = torch.randn(1, k, hidden, generator=g).to(device)

    def naive() -> Any:
        states = state.repeat(k, 1)
        context = nn.encode(states, image.repeat(k, 1, 1, 1), maps.repeat(k, 1, 1, 1))
        return nn.rollout(context, states, actions)
    cases = {'KBM': lambda: kbm.rollout(kbm.encode(state, image, maps), state, actions),
             'NN': naive,
             'NN_OPT': lambda: nn.rollout(nn.encode(state, image, maps), state, actions),
             'GRU': lambda: gru(x, h0),
             'GEMM floor': gemm_floor(k, t, inputs, hidden, device, seed=k)}
    if 'nn_int8' in models:
        q = models['nn_int8']
        cases['NN_OPT int8'] = lambda: q.rollout(q.encode(state, image, maps), state, actions)
    return cases


def _devices(choice: str) -> List[str]:
    import torch
    if choice == 'cuda' and not torch.cuda.is_available():
        from piaug_nav.core.errors import UserError
        raise UserError('--device cuda: no CUDA device is available')
    if choice == 'auto':
        return ['cpu'] + (['cuda'] if torch.cuda.is_available() else [])
    return [choice]


def measure(args: argparse.Namespace) -> List[Dict[str, Any]]:
    """Return one row per (device, K, model) with time and peak memory."""
    import torch

    from piaug_nav.tools.bench.common import median_times, peak_memory
    rows = []
    with tempfile.TemporaryDirectory() as tmp, torch.inference_mode():
        for device in _devices(args.device):
            models = _models(tmp, device)
            for k in args.K:
                cases = _cases(models, k, args.T, device)
                fast = {name: fn for name, fn in cases.items() if name != 'NN'}
                timings = median_times(fast, repeats=args.repeats, warmup=args.warmup,
                                       device=device)
                # NN takes seconds and GBs: fewer calls, not interleaved (no time target)
                timings.update(median_times({'NN': cases['NN']}, repeats=args.nn_repeats,
                                            warmup=1, device=device))
                for name, fn in cases.items():
                    timing = timings[name]
                    rows.append({'model': name, 'device': device, 'K': k, 'T': args.T,
                                 'time_s': timing.median_s, 'time_samples_s': timing.samples_s,
                                 'peak_mem_bytes': peak_memory(fn, device)})
                    print(f'  {device} K={k} {name}: {timing.median_s:.4f} s', file=sys.stderr)
    return rows


def _threads() -> int:
    import torch
    return torch.get_num_threads()


def targets(rows: List[Dict[str, Any]], device: str = 'cpu') -> List[Dict[str, Any]]:
    """Return the target ratios at K = 2048 (or the largest K) on ``device``."""
    ks = sorted({r['K'] for r in rows if r['device'] == device})
    if not ks:
        return []
    k = 2048 if 2048 in ks else ks[-1]
    value = {(r['model'], f): r[f] for r in rows if r['device'] == device and r['K'] == k
             for f in ('time_s', 'peak_mem_bytes')}
    out = []
    for name, num, den, limit in TARGETS:
        ratio = value[num] / value[den] if value[den] > 0 else float('inf')
        out.append({'name': name, 'device': device, 'K': k, 'ratio': ratio, 'limit': limit,
                    'met': ratio <= limit})
    return out


def table(rows: List[Dict[str, Any]]) -> str:
    """Return the Table-2-like Markdown table: one row per model and device, columns per K."""
    from piaug_nav.tools.bench.common import markdown_table
    ks = sorted({r['K'] for r in rows})
    headers = ['model'] + [f'{c} K={k}' for k in ks for c in ('time s', 'mem MB')]
    body = []
    for device in dict.fromkeys(r['device'] for r in rows):
        for model in MODELS:
            cells = {r['K']: r for r in rows if r['device'] == device and r['model'] == model}
            if not cells:
                continue
            label = f'{model} ({device})'
            body.append([label] + [f'{cells[k][c]:.4f}' if c == 'time_s' else
                                   f'{cells[k][c] / 2 ** 20:.1f}'
                                   for k in ks for c in ('time_s', 'peak_mem_bytes')])
    return markdown_table(headers, body)


def run(args: argparse.Namespace) -> int:
    """Measure, print the table and the targets, write JSON."""
    from piaug_nav.core.errors import UserError
    from piaug_nav.tools.bench.common import environment, write_json
    if args.quick:
        args.K, args.T, args.repeats, args.warmup, args.nn_repeats = [32, 64], 10, 2, 1, 1
    if min(args.K) < 1 or args.T < 1 or min(args.repeats, args.nn_repeats) < 1 \
            or args.warmup < 0:
        raise UserError('--K and --T must be positive, --repeats >= 1, --warmup >= 0')
    load_before = round(os.getloadavg()[0], 2)
    rows = measure(args)
    checks = [t for device in dict.fromkeys(r['device'] for r in rows)
              for t in targets(rows, device)]
    print(table(rows))
    print(f'load average (1 min) before / after: {load_before} / {os.getloadavg()[0]:.2f} '
          f'on {os.cpu_count()} CPUs; torch threads {_threads()}')
    for t in checks:
        print(f'target {t["name"]} ({t["device"]}, K={t["K"]}): {t["ratio"]:.3f} '
              f'(limit {t["limit"]}) {"met" if t["met"] else "MISSED"}')
    if args.json:
        write_json(args.json, {'benchmark': 'rollout', 'T': args.T, 'K': args.K,
                               'repeats': args.repeats, 'warmup': args.warmup,
                               'nn_repeats': args.nn_repeats,
                               'load_average_before': load_before,
                               'environment': environment(rows[-1]['device']),
                               'rows': rows, 'targets': checks})
    return 0
