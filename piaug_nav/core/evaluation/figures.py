"""Figures like the paper's Fig. 4 and Fig. 5.

Fig. 4: each model's errors per velocity domain. Fig. 5: KBM vs PIAug heatmaps over
(V, Theta) at Psi low and (V, Psi) at Theta low, with the sequence count in each cell.
matplotlib with the Agg backend (no display); PNG files written atomically.
"""

from typing import Dict, List

import numpy as np

from piaug_nav.core.evaluation.metrics import UNITS
from piaug_nav.core.evaluation.tables import GROUP_LEVELS, SHOWN
from piaug_nav.core.fileio import atomic_path


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format='png', dpi=110, bbox_inches='tight')


def domain_bars(rows: List[Dict], names: List[str], title: str, path) -> None:
    """Write Fig. 4: grouped bars of each model's error per V domain, one panel per metric."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(SHOWN), figsize=(4.4 * len(SHOWN), 3.6),
                             gridspec_kw={'wspace': 0.32})
    x = np.arange(len(rows))
    width = 0.8 / max(len(names), 1)
    for ax, metric in zip(axes, SHOWN):
        for i, name in enumerate(names):
            values = [row[name][metric] for row in rows]
            ax.bar(x + (i - (len(names) - 1) / 2) * width, values, width, label=name)
        ax.set_xticks(x, [f'{r["domain"]}\n(n={r["n"]})' for r in rows])
        ax.set_ylabel(f'{metric} error ({UNITS[metric]})')
        ax.grid(axis='y', alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    _save(fig, path)
    plt.close(fig)


def _grid(rows: List[Dict], model: str, metric: str, fixed: str, axis: str):
    """Return (values (3, 3), counts (3, 3)): rows V levels, columns ``axis`` levels."""
    values, counts = np.full((3, 3), np.nan), np.zeros((3, 3), int)
    for row in rows:
        if row[fixed] != 'low':
            continue
        i, j = GROUP_LEVELS.index(row['V']), GROUP_LEVELS.index(row[axis])
        values[i, j], counts[i, j] = row[model][metric], row['n']
    return values, counts


def heatmaps(rows: List[Dict], kbm: str, piaug: str, title: str, path) -> None:
    """Write Fig. 5: per metric, KBM and PIAug on V x Theta (Psi low) and V x Psi (Theta low)."""
    plt = _pyplot()
    panels = [(kbm, 'Psi', 'Theta'), (piaug, 'Psi', 'Theta'), (kbm, 'Theta', 'Psi'),
              (piaug, 'Theta', 'Psi')]
    fig, axes = plt.subplots(len(SHOWN), 4, figsize=(16, 3.4 * len(SHOWN)),
                             gridspec_kw={'wspace': 0.45, 'hspace': 0.35})
    cmap = plt.get_cmap('viridis').with_extremes(bad='black')  # black: no sequence
    for r, metric in enumerate(SHOWN):
        grids = [_grid(rows, m, metric, f, a) for m, f, a in panels]
        finite = np.concatenate([g[0][np.isfinite(g[0])] for g in grids] + [np.zeros(0)])
        vmax = float(finite.max()) if len(finite) else 1.0
        for c, ((model, fixed, axis), (values, counts)) in enumerate(zip(panels, grids)):
            ax = axes[r, c]
            image = ax.imshow(np.ma.masked_invalid(values), cmap=cmap, vmin=0.0, vmax=vmax,
                              origin='lower')
            for i in range(3):
                for j in range(3):
                    text = '' if counts[i, j] == 0 else f'{values[i, j]:.2f}\nn={counts[i, j]}'
                    dark = counts[i, j] == 0 or values[i, j] < 0.6 * vmax
                    ax.text(j, i, text, ha='center', va='center', fontsize=8,
                            color='white' if dark else 'black')
            ax.set_xticks(range(3), [f'{axis}_{lv}' for lv in GROUP_LEVELS], fontsize=8)
            ax.set_yticks(range(3), [f'V_{lv}' for lv in GROUP_LEVELS], fontsize=8)
            ax.set_title(f'{model}: {metric} ({UNITS[metric]}), {fixed} low', fontsize=9)
        fig.colorbar(image, ax=list(axes[r]), shrink=0.8)
    fig.suptitle(title, fontsize=10)
    _save(fig, path)
    plt.close(fig)
