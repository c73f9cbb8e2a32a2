"""Write the evaluation report: Markdown, CSV tables, PNG figures and a JSON summary.

Files in the report directory, for every horizon T: ``domains_T<T>.csv``,
``subgroups_T<T>.csv``, ``fig4_domains_T<T>.png``, ``fig5_kbm_vs_piaug_T<T>.png``; plus
``report.md`` (all tables, the data, the command) and ``results.json``.

The files are written into a hidden folder inside the report directory and moved in when all
are done: first the old ``report.md`` and ``results.json`` and the files of the old report
that this one does not write are removed, last the new ``results.json`` and ``report.md``
are moved in. An interrupted run leaves the old report whole, or (in the instant of the swap)
tables without a ``report.md``: never an old report beside new tables.
"""

import json
import os
import pathlib
import shutil
import tempfile
from typing import Dict, List

import numpy as np

from piaug_nav.core.dynamics.modelfile import portable
from piaug_nav.core.evaluation import figures, tables
from piaug_nav.core.evaluation.evaluate import HorizonResult
from piaug_nav.core.fileio import write_text_atomic


def _claims(domains: List[Dict], groups: List[Dict], names: Dict[str, str]) -> List[str]:
    """Return what the data say about the paper's claims (facts, no verdict words)."""
    piaug, kbm = names.get('piaug'), names.get('kbm')
    lines = []
    if piaug:
        for other in ('vanilla', 'pinn', 'kbm'):
            if not names.get(other):
                continue
            for row in domains[1:]:
                if row['n'] == 0:
                    lines.append(f'- {row["domain"]}: no sequences.')
                    continue
                lower = [m for m in tables.SHOWN if row[piaug][m] < row[names[other]][m]]
                lines.append(f'- {row["domain"]} (n = {row["n"]}): PIAug is lower than '
                             f'{names[other]} in {len(lower)} of 3 errors'
                             + (f' ({", ".join(lower)})' if lower else '') + '.')
    if piaug and kbm:
        for metric in tables.SHOWN:
            won, filled = tables.wins(groups, piaug, kbm, metric)
            lines.append(f'- {metric}: PIAug has the lower mean error than the KBM in {won} '
                         f'of {filled} non-empty (V, Theta, Psi) subgroups.')
    return lines


def targets(domains: List[Dict], groups: List[Dict], names: Dict[str, str]) -> List[Dict]:
    """Return issue 14's targets on position error, each {target, value, met}.

    PIAug <= the (fitted) KBM at V_low and <= 1.1 x it at V_med and V_high; PIAug below
    Vanilla and PINN at V_med and V_high; no (V, Theta, Psi) subgroup with PIAug above 1.5 x
    the KBM. ``names`` maps a method to its model (the first model of each method: the
    fitted KBM is listed before the lab-constant one). A target over no sequence is unmet.
    """
    piaug, kbm = names.get('piaug'), names.get('kbm')
    if not (piaug and kbm):
        return []
    rows = {r['domain']: r for r in domains}
    out = []

    def add(text: str, value: float, bound: float) -> None:
        out.append({'target': text, 'value': value, 'bound': bound,
                    'met': bool(np.isfinite(value) and value <= bound)})
    for domain, factor in (('V_low', 1.0), ('V_med', 1.1), ('V_high', 1.1)):
        r = rows[domain]
        add(f'{domain}: PIAug / {kbm} position <= {factor:g}',
            _ratio(r[piaug]['position'], r[kbm]['position']), factor)
    for other in ('vanilla', 'pinn'):
        if names.get(other):
            for domain in ('V_med', 'V_high'):
                r = rows[domain]
                value = _ratio(r[piaug]['position'], r[names[other]]['position'])
                out.append({'target': f'{domain}: PIAug / {names[other]} position < 1',
                            'value': value, 'bound': 1.0,
                            'met': bool(np.isfinite(value) and value < 1.0)})
    ratios = [(_ratio(g[piaug]['position'], g[kbm]['position']), g) for g in groups if g['n']]
    worst, group = max(ratios, key=lambda x: x[0] if np.isfinite(x[0]) else -1.0,
                       default=(float('nan'), None))
    where = f' (worst: {group["V"]}/{group["Theta"]}/{group["Psi"]}, n = {group["n"]})' \
        if group else ''
    add(f'every subgroup: PIAug / {kbm} position <= 1.5{where}', worst, 1.5)
    return out


def _ratio(a: float, b: float) -> float:
    return float(a / b) if np.isfinite(a) and np.isfinite(b) and b > 0 else float('nan')


def targets_markdown(rows: List[Dict]) -> str:
    """Return the targets as a Markdown table (met / missed with the measured ratio)."""
    return tables.markdown(['target (position error, mean over T)', 'ratio', 'result'],
                           [[r['target'], f'{r["value"]:.3f}', 'met' if r['met'] else 'missed']
                            for r in rows])


STAGE_PREFIX = '.report.partial-'  # the hidden folder the files are written into
SUMMARY_FILES = ('results.json', 'report.md')  # removed first, moved in last (this order)
REPORT_PATTERNS = ('domains_T*.csv', 'subgroups_T*.csv', 'fig4_domains_T*.png',
                   'fig5_kbm_vs_piaug_T*.png')  # the other files of a report


def write_report(results: List[HorizonResult], data, out: pathlib.Path, command: str,
                 seconds: float) -> Dict:
    """Write every file and return the JSON summary (the report replaces an old one whole)."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(f'{STAGE_PREFIX}*'):  # a killed run's
        shutil.rmtree(stale, ignore_errors=True)
    stage = pathlib.Path(tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=out))
    try:
        summary = _write_files(results, data, stage, command, seconds)
        _move_in(stage, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return summary


def _move_in(stage: pathlib.Path, out: pathlib.Path) -> None:
    """Replace the report in ``out`` by the files of ``stage`` (the summary files last)."""
    new = {p.name for p in stage.iterdir()}
    for name in reversed(SUMMARY_FILES):  # report.md first: it names the other files
        (out / name).unlink(missing_ok=True)
    for pattern in REPORT_PATTERNS:
        for old in out.glob(pattern):
            if old.name not in new and old.is_file():
                old.unlink()
    for name in sorted(new - set(SUMMARY_FILES)):
        os.replace(stage / name, out / name)
    for name in SUMMARY_FILES:
        os.replace(stage / name, out / name)


def _write_files(results: List[HorizonResult], data, out: pathlib.Path, command: str,
                 seconds: float) -> Dict:
    label = data.label or 'recorded data'
    summary = {'label': label, 'data': data.describe(), 'command': command, 'horizons': {}}
    models = ', '.join(f'`{m.name}` ({m.method})' for m in results[0].models) if results else ''

    lines = [f'# Dynamics model evaluation ({label})', '',
             f'Produced by `{command}` in {seconds:.0f} s.', '',
             f'Data: `{data.describe()["path"]}`: bags {", ".join(data.ids)} '
             f'({data.minutes():.1f} min). Models: {models}. Errors are averaged over the '
             'T steps of every sequence (paper V-A): position = L2 norm of the (x, y) error, '
             'yaw = |wrapped yaw error|, speed = |error of the body forward speed|; then '
             'averaged over the sequences of a group. Groups by the mean |v|, |pitch| and '
             "|yaw rate| of the ground truth with the thresholds of the paper's Table I "
             '(V low [0, 3], med (3, 5], high (5, 7] m/s; Theta and Psi low [0, 0.05], med '
             '(0.05, 0.12], high (0.12, 1.57]).', '']
    for result in results:
        names = [m.name for m in result.models]
        by_method: Dict[str, str] = {}
        for m in result.models:  # the first model of each method (fitted KBM before lab)
            by_method.setdefault(m.method, m.name)
        domains, groups = tables.domains(result), tables.subgroups(result)
        t = result.horizon
        write_text_atomic(out / f'domains_T{t}.csv', tables.to_csv(domains, ['domain'], names))
        write_text_atomic(out / f'subgroups_T{t}.csv',
                          tables.to_csv(groups, ['V', 'Theta', 'Psi'], names))
        figures.domain_bars(domains, names, f'T = {t} steps ({t / 10:g} s), {label}',
                            out / f'fig4_domains_T{t}.png')
        models = ', '.join(f'{m.name} ({m.method}, {m.seconds:.1f} s)' for m in result.models)
        lines += [f'## Horizon T = {t} ({t / 10:g} s)', '',
                  f'{len(result.windows)} sequences; {tables.beyond(result)} of them lie '
                  f'outside Table I (in no group). Models (rollout time): {models}.', '',
                  '### Per velocity domain (Fig. 4)', '',
                  f'![Fig. 4](fig4_domains_T{t}.png)', '',
                  tables.domain_markdown(domains, names), '']
        kbm, piaug = by_method.get('kbm'), by_method.get('piaug')
        if kbm and piaug:
            figures.heatmaps(groups, kbm, piaug, f'T = {t} steps, {label}',
                             out / f'fig5_kbm_vs_piaug_T{t}.png')
            lines += ['### KBM vs PIAug per (V, Theta, Psi) subgroup (Fig. 5)', '',
                      f'![Fig. 5](fig5_kbm_vs_piaug_T{t}.png)', '',
                      'Non-empty subgroups; change = (PIAug - KBM) / KBM.', '',
                      tables.subgroup_markdown(groups, kbm, piaug), '']
        claims = _claims(domains, groups, by_method)
        if claims:
            lines += ["### The paper's claims, measured", ''] + claims + ['']
        goals = targets(domains, groups, by_method)
        if goals:
            lines += ['### Targets of issue 14 (position error)', '',
                      f'The KBM here is `{by_method["kbm"]}` (the first KBM model given).', '',
                      targets_markdown(goals), '']
        summary['horizons'][str(t)] = {'sequences': len(result.windows), 'domains': domains,
                                       'subgroups': groups, 'claims': claims,
                                       'targets': goals}
    # no directory of the machine that made it (the working directory, <tmp>/, ~/)
    write_text_atomic(out / 'report.md', portable('\n'.join(lines)))
    write_text_atomic(out / 'results.json', json.dumps(portable(summary), indent=1,
                                                       default=float))
    return summary
