"""Write the evaluation report: Markdown, CSV tables, PNG figures and a JSON summary.

Files in the report directory, for every horizon T: ``domains_T<T>.csv``,
``subgroups_T<T>.csv``, ``fig4_domains_T<T>.png``, ``fig5_kbm_vs_piaug_T<T>.png``; plus
``report.md`` (all tables, the data, the command) and ``results.json``.
"""

import json
import pathlib
from typing import Dict, List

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


def write_report(results: List[HorizonResult], data, out: pathlib.Path, command: str,
                 seconds: float) -> Dict:
    """Write every file and return the JSON summary."""
    out.mkdir(parents=True, exist_ok=True)
    label = data.label or 'recorded data'
    summary = {'label': label, 'data': data.describe(), 'command': command, 'horizons': {}}
    lines = [f'# Dynamics model evaluation ({label})', '',
             f'Produced by `{command}` in {seconds:.0f} s.', '',
             f'Data: `{data.path}`: bags {", ".join(data.ids)}. Errors are averaged over the '
             'T steps of every sequence (paper V-A): position = L2 norm of the (x, y) error, '
             'yaw = |wrapped yaw error|, speed = |error of the body forward speed|; then '
             'averaged over the sequences of a group. Groups by the mean |v|, |pitch| and '
             "|yaw rate| of the ground truth with the thresholds of the paper's Table I "
             '(V low [0, 3], med (3, 5], high (5, 7] m/s; Theta and Psi low [0, 0.05], med '
             '(0.05, 0.12], high (0.12, 1.57]).', '']
    for result in results:
        names = [m.name for m in result.models]
        by_method = {m.method: m.name for m in result.models}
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
        summary['horizons'][str(t)] = {'sequences': len(result.windows), 'domains': domains,
                                       'subgroups': groups, 'claims': claims}
    write_text_atomic(out / 'report.md', '\n'.join(lines))
    write_text_atomic(out / 'results.json', json.dumps(summary, indent=1, default=float))
    return summary
