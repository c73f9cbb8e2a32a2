"""What the per-step error flag of ``ddp.raise_together`` costs beside DDP's own all-reduce.

``piaug train --nproc N`` all-reduces one float per step (has any process failed?) on top
of the gradients' all-reduce that DDP does anyway. This runs both on the CPU backend (gloo)
in ``--nproc`` processes on this machine: the flag (1 float) and a gradient-sized tensor
(``--params``, default the PIAug network's 445k), ``--calls`` times each after a warm-up,
and prints the median wall time per call and their ratio. Example::

  python tools/bench_ddp_flag.py --nproc 2 --calls 2000 --json docs/results/ddp_flag.json
"""

import argparse
import json
import os
import pathlib
import statistics
import sys
import time

import torch
import torch.distributed as dist
import torch.multiprocessing as mp


def _time(tensor: torch.Tensor, calls: int) -> float:
    """Return the median seconds of one all-reduce of ``tensor`` over ``calls`` calls."""
    for _ in range(20):
        dist.all_reduce(tensor)
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        dist.all_reduce(tensor)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _worker(rank: int, world: int, port: int, calls: int, params: int, out: str) -> None:
    os.environ.update(MASTER_ADDR='127.0.0.1', MASTER_PORT=str(port))
    torch.set_num_threads(1)
    dist.init_process_group('gloo', rank=rank, world_size=world)
    flag = _time(torch.zeros(1), calls)
    grads = _time(torch.zeros(params), max(calls // 10, 20))
    dist.destroy_process_group()
    if rank == 0:
        pathlib.Path(out).write_text(json.dumps({'flag_ms': flag * 1e3, 'grads_ms': grads * 1e3}))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--nproc', type=int, default=2)
    parser.add_argument('--calls', type=int, default=2000)
    parser.add_argument('--params', type=int, default=445_000)
    parser.add_argument('--port', type=int, default=29561)
    parser.add_argument('--json', default='')
    args = parser.parse_args()
    scratch = pathlib.Path(f'/tmp/bench_ddp_flag_{os.getpid()}.json')
    mp.spawn(_worker, (args.nproc, args.port, args.calls, args.params, str(scratch)),
             nprocs=args.nproc)
    result = {**json.loads(scratch.read_text()), 'nproc': args.nproc, 'calls': args.calls,
              'params': args.params, 'cpus': os.cpu_count(),
              'load_1min': round(os.getloadavg()[0], 2)}
    scratch.unlink()
    result['ratio'] = result['flag_ms'] / result['grads_ms']
    print(f"{args.nproc} processes, gloo: flag all-reduce {result['flag_ms']:.3f} ms, "
          f"gradient all-reduce ({args.params} floats) {result['grads_ms']:.3f} ms, "
          f"ratio {result['ratio']:.3f} (load {result['load_1min']})")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(result, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
