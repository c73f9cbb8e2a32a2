"""Data-scaling study (issue 14): error against the minutes of training data.

Position error at V_low and V_high for the fitted KBM, Vanilla, PINN and PIAug.

For every M in ``minutes``: the KBM is fitted and the three networks are trained on the first
M minutes of driving of the training dataset (spread over all of its worlds, ``Dataset.windows
(minutes=M)``), validated on the held-out worlds, and all four are evaluated at T = horizon on
the evaluation dataset. Every finished piece (model file, point result) is kept in the work
directory and skipped when the study runs again: it is resumable.
"""

import json
import math
import pathlib
from typing import Callable, Dict, List, Sequence

import numpy as np

from piaug_nav.core.fileio import write_text_atomic

METHODS = ('kbm', 'vanilla', 'pinn', 'piaug')
DOMAINS = ('V_low', 'V_high')


def point_dir(work: pathlib.Path, minutes: float) -> pathlib.Path:
    """Return the work directory of one data size."""
    return work / f'min{minutes:g}'


def run_point(minutes: float, args, log: Callable[[str], None]) -> Dict:
    """Fit, train and evaluate one data size (each piece skipped when already done)."""
    folder = point_dir(args.work, minutes)
    result_path = folder / 'result.json'
    if result_path.is_file():
        log(f'[scaling] {minutes:g} min: done earlier')
        return json.loads(result_path.read_text())
    folder.mkdir(parents=True, exist_ok=True)
    py: List[str] = []  # piaug sub-commands, run in this process (train --nproc > 1: torchrun)
    kbm = folder / 'kbm.pt'
    if not kbm.is_file():
        log(f'[scaling] {minutes:g} min: fit-kbm')
        _call(py + ['fit-kbm', '--data', args.data, '--split', 'all', '--val-data',
                    args.val_data, '--minutes', f'{minutes:g}', '--out', str(kbm),
                    '--config', str(args.config)])
    for method in METHODS[1:]:
        out = folder / f'{method}.pt'
        if out.is_file():
            continue
        log(f'[scaling] {minutes:g} min: train {method}')
        ckpt = folder / method / 'checkpoint.pt'
        _call(py + ['train', '--quiet', '--method', method, '--data', args.data,
                    '--val-data', args.val_data, '--minutes', f'{minutes:g}',
                    '--epochs', str(args.epochs), '--patience', str(args.patience),
                    '--config', str(args.config), '--kbm-model', str(kbm),
                    '--nproc', str(args.nproc), '--checkpoint', str(ckpt), '--out', str(out)]
              + (['--resume'] if ckpt.is_file() else []))
    log(f'[scaling] {minutes:g} min: evaluate')
    result = {'minutes': minutes, **evaluate_point(folder, args.eval_data, args.horizon)}
    write_text_atomic(result_path, json.dumps(result, indent=1))
    return result


def _call(command: List[str]) -> None:
    from piaug_nav.core.errors import UserError
    from piaug_nav.tools import cli
    code = cli.main(command)
    if code:
        raise UserError(f'piaug {" ".join(command[:3])} ... failed with exit code {code}')


def evaluate_point(folder: pathlib.Path, eval_data: str, horizon: int) -> Dict:
    """Return {method: {domain: mean position error}, 'n': {domain: sequences}}."""
    from piaug_nav.core.data.dataset import Dataset
    from piaug_nav.core.dynamics.modelfile import load_model
    from piaug_nav.core.evaluation.evaluate import evaluate, EvaluateConfig
    from piaug_nav.core.evaluation.tables import domains
    data = Dataset(eval_data)
    models = [load_model(folder / f'{m}.pt') for m in METHODS]
    result = evaluate(models, data, EvaluateConfig(horizons=(horizon,)))[0]
    rows = {r['domain']: r for r in domains(result)}
    out: Dict = {'n': {d: rows[d]['n'] for d in DOMAINS}}
    for method, model in zip(METHODS, models):
        out[method] = {d: rows[d][model.model_name]['position'] for d in DOMAINS}
        if method != 'kbm':
            out.setdefault('train_minutes', model.metadata['data']['minutes_used'])
            out.setdefault('b_d_sequences', {})[method] = \
                model.metadata['data']['b_d_sequences']
    return out


def markdown(points: Sequence[Dict], command: str, horizon: int) -> str:
    """Return the study's table."""
    lines = ['# Data-scaling study (position error against minutes of training data)', '',
             f'Produced by `{command}`. Position error (m, mean over T = {horizon}) on the '
             'evaluation set, per velocity domain; every model of a row is trained (the KBM '
             'fitted) on the first M minutes of the low-speed training data, spread over all '
             'its worlds.', '', '![scaling](scaling.png)', '',
             '| minutes | domain | n | ' + ' | '.join(METHODS) + ' |',
             '|---|---|---|' + '---|' * len(METHODS)]
    for p in points:
        for d in DOMAINS:
            cells = [_fmt(p[m][d]) for m in METHODS]
            lines.append(f'| {p["minutes"]:g} | {d} | {p["n"][d]} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def _fmt(value: float) -> str:
    return '-' if value is None or not math.isfinite(value) else f'{value:.3f}'


def figure(points: Sequence[Dict], path: pathlib.Path, horizon: int) -> None:
    """Write the PNG: one panel per domain, error against minutes (log x), one line each."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from piaug_nav.core.fileio import atomic_path
    fig, axes = plt.subplots(1, len(DOMAINS), figsize=(10, 3.8))
    x = [p['minutes'] for p in points]
    for ax, d in zip(axes, DOMAINS):
        for m in METHODS:
            ax.plot(x, [p[m][d] for p in points], 'o-', label=m)
        ax.set_xscale('log')
        ax.set_xticks(x, [f'{v:g}' for v in x])
        ax.set_xlabel('minutes of low-speed training data')
        ax.set_ylabel(f'position error (m), T = {horizon}')
        ax.set_title(d)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format='png', dpi=90)
    plt.close(fig)


def finite(values) -> bool:
    """Return True when every value is a finite number."""
    return bool(np.isfinite(np.asarray(values, float)).all())
