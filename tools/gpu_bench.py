"""GPU benchmarks of issue 16 in one prepared run, with the paper's Table II beside ours.

Run in the repository root on a machine with CUDA (not run on the 2-core CPU machine; no GPU
number in the README comes from anywhere else):

  python tools/gpu_bench.py --out docs/results/gpu

It runs ``piaug bench rollout --device cuda`` and ``piaug bench mppi --device cuda`` for
K = 1024, 2048, 4096 (T = 50; the mppi run also searches the largest K whose step fits
80 ms), then writes ``table2.md``: the paper's Table II (rollout stage on a laptop RTX 3080,
seconds and GB) next to our rollout rows and our whole MPPI step, and the issue's GPU goals
(PIAug NN_OPT step at K = 2048 <= 10 ms, KBM step <= 1 ms) as met or missed. ``--replay``
also runs a short ``piaug replay`` with ``device: auto`` (the node's cuda path).
"""

import argparse
import json
import pathlib
import subprocess
import sys
from typing import Any, Dict, List

KS = (1024, 2048, 4096)
# paper Table II: rollout stage time (s) and GPU memory (GB) on an RTX 3080 laptop GPU
PAPER = {'KBM_CPU': ((0.058, 0.00), (0.066, 0.00), (0.132, 0.00)),
         'KBM_GPU': ((0.074, 0.598), (0.072, 0.622), (0.069, 0.622)),
         'NN': ((0.166, 3.806), None, None),
         'NN_OPT': ((0.027, 2.064), (0.035, 2.510), (0.052, 4.996))}
OURS_ROLLOUT = {'KBM_CPU': ('KBM', 'cpu'), 'KBM_GPU': ('KBM', 'cuda'), 'NN': ('NN', 'cuda'),
                'NN_OPT': ('NN_OPT', 'cuda')}
GOALS = (('PIAug NN_OPT step, K = 2048 (s)', 'PIAug NN_OPT', 0.010),
         ('KBM fused step, K = 2048 (s)', 'KBM fused', 0.001),
         ('KBM step, K = 2048 (s)', 'KBM', 0.001))


def _run(argv: List[str]) -> None:
    print('+', ' '.join(argv), file=sys.stderr)
    subprocess.run(argv, check=True)


def _cell(rows: Dict[Any, Dict[str, Any]], key, k: int, mem: str = 'peak_mem_bytes') -> str:
    r = rows.get(key + (k,))
    return 'n/a' if r is None else f'{r["time_s"]:.4f} / {r[mem] / 2 ** 30:.3f}'


def table(rollout: Dict[str, Any], mppi: Dict[str, Any]) -> str:
    """Return the Markdown report: Table II beside ours, our MPPI steps, the goals."""
    rr = {(r['model'], r['device'], r['K']): r for r in rollout['rows']}
    mr = {(r['case'], r['device'], r['K']): r for r in mppi['rows']}
    env = mppi.get('environment', {})
    lines = ['# GPU benchmarks (issue 16): paper Table II beside ours', '',
             f'GPU: {env.get("gpu", "?")}; torch {env.get("torch", "?")}; CPU: '
             f'{env.get("cpu", "?")}. Cells: time s / memory GB (ours: peak allocated by '
             'PyTorch during one call). Paper: RTX 3080 laptop GPU, rollout stage only.', '',
             '| model | ' + ' | '.join(f'paper K={k} | ours K={k}' for k in KS) + ' |',
             '|---|' + '---|---|' * len(KS)]
    for name, paper in PAPER.items():
        cells = []
        for i, k in enumerate(KS):
            cells.append('N/A' if paper[i] is None else f'{paper[i][0]:.3f} / {paper[i][1]:.3f}')
            cells.append(_cell(rr, OURS_ROLLOUT[name], k))
        lines.append(f'| {name} | ' + ' | '.join(cells) + ' |')
    for extra in ('NN_OPT int8', 'GRU', 'GEMM floor'):
        for device in ('cpu', 'cuda'):
            if any((extra, device, k) in rr for k in KS):
                lines.append(f'| {extra} ({device}) | ' + ' | '.join(
                    f'- | {_cell(rr, (extra, device), k)}' for k in KS) + ' |')
    lines += ['', '## Whole MPPI step (ours; the paper reports no such row)', '',
              '| case | ' + ' | '.join(f'K={k}' for k in KS) + ' |',
              '|---|' + '---|' * len(KS)]
    for case in dict.fromkeys(r['case'] for r in mppi['rows']):
        for device in ('cpu', 'cuda'):
            if any((case, device, k) in mr for k in KS):
                lines.append(f'| {case} ({device}) | ' + ' | '.join(
                    _cell(mr, (case, device), k) for k in KS) + ' |')
    lines += ['', '## Goals (issue 16, H100)', '']
    for label, case, limit in GOALS:
        r = mr.get((case, 'cuda', 2048))
        if r is not None:
            met = 'met' if r['time_s'] <= limit else 'MISSED'
            lines.append(f'- {label}: {r["time_s"]:.4f} (goal <= {limit}) {met}')
    for f in mppi.get('fit', []):
        lines.append(f'- largest K with a step <= {f["budget_ms"]:g} ms ({f["case"]}, '
                     f'{f["device"]}): {f["largest_K"]}')
    return '\n'.join(lines) + '\n'


def main(argv=None) -> int:
    """Run both benchmarks on cuda and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', default='docs/results/gpu', help='report directory')
    parser.add_argument('--repeats', type=int, default=9)
    parser.add_argument('--skip-run', action='store_true', help='only rebuild table2.md')
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    py = [sys.executable, '-m', 'piaug_nav', 'bench']
    ks = [str(k) for k in KS]
    if not args.skip_run:
        _run(py + ['rollout', '--device', 'auto', '--K', *ks, '--repeats', str(args.repeats),
                   '--json', str(out / 'rollout_bench_cuda.json')])
        _run(py + ['mppi', '--device', 'cuda', '--K', *ks, '--repeats', str(args.repeats),
                   '--fit-ms', '80', '--fit-fused', '--json', str(out / 'mppi_bench_cuda.json')])
    report = table(json.loads((out / 'rollout_bench_cuda.json').read_text()),
                   json.loads((out / 'mppi_bench_cuda.json').read_text()))
    from piaug_nav.core.fileio import write_text_atomic
    write_text_atomic(out / 'table2.md', report)
    print(report)
    return 0


if __name__ == '__main__':
    sys.exit(main())
