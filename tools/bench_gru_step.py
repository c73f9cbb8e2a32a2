"""Whether fusing the GRU's pointwise gates brings the NN_OPT rollout to its GEMM floor here.

Issue 16 item 2 asks NN_OPT's rollout for <= 1.3x the GEMM floor (the GRU's products alone).
When this was written (2026-12-17) ``PIAugNet.fast_rollout`` ran the input projection once
for all steps and each step as one recurrent product plus in-place ATen pointwise passes
(sigmoid, tanh, lerp); since 2026-12-24 it makes the input gates per step and its tanh as
2 sigmoid(2x) - 1 (``docs/results/rollout_bench.md``), and this script, kept as the record of
the fusing experiment, still times ATen's tanh. It measures, on one torch thread, T steps at
K samples of nn.GRU's recurrence from precomputed input gates (the step without the readout):

- floor: the recurrent product (K, H) x (H, 3H) alone, T times (``piaug bench rollout``'s
  GEMM floor without its one input projection);
- eager: the product plus the gates as ATen operations (one kernel per operation);
- AOTInductor: the same step exported and compiled by AOTInductor (the product an extern
  GEMM, the gates one fused, vectorised C++ loop), called T times through its runner, the
  way the fused KBM step runs (``control/fused.py``).

Usage (repository root; compiles into a temporary folder, about half a minute)::

    OMP_NUM_THREADS=1 .venv/bin/python tools/bench_gru_step.py [--k 2048] [--t 50] [--repeats 7]
"""

import argparse
import os
import tempfile
import time


def _median_s(fn, repeats: int) -> float:
    fn()
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return sorted(times)[len(times) // 2]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--k', type=int, default=2048, help='samples (default 2048)')
    parser.add_argument('--t', type=int, default=50, help='steps (default 50)')
    parser.add_argument('--hidden', type=int, default=128, help='GRU width (default 128)')
    parser.add_argument('--repeats', type=int, default=7, help='timed runs per row')
    args = parser.parse_args(argv)
    import torch
    hid, k, t = args.hidden, args.k, args.t

    class Step(torch.nn.Module):
        """One GRU step from input gates g (K, 3H) (PyTorch's GRU, b_hr and b_hz in g)."""

        def forward(self, g, h, w_hh_t, b_hn):
            gh = torch.mm(h, w_hh_t)
            rz = torch.sigmoid(g[:, :2 * hid] + gh[:, :2 * hid])
            n = torch.tanh(g[:, 2 * hid:] + rz[:, :hid] * (gh[:, 2 * hid:] + b_hn))
            return n + rz[:, hid:] * (h - n)

    gen = torch.Generator().manual_seed(0)
    w_hh_t = (0.1 * torch.randn(3 * hid, hid, generator=gen)).t().contiguous()
    gates = torch.randn(t, k, 3 * hid, generator=gen)
    h0, b_hn = torch.randn(k, hid, generator=gen), torch.randn(hid, generator=gen)
    step = Step()
    with tempfile.TemporaryDirectory() as tmp, torch.no_grad():
        t0 = time.perf_counter()
        program = torch.export.export(step, (gates[0], h0, w_hh_t, b_hn))
        path = torch._inductor.aoti_compile_and_package(
            program, package_path=os.path.join(tmp, 'gru_step.pt2'))
        runner = torch._inductor.aoti_load_package(path)
        compile_s = time.perf_counter() - t0

        def floor():
            for _ in range(t):
                torch.mm(h0, w_hh_t)

        def run(fn):
            def steps():
                h = h0
                for i in range(t):
                    h = fn(gates[i], h, w_hh_t, b_hn)
                return h
            return steps
        eager, compiled = run(step), run(runner)
        err = (eager() - compiled()).abs().max().item()
        rows = {'floor': _median_s(floor, args.repeats),
                'eager': _median_s(eager, args.repeats),
                'AOTInductor': _median_s(compiled, args.repeats)}
    print(f'K = {k}, T = {t}, H = {hid}, {torch.get_num_threads()} thread(s); AOTInductor '
          f'compiled in {compile_s:.1f} s, max |eager - compiled| = {err:.1e}')
    print('| T steps | median s | / floor |\n|---|---|---|')
    for name, seconds in rows.items():
        print(f'| {name} | {seconds:.4f} | {seconds / rows["floor"]:.2f} |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
