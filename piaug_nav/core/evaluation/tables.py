"""Aggregate per-sequence errors by Table I group and write Markdown and CSV tables.

- velocity domains (Fig. 4): sequences grouped by V level alone (low, med, high);
- subgroups (Fig. 5): the 27 (V, Theta, Psi) level combinations.
A mean over no sequence is NaN (written ``-``); sequences beyond Table I (level 3, e.g.
mean |v| > 7 m/s) are in no group and counted separately.
"""

import csv
import io
import itertools
from typing import Dict, List, Sequence, Tuple

import numpy as np

from piaug_nav.core.data.groups import LEVELS
from piaug_nav.core.evaluation.evaluate import HorizonResult
from piaug_nav.core.evaluation.metrics import METRICS, UNITS

SHOWN = ('position', 'yaw', 'speed')  # the paper's three errors
GROUP_LEVELS = LEVELS[:3]


def _mean(values: np.ndarray, mask: np.ndarray) -> float:
    return float(values[mask].mean()) if mask.any() else float('nan')


def domains(result: HorizonResult) -> List[Dict]:
    """Return one row per V domain: {domain, n, <model>: {metric: mean}}."""
    v = result.windows.groups['V']
    rows = []
    for i, name in enumerate(GROUP_LEVELS):
        mask = v == i
        rows.append({'domain': f'V_{name}', 'n': int(mask.sum()),
                     **{m.name: {k: _mean(m.errors[k], mask) for k in METRICS}
                        for m in result.models}})
    return rows


def subgroups(result: HorizonResult) -> List[Dict]:
    """Return one row per (V, Theta, Psi) level combination (27 rows)."""
    g = result.windows.groups
    rows = []
    for a, b, c in itertools.product(range(3), repeat=3):
        mask = (g['V'] == a) & (g['Theta'] == b) & (g['Psi'] == c)
        rows.append({'V': GROUP_LEVELS[a], 'Theta': GROUP_LEVELS[b], 'Psi': GROUP_LEVELS[c],
                     'n': int(mask.sum()),
                     **{m.name: {k: _mean(m.errors[k], mask) for k in METRICS}
                        for m in result.models}})
    return rows


def beyond(result: HorizonResult) -> int:
    """Return how many sequences fall outside Table I (any attribute above its high bound)."""
    g = result.windows.groups
    return int(((g['V'] > 2) | (g['Theta'] > 2) | (g['Psi'] > 2)).sum())


def fmt(value: float, metric: str) -> str:
    """Return a table cell: 3 decimals (yaw 4), '-' for NaN."""
    if not np.isfinite(value):
        return '-'
    return f'{value:.4f}' if metric == 'yaw' else f'{value:.3f}'


def markdown(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """Return a Markdown table."""
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    return '\n'.join(lines + ['| ' + ' | '.join(str(c) for c in row) + ' |' for row in rows])


def domain_markdown(rows: List[Dict], names: List[str]) -> str:
    """Return one Markdown table per metric: rows V domains, columns models (best in bold)."""
    out = []
    for metric in SHOWN:
        body = []
        for row in rows:
            values = [row[n][metric] for n in names]
            best = np.nanmin(values) if np.isfinite(values).any() else None
            cells = [f'**{fmt(v, metric)}**' if best is not None and v == best
                     else fmt(v, metric) for v in values]
            body.append([row['domain'], row['n']] + cells)
        out.append(f'{metric} error ({UNITS[metric]}, mean over the horizon)\n\n'
                   + markdown(['V domain', 'sequences'] + names, body))
    return '\n\n'.join(out)


def change(new: float, old: float) -> str:
    """Return the relative change of ``new`` against ``old`` in percent."""
    if not (np.isfinite(new) and np.isfinite(old)) or old == 0:
        return '-'
    return f'{100.0 * (new - old) / old:+.0f} %'


def subgroup_markdown(rows: List[Dict], kbm: str, piaug: str) -> str:
    """Return the KBM vs PIAug table of the non-empty subgroups."""
    header = ['V', 'Theta', 'Psi', 'n'] + [f'{m} {n}' for m in SHOWN for n in (kbm, piaug)] \
        + [f'{m} change' for m in SHOWN]
    body = []
    for row in rows:
        if row['n'] == 0:
            continue
        cells = [fmt(row[n][m], m) for m in SHOWN for n in (kbm, piaug)]
        body.append([row['V'], row['Theta'], row['Psi'], row['n']] + cells
                    + [change(row[piaug][m], row[kbm][m]) for m in SHOWN])
    return markdown(header, body)


def wins(rows: List[Dict], a: str, b: str, metric: str) -> Tuple[int, int]:
    """Return (groups where ``a`` has the lower mean error than ``b``, non-empty groups)."""
    filled = [r for r in rows if r['n'] > 0]
    return sum(r[a][metric] < r[b][metric] for r in filled), len(filled)


def to_csv(rows: List[Dict], keys: Sequence[str], names: List[str]) -> str:
    """Return CSV text: the key columns, n, then <model>_<metric> for every model and metric."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(list(keys) + ['n'] + [f'{n}_{m}' for n in names for m in METRICS])
    for row in rows:
        writer.writerow([row[k] for k in keys] + [row['n']]
                        + [f'{row[n][m]:.6g}' for n in names for m in METRICS])
    return buffer.getvalue()
