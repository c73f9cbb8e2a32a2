"""Data-scaling study (issue 14): error against the minutes of training data.

Position error at V_low and V_high for the fitted KBM, Vanilla, PINN and PIAug.

For every M in ``minutes``: the KBM is fitted and the three networks are trained on the first
M minutes of driving of the training dataset (spread over all of its worlds, ``Dataset.windows
(minutes=M)``), validated on the held-out worlds, and all four are evaluated at T = horizon on
the evaluation dataset. Every finished piece (model file, point result) is kept in the work
directory and skipped when the study runs again: it is resumable. Each point's folder records
the training settings its models are made with (``settings.json``; the result carries these
and the evaluation settings): a result made on other evaluation data or at another horizon is
evaluated again from the kept models; models made with other training settings (data,
minutes, epochs, patience, the --config file's content) are refused with a message, never
reused under the new labels.
"""

import json
import math
import pathlib
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from piaug_nav.core import paths
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import file_digest, write_text_atomic

SETTINGS = 'settings.json'

METHODS = ('kbm', 'vanilla', 'pinn', 'piaug')
DOMAINS = ('V_low', 'V_high')


def point_dir(work: pathlib.Path, minutes: float) -> pathlib.Path:
    """Return the work directory of one data size."""
    return work / f'min{minutes:g}'


def _digest(path: pathlib.Path) -> str:
    """Return the SHA-256 of a file's bytes ('' when it cannot be read)."""
    try:
        return file_digest(path)
    except OSError:
        return ''


def settings(minutes: float, args) -> Dict:
    """Return what a point's pieces depend on: {'train': {...}, 'evaluate': {...}}.

    Datasets by the digest of their dataset.json (bags, parameters: their content, wherever
    they are), the --config file by the digest of its bytes.
    """
    def dataset(path: str) -> str:
        return _digest(pathlib.Path(path) / 'dataset.json')
    return {'train': {'--data': dataset(args.data), '--val-data': dataset(args.val_data),
                      '--config': _digest(paths.resolve(str(args.config))),
                      '--minutes': minutes, '--epochs': args.epochs,
                      '--patience': args.patience},
            'evaluate': {'--eval-data': dataset(args.eval_data), '--horizon': args.horizon}}


def _read_json(path: pathlib.Path) -> Optional[Dict]:
    try:
        value = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def _changes(old: Dict, new: Dict) -> str:
    words = []
    for key, value in new.items():
        if old.get(key) != value:
            words.append(f'{key}: other content' if isinstance(value, str)
                         else f'{key} {old.get(key)} there, {value} now')
    return ', '.join(words)


def check_point(folder: pathlib.Path, wanted: Dict) -> None:
    """Raise UserError when ``folder`` holds models made with other training settings.

    A folder with pieces but no settings record (an older piaug's, or not the study's) is
    refused too: what its models were made with is not known.
    """
    if not folder.is_dir():
        return
    stored = _read_json(folder / SETTINGS)
    pieces = [p for p in folder.iterdir() if p.name != SETTINGS and not p.name.startswith('.')]
    if stored is None:
        if pieces:
            raise UserError(f'--work {folder} holds results without a record of their '
                            'settings: delete it or give another --work')
        return
    if stored.get('train') != wanted['train']:
        raise UserError(f'--work {folder} holds models made with other settings '
                        f'({_changes(stored.get("train") or {}, wanted["train"])}): delete it '
                        'or give another --work')


def run_point(minutes: float, args, log: Callable[[str], None]) -> Dict:
    """Fit, train and evaluate one data size (each piece skipped when already done)."""
    folder = point_dir(args.work, minutes)
    wanted = settings(minutes, args)
    check_point(folder, wanted)
    result_path = folder / 'result.json'
    if result_path.is_file():
        old = _read_json(result_path)
        if old is not None and old.get('settings') == wanted:
            log(f'[scaling] {minutes:g} min: done earlier')
            return old
        before = ((old or {}).get('settings') or {}).get('evaluate') or {}
        log(f'[scaling] {minutes:g} min: the result was made with other settings '
            f'({_changes(before, wanted["evaluate"]) or "not recorded"}): evaluating again')
        result_path.unlink()
    folder.mkdir(parents=True, exist_ok=True)
    if _read_json(folder / SETTINGS) is None:  # what the models here are made with
        write_text_atomic(folder / SETTINGS, json.dumps({'train': wanted['train']}, indent=1))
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
    result = {'minutes': minutes, **evaluate_point(folder, args.eval_data, args.horizon),
              'settings': wanted}
    write_text_atomic(result_path, json.dumps(result, indent=1))
    return result


def _call(command: List[str]) -> None:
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
