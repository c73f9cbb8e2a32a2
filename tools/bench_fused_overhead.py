"""Per-call cost of the ways the fused KBM step's per-step body can run (``control/fused.py``).

Why the fused step is compiled by AOTInductor and not by ``torch.compile``: the step calls
its per-step body T times, so each call's fixed cost counts T times. This measures, on one
torch thread, the mean cost of one call of

- ``x + 1`` on a (16, K) tensor: eager, ``torch.compile``d, through an AOTInductor
  package's runner (``loader.run``, what ``fused._load_package`` uses) and through the
  package's public ``__call__``;
- the fused step's per-step body (``FusedKBMStep._body``) at K samples: eager,
  ``torch.compile``d (fullgraph), and the AOTInductor package ``FusedMPPI`` builds.

Usage (repository root; compiles into a fresh temporary cache, a minute or two)::

    OMP_NUM_THREADS=1 .venv/bin/python tools/bench_fused_overhead.py [--k 2048] [--calls 500]
"""

import argparse
import os
import pathlib
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _per_call_us(fn, calls: int) -> float:
    for _ in range(20):
        fn()
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return 1e6 * (time.perf_counter() - t0) / calls


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--k', type=int, default=2048, help='samples (default 2048)')
    parser.add_argument('--calls', type=int, default=500, help='timed calls per row')
    args = parser.parse_args(argv)
    cache = tempfile.mkdtemp(prefix='fused_overhead_')
    os.environ['TORCHINDUCTOR_CACHE_DIR'] = cache
    sys.path.insert(0, str(ROOT))
    import torch

    from piaug_nav.core.control import config as cc, fused
    from piaug_nav.core.dynamics.kbm import KBMConfig
    torch.set_num_threads(1)
    rows = []
    with torch.no_grad():
        x = torch.rand(16, args.k)

        def plus_one(t):
            return t + 1
        compiled = torch.compile(plus_one, fullgraph=True)
        program = torch.export.export(fused._Part(plus_one), (x,))
        package = torch._inductor.aoti_compile_and_package(
            program, package_path=os.path.join(cache, 'plus_one.pt2'))
        model = torch._inductor.aoti_load_package(package)
        runner = fused._load_package(pathlib.Path(package))
        rows += [('x + 1', 'eager', _per_call_us(lambda: plus_one(x), args.calls)),
                 ('x + 1', 'torch.compile', _per_call_us(lambda: compiled(x), args.calls)),
                 ('x + 1', 'AOTInductor runner', _per_call_us(lambda: runner(x), args.calls)),
                 ('x + 1', 'AOTInductor __call__', _per_call_us(lambda: model(x), args.calls))]

        cfg = cc.MPPIConfig(num_samples=args.k, horizon=50)
        step = fused.FusedKBMStep(cfg, cc.CostConfig(), KBMConfig(), torch.device('cpu'))
        mppi = fused.FusedMPPI(_KBMStub(), cfg, cc.CostConfig(), compiled=False)
        inputs = mppi._dummy_inputs()
        white, _, nominal, prev, x0, trig, wps, radius, count, _, lookup, grid, bounds = inputs
        body_args = (step._initial(x0, prev), torch.randn(2, args.k), nominal[0], step.first,
                     step.kinds, trig, wps, radius, count, lookup, grid, bounds)
        body_compiled = torch.compile(step._body, fullgraph=True)
        rows.append(('per-step body', 'eager',
                     _per_call_us(lambda: step._body(*body_args), args.calls // 5)))
        rows.append(('per-step body', 'torch.compile',
                     _per_call_us(lambda: body_compiled(*body_args), args.calls)))
        step.compile_parts(inputs, print)
        rows.append(('per-step body', 'AOTInductor runner',
                     _per_call_us(lambda: step.body(*body_args), args.calls)))
    print(f'\nK = {args.k}, one torch thread, torch {torch.__version__}, '
          f'load average {os.getloadavg()[0]:.2f}\n')
    print('| function | how | us per call |\n|---|---|---|')
    for name, how, us in rows:
        print(f'| {name} | {how} | {us:.1f} |')
    return 0


class _KBMStub:
    """Enough of a KBM model file for ``FusedMPPI`` to build its warm-up inputs."""

    method, metadata = 'kbm', {}


if __name__ == '__main__':
    sys.exit(main())
