"""Train-vs-evaluation coverage (issue 14): does the training data cover the domain.

Per dataset, over every valid frame: body forward speed |v|, pitch (nose up > 0, Eq. 2c),
roll, yaw rate (body w_z), throttle command and, for simulated bags whose ground-truth
sidecar (<stem>_truth.npz beside the bag) is still there, the share of time on each surface.
``coverage`` returns histograms on shared bins and, per evaluation set and quantity, the
share of its frames outside the training data's [0.5 %, 99.5 %] range (0 = covered), so a
reader sees that only speed is extrapolated.
"""

import json
import pathlib
from typing import Dict, List, Optional, Sequence
import zipfile

import numpy as np

from piaug_nav.core.data.dataset import Dataset, relative
from piaug_nav.core.errors import UserError
from piaug_nav.core.sim.config import SURFACES

QUANTITIES = {'speed': 'm/s', 'pitch': 'rad', 'roll': 'rad', 'yaw_rate': 'rad/s',
              'throttle': '1'}
TAIL = (0.5, 99.5)  # percentiles of the training data that bound "covered"
BINS = 40


def frame_values(states: np.ndarray, actions: np.ndarray) -> Dict[str, np.ndarray]:
    """Return the per-frame quantities of (N, 16) states and (N, 2) actions.

    r6 is [r00, r01, r10, r11, r20, r21] (docs/conventions.md); r22 is the z of column 0 x
    column 1; pitch is the KBM's theta = asin(r20) (nose up > 0, as ``groups.pitch_of``),
    roll the ZYX roll atan2(r21, r22).
    """
    r00, r01, r10, r11, r20, r21 = (states[:, 3 + i] for i in range(6))
    r22 = r00 * r11 - r10 * r01
    return {'speed': np.abs(states[:, 9]),
            'pitch': np.arcsin(np.clip(r20, -1.0, 1.0)),
            'roll': np.arctan2(r21, r22),
            'yaw_rate': states[:, 14],
            'throttle': actions[:, 0]}


def dataset_values(data: Dataset) -> Dict[str, np.ndarray]:
    """Return every quantity over the valid frames of every bag of ``data``."""
    parts: Dict[str, List[np.ndarray]] = {k: [] for k in QUANTITIES}
    for arrays in data.arrays:
        valid = np.asarray(arrays['valid'], bool)
        values = frame_values(np.asarray(arrays['states'])[valid],
                              np.asarray(arrays['actions'])[valid])
        for k, v in values.items():
            parts[k].append(v)
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in parts.items()}


def surface_share(data: Dataset) -> Optional[np.ndarray]:
    """Return the share of time on each surface (len(SURFACES),), None without truth.

    The shares come from the bags' ground-truth sidecars; recorded data has none, and a bag
    whose meta.json does not name its source, or whose sidecar is unreadable, counts as none.
    """
    counts = np.zeros(len(SURFACES))
    for bag in data.ids:
        try:
            meta = json.loads((data.path / 'bags' / bag / 'meta.json').read_text())
            source = pathlib.Path(meta['source']['path'])
            truth = source.parent / f'{bag}_truth.npz'
            ids = np.load(truth)['surface_front'].astype(int) if truth.is_file() else None
        except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile):
            ids = None
        if ids is None:
            return None
        counts += np.bincount(ids, minlength=len(SURFACES))[:len(SURFACES)]
    return counts / max(counts.sum(), 1.0)


def coverage(train: Dataset, evals: Sequence[Dataset]) -> Dict:
    """Return the coverage of the training set and the evaluation sets.

    {sets, quantities: {name: {bins, hist: {set: counts}, stats: {set: ...}}}, surfaces:
    {set: share or None}}.
    """
    sets = {'train': train, **{_name(d, i): d for i, d in enumerate(evals)}}
    values = {name: dataset_values(d) for name, d in sets.items()}
    for name, d in sets.items():
        if not len(values[name]['speed']):
            role = 'training' if name == 'train' else 'evaluation'
            raise UserError(f'{d.path} ({role} set) has no valid frame: every step is marked '
                            'invalid or has a non-finite state or action')
    out = {'sets': {name: {'path': relative(d.path), 'minutes': round(d.minutes(), 2),
                           'bags': len(d.ids)} for name, d in sets.items()},
           'quantities': {}, 'surfaces': {}}
    for q, unit in QUANTITIES.items():
        every = np.concatenate([v[q] for v in values.values()])
        lo, hi = (np.percentile(every, [0.1, 99.9]) if len(every) else (0.0, 1.0))
        bins = np.linspace(min(lo, 0.0), max(hi, lo + 1e-6), BINS + 1)
        low, high = np.percentile(values['train'][q], TAIL)
        entry = {'unit': unit, 'bins': bins.tolist(), 'train_range': [float(low), float(high)],
                 'hist': {}, 'stats': {}}
        for name, v in values.items():
            x = v[q]
            entry['hist'][name] = np.histogram(np.clip(x, bins[0], bins[-1]), bins)[0].tolist()
            entry['stats'][name] = {
                'frames': int(len(x)),
                'p5': float(np.percentile(x, 5)), 'p50': float(np.percentile(x, 50)),
                'p95': float(np.percentile(x, 95)),
                'outside_train': float(np.mean((x < low) | (x > high))) if len(x) else 0.0}
        out['quantities'][q] = entry
    for name, d in sets.items():
        share = surface_share(d)
        out['surfaces'][name] = None if share is None else share.tolist()
    return out


def _name(data: Dataset, i: int) -> str:
    return data.path.name or f'eval{i}'


def markdown(result: Dict, command: str) -> str:
    """Return the coverage report (tables) in Markdown."""
    sets = list(result['sets'])
    lines = ['# Training vs evaluation coverage', '', f'Produced by `{command}`.', '',
             'Per-frame quantities over every valid frame. "outside" = share of a set\'s '
             f"frames outside the training data's [{TAIL[0]} %, {TAIL[1]} %] range (0 = "
             'inside the trained domain).', '', '![coverage](coverage.png)', '',
             '| set | data | bags | minutes |', '|---|---|---|---|']
    lines += [f'| {n} | `{s["path"]}` | {s["bags"]} | {s["minutes"]:.1f} |'
              for n, s in result['sets'].items()]
    lines += ['', '| quantity | set | p5 | p50 | p95 | outside |', '|---|---|---|---|---|---|']
    for q, entry in result['quantities'].items():
        for n in sets:
            s = entry['stats'][n]
            lines.append(f'| {q} ({entry["unit"]}) | {n} | {s["p5"]:.3f} | {s["p50"]:.3f} | '
                         f'{s["p95"]:.3f} | {100 * s["outside_train"]:.1f} % |')
    lines += ['', 'Share of time per surface (ground truth of the simulator):', '',
              '| set | ' + ' | '.join(SURFACES) + ' |', '|---|' + '---|' * len(SURFACES)]
    for n, share in result['surfaces'].items():
        cells = ['-'] * len(SURFACES) if share is None else [f'{100 * x:.1f} %' for x in share]
        lines.append(f'| {n} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def figure(result: Dict, path: pathlib.Path) -> None:
    """Write the histograms (density per set) and the surface shares as one PNG."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from piaug_nav.core.fileio import atomic_path
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for ax, (q, entry) in zip(axes.flat, result['quantities'].items()):
        bins = np.asarray(entry['bins'])
        for n, counts in entry['hist'].items():
            counts = np.asarray(counts, float)
            ax.stairs(counts / max(counts.sum(), 1.0), bins, label=n,
                      lw=2.0 if n == 'train' else 1.2)
        ax.axvspan(*entry['train_range'], color='grey', alpha=0.12)
        ax.set_title(f'{q} ({entry["unit"]})', fontsize=9)
        ax.set_ylabel('share of frames', fontsize=8)
    ax = axes.flat[5]
    names = [n for n, s in result['surfaces'].items() if s is not None]
    width = 0.8 / max(len(names), 1)
    for i, n in enumerate(names):
        ax.bar(np.arange(len(SURFACES)) + i * width, result['surfaces'][n], width, label=n)
    ax.set_xticks(np.arange(len(SURFACES)) + 0.4 - width / 2, SURFACES)
    ax.set_title('surface (share of time)', fontsize=9)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle('Training vs evaluation coverage (grey: training 0.5-99.5 % range)',
                 fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format='png', dpi=90)
    plt.close(fig)
