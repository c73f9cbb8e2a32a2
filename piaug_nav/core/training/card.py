"""Markdown model cards: what a model file is, how it was made, its constants and metrics."""

import json
from typing import Any, Dict, Iterable, List

from piaug_nav.core.dynamics.modelfile import portable
from piaug_nav.core.fileio import write_text_atomic


def _value(value: Any) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    if isinstance(value, (list, tuple)) and len(value) > 8:
        return f'{len(value)} values'
    return json.dumps(value) if isinstance(value, (list, dict)) else str(value)


def table(rows: Dict[str, Any]) -> List[str]:
    """Return the lines of a two-column Markdown table of ``rows``."""
    return ['| name | value |', '|---|---|'] + [f'| {k} | `{_value(v)}` |'
                                                for k, v in rows.items()]


def write_card(path, title: str, intro: Iterable[str], command: str,
               sections: Dict[str, Dict[str, Any]], model_path: str) -> None:
    """Write the card: title, intro paragraphs, the command, one table per section, usage."""
    lines = [f'# Model card: {title}', '']
    for paragraph in intro:
        lines += [paragraph, '']
    lines += ['Produced by (run in the repository root):', '', '```bash', command, '```', '']
    for name, rows in sections.items():
        lines += [f'## {name}', ''] + table(rows) + ['']
    lines += ['## Use', '', '```python',
              'from piaug_nav.core.dynamics.modelfile import load_model',
              f"model = load_model('{model_path}', 'cpu')  # validated model file",
              'context = model.encode(state, image, maps)  # [B,16], [B,3,128,128], [B,7,64,64]',
              'states = model.rollout(context, state, actions)  # [K,T,2] -> [K,T,16]', '```',
              '', 'Contract and state layout: `docs/conventions.md`.', '']
    # no directory of the machine that made it (the model file's metadata is cleaned alike)
    write_text_atomic(path, portable('\n'.join(lines)))
