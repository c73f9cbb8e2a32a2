"""Do the dynamics models turn as tightly as the vehicle? The turn ratio per speed domain.

For every sequence of an evaluation dataset (horizon T): the heading change from X_k to the
last step, predicted by each model file and true (``metrics.heading_change``); per Table I
velocity domain, over the sequences that turn by more than ``--min-turn`` rad, the ratio
``metrics.turn_ratio`` (1 = as tight as the vehicle, > 1 tighter). A controller whose model
turns tighter than the vehicle plans turns the vehicle does not make (the figure-8 at a 1 m
goal radius, ``docs/results/figure8.md``). Writes ``turning.json`` and ``turning.md``.

Run: ``python -m piaug_nav.tools.experiments.turning --data D --models A.pt B.pt --out DIR``.
"""

import argparse
import json
import sys
from typing import Dict, List, Sequence

import numpy as np
import torch

from piaug_nav.core.data.dataset import Dataset, relative
from piaug_nav.core.dynamics.modelfile import load_models
from piaug_nav.core.errors import UserError
from piaug_nav.core.evaluation.metrics import heading_change, turn_ratio
from piaug_nav.core.fileio import write_text_atomic
from piaug_nav.tools.commands import argtypes

DOMAINS = ('V_low', 'V_med', 'V_high')


def changes(models: Sequence, data: Dataset, horizon: int, stride: int,
            batch: int = 64) -> Dict[str, np.ndarray]:
    """Return {'truth', model name...}: (W,) heading changes; 'V': the Table I V levels."""
    windows = data.windows(horizon, 'all', stride)
    out: Dict[str, List[np.ndarray]] = {'truth': [], 'V': [windows.groups['V']]}
    out.update({m.model_name: [] for m in models})
    with torch.inference_mode():
        for i in range(0, len(windows), batch):
            b = data.batch(windows, np.arange(i, min(i + batch, len(windows))))
            out['truth'].append(heading_change(b.state, b.targets).numpy())
            for m in models:
                predicted = m.rollout(m.encode(b.state, b.image, b.maps), b.state, b.actions)
                out[m.model_name].append(heading_change(b.state, predicted).numpy())
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in out.items()}


def table(values: Dict[str, np.ndarray], names: Sequence[str], min_turn: float) -> Dict:
    """Return {domain: {'n', 'true_change', model: ratio}} over the turning sequences."""
    rows = {}
    for index, domain in enumerate(DOMAINS):
        sel = values['V'] == index
        turning = sel & (np.abs(values['truth']) > min_turn)
        truth = torch.from_numpy(values['truth'][sel])
        rows[domain] = {'n': int(turning.sum()),
                        'true_change': float(np.abs(values['truth'][turning]).mean())
                        if turning.any() else float('nan'),
                        **{n: turn_ratio(torch.from_numpy(values[n][sel]), truth, min_turn)
                           for n in names}}
    return rows


def markdown(rows: Dict, names: Sequence[str], head: str) -> str:
    """Return the turn-ratio table."""
    lines = [head, '', '| V domain | turning sequences | mean true heading change (rad) | '
             + ' | '.join(names) + ' |', '|---' * (3 + len(names)) + '|']
    for domain, r in rows.items():
        lines.append(f'| {domain} | {r["n"]} | {r["true_change"]:.3f} | '
                     + ' | '.join(f'{r[n]:.3f}' for n in names) + ' |')
    return '\n'.join(lines) + '\n'


def main(argv=None) -> int:
    """Write the turn ratios of some model files on one dataset."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--data', required=True, type=argtypes.path)
    parser.add_argument('--models', required=True, nargs='+', type=argtypes.path)
    parser.add_argument('--out', required=True, type=argtypes.path)
    parser.add_argument('--horizon', type=argtypes.integer(1, 100000), default=20)
    parser.add_argument('--stride', type=argtypes.integer(1, 100000), default=1)
    parser.add_argument('--min-turn', type=argtypes.nonnegative, default=0.2,
                        help='rad over the horizon')
    args = parser.parse_args(argv)
    try:  # a bad model file or dataset: one line, exit 2
        models = load_models(args.models)
        values = changes(models, Dataset(args.data), args.horizon, args.stride)
    except UserError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    names = [m.model_name for m in models]
    rows = table(values, names, args.min_turn)
    command = ('python -m piaug_nav.tools.experiments.turning --data '
               f'{relative(args.data)} --models '
               + ' '.join(relative(p) for p in args.models)
               + f' --out {relative(args.out)} --horizon {args.horizon} --stride '
               f'{args.stride} --min-turn {args.min_turn:g}')
    head = (f'Turn ratio (predicted / true heading change over T = {args.horizon}, sequences '
            f'turning by more than {args.min_turn:g} rad; > 1 = tighter than the vehicle). '
            f'Produced by `{command}`.')
    args.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out / 'turning.json', json.dumps(
        {'command': command, 'horizon': args.horizon, 'min_turn': args.min_turn,
         'domains': rows}, indent=1))
    text = markdown(rows, names, head)
    write_text_atomic(args.out / 'turning.md', text)
    print(text, end='')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
