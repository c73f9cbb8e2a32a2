"""How far apart two model files' rollouts are, and what ATen's tanh and sigmoid cost here.

Both model files get the same probe state, random image and maps and K random action
sequences of T steps (seeded); prints the largest absolute difference of the (K, T, 16)
rollouts, of everything and of the positions (m). ``--ops`` also times ATen's tanh and
sigmoid on a (K, 128) tensor (one torch thread), the two costs the rollout's sigmoid-form
tanh rests on. Example (the files before and after their 2026-12-24 re-export)::

  git show e0e1f25:models/piaug.pt > /tmp/piaug_before.pt
  OMP_NUM_THREADS=1 .venv/bin/python tools/compare_model_files.py \
      /tmp/piaug_before.pt models/piaug.pt --ops
"""

import argparse
import time

import torch

from piaug_nav.core.dynamics.modelfile import load_model, probe_inputs


def rollout_difference(a: str, b: str, k: int, t: int, seed: int = 3):
    """Return (largest difference of all 16 components, of the positions) of two files."""
    g = torch.Generator().manual_seed(seed)
    p = probe_inputs()
    actions = torch.rand(k, t, 2, generator=g) * torch.tensor([1.0, 2.0]) - torch.tensor(
        [0.0, 1.0])
    image = torch.rand(p['image'].shape, generator=g)
    maps = torch.rand(p['maps'].shape, generator=g)
    out = []
    with torch.inference_mode():
        for path in (a, b):
            m = load_model(path)
            out.append(m.rollout(m.encode(p['state'], image, maps), p['state'], actions))
    d = (out[0] - out[1]).abs()
    return float(d.max()), float(d[..., :3].max())


def op_costs(k: int, repeats: int = 200):
    """Return (tanh, sigmoid) milliseconds per call on a (k, 128) float32 tensor."""
    x, y = torch.randn(k, 128), torch.empty(k, 128)
    times = []
    for op in (torch.tanh, torch.sigmoid):
        for _ in range(10):
            op(x, out=y)
        start = time.perf_counter()
        for _ in range(repeats):
            op(x, out=y)
        times.append((time.perf_counter() - start) / repeats * 1e3)
    return tuple(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('a')
    parser.add_argument('b')
    parser.add_argument('--k', type=int, default=2048)
    parser.add_argument('--t', type=int, default=50)
    parser.add_argument('--ops', action='store_true', help='also time tanh and sigmoid')
    args = parser.parse_args()
    torch.set_num_threads(1)
    everything, position = rollout_difference(args.a, args.b, args.k, args.t)
    print(f'largest |difference| over K = {args.k}, T = {args.t}: {everything:.3g} '
          f'(positions {position:.3g} m)')
    if args.ops:
        tanh, sigmoid = op_costs(args.k)
        print(f'({args.k}, 128): tanh {tanh:.3f} ms, sigmoid {sigmoid:.3f} ms per call')


if __name__ == '__main__':
    main()
