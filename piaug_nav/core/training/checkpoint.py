"""Training checkpoints: written atomically every epoch, carrying their config (nanoGPT)."""

import pathlib
from typing import Any, Dict, List, Tuple
import warnings
import zipfile

import torch

from piaug_nav.core.config import flatten
from piaug_nav.core.dynamics.network import PIAugNet
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import atomic_path, same_file
from piaug_nav.core.training.config import LAMBDA_FIELDS, TrainConfig


# Settings that do not change what a run computes: threads, and patience (it only decides
# when to stop, so a run that stopped early can be continued with more of it; the epochs
# must stay, they set the learning-rate schedule).
FREE = ('threads', 'patience')


# Settings that are paths: compared as the files they name (./data/train, data/train/ and
# its absolute path are one dataset).
PATHS = ('data', 'val_data', 'out', 'checkpoint', 'kbm_model', 'config')


def same_path(a: Any, b: Any) -> bool:
    """Tell whether two settings are equal, paths compared as the files they name."""
    if not (isinstance(a, str) and isinstance(b, str)) or not a or not b:
        return a == b
    return same_file(a, b)


def _comparable(config: Dict[str, Any]) -> Dict[str, Any]:
    """Return the settings that decide what a run computes.

    The physics-loss weight as the run's method uses it (``lambda_PI``), not the weights of
    every method: a PINN run does not read ``lambda_pi_piaug``, and a checkpoint made before
    that setting existed trained PIAug at ``lambda_pi``.
    """
    out = {k: v for k, v in config.items()
           if k not in FREE and k not in LAMBDA_FIELDS.values()}
    field = LAMBDA_FIELDS.get(config.get('method'))
    out['lambda_PI'] = config.get(field, config.get('lambda_pi')) if field else 0.0
    return out


def changed_settings(made: Dict[str, Any], cfg: TrainConfig) -> List[str]:
    """Return 'name: was -> now' for every setting (``FREE`` aside) that differs."""
    now, then = _comparable(flatten(cfg)), _comparable(made)
    out = []
    for k in sorted(set(now) | set(then)):
        was, new = then.get(k), now.get(k)
        if not (same_path(was, new) if k in PATHS else was == new):
            out.append(f'{k}: {was!r} -> {new!r}')
    return out


def owner(path: pathlib.Path) -> Dict[str, Any]:
    """Return the settings a checkpoint was made with ({} if unreadable or none)."""
    try:
        state = torch.load(path, map_location='cpu', weights_only=True)
    except Exception:  # noqa: B902 - any unreadable file: no owner to protect
        return {}
    config = state.get('config') if isinstance(state, dict) else None
    return config if isinstance(config, dict) else {}


def save(path: pathlib.Path, cfg: TrainConfig, net: PIAugNet, optimiser,
         history: List[Dict], seconds: float) -> None:
    """Write the checkpoint atomically: it carries its config (nanoGPT)."""
    state = {'config': flatten(cfg), 'epoch': len(history), 'model': net.state_dict(),
             'optimizer': optimiser.state_dict(), 'history': history, 'seconds': seconds}
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


# What ``save`` writes, and the type of each entry.
KEYS = {'config': dict, 'epoch': int, 'model': dict, 'optimizer': dict, 'history': list,
        'seconds': (int, float)}


def _is_torchscript(path: pathlib.Path) -> bool:
    """Return whether ``path`` is a TorchScript archive (a model file, not a checkpoint)."""
    try:
        with zipfile.ZipFile(path) as archive:
            return any(name.endswith('/constants.pkl') for name in archive.namelist())
    except (OSError, zipfile.BadZipFile, ValueError):
        return False


def _read(path: pathlib.Path, keys: Dict[str, Any], what: str,
          kind: str = 'a piaug train checkpoint') -> Dict[str, Any]:
    """Return the dict that ``torch.save`` wrote to ``path``; raise UserError if it is not.

    Loaded with ``weights_only``: a checkpoint holds tensors, numbers, strings, lists and
    dicts only, and unpickling anything else would run code from the file.
    :param keys: the entries the dict must have, and their types
    :param what: the start of the message (``--resume: <path>``)
    :param kind: what the file should be, for the message
    """
    try:
        with warnings.catch_warnings():  # torch warns about a TorchScript archive
            warnings.simplefilter('ignore')
            state = torch.load(path, map_location='cpu', weights_only=True)
    except Exception:
        if _is_torchscript(path):
            raise UserError(f'{what} is a TorchScript model file, not {kind}') from None
        raise UserError(f'{what} is not {kind} (it cannot be read as one)') from None
    if not isinstance(state, dict):
        raise UserError(f'{what} is not {kind} (it holds a {type(state).__name__}, not a '
                        'dict)')
    missing = [k for k in keys if k not in state]
    wrong = [k for k, tp in keys.items() if k in state and (
        not isinstance(state[k], tp) or isinstance(state[k], bool))]
    if missing or wrong:
        detail = '; '.join(part for part in (
            f'no {", ".join(missing)}' if missing else '',
            f'wrong type of {", ".join(wrong)}' if wrong else '') if part)
        raise UserError(f'{what} is not {kind} ({detail})')
    return state


def check_resumable(path: pathlib.Path, cfg: TrainConfig) -> Dict:
    """Return the checkpoint's state; raise UserError unless ``cfg`` can resume from it.

    Missing, unreadable, damaged (history, non-finite weights) or made with other settings.
    ``piaug train --nproc N`` calls it before the processes start, so the refusal is one line.
    """
    if not path.is_file():
        raise UserError(f'--resume: no checkpoint at {path}')
    state = _read(path, KEYS, f'--resume: {path}')
    if state['epoch'] != len(state['history']) or state['epoch'] < 0:
        raise UserError(f'--resume: {path} is damaged: epoch {state["epoch"]} but '
                        f'{len(state["history"])} epoch(s) of history')
    changed = changed_settings(state['config'], cfg)
    if changed:
        raise UserError(f'--resume: the checkpoint was made with other settings '
                        f'({"; ".join(changed)})')
    bad = [k for k, v in state['model'].items()
           if isinstance(v, torch.Tensor) and v.is_floating_point() and not bool(
               torch.isfinite(v).all())]
    if bad:  # damaged in place: it loads, and training would go on from NaN
        more = f' and {len(bad) - 3} more' if len(bad) > 3 else ''
        raise UserError(f'--resume: {path} is damaged: non-finite weights in '
                        f'{", ".join(bad[:3])}{more}')
    return state


def load(path: pathlib.Path, cfg: TrainConfig, net: PIAugNet,
         optimiser) -> Tuple[int, List[Dict], float]:
    """Restore model and optimiser; return (epochs done, history, training seconds)."""
    state = check_resumable(path, cfg)
    try:
        net.load_state_dict(state['model'])
        optimiser.load_state_dict(state['optimizer'])
    except (RuntimeError, KeyError, ValueError, TypeError, IndexError) as exc:
        raise UserError(f'--resume: the weights or optimiser state of {path} do not fit the '
                        f'network: {str(exc).splitlines()[0] if str(exc) else exc!r}') from None
    return state['epoch'], list(state['history']), float(state['seconds'])


def check_fresh(path: pathlib.Path, model: pathlib.Path) -> None:
    """Raise UserError if a fresh run would replace another run's checkpoint at ``path``."""
    if not path.is_file():
        return
    made = owner(path)
    theirs = str(made.get('out') or f'models/{made.get("method")}.pt')
    if made and not same_path(theirs, str(model)):
        raise UserError(f'{path} is the checkpoint of another run (--out {theirs}): give this '
                        'run its own --checkpoint, or resume that one')


def best_path(path: pathlib.Path) -> pathlib.Path:
    """Return where the best epoch's weights of the checkpoint ``path`` are kept."""
    return pathlib.Path(path).with_name('best.pt')


def save_best(path: pathlib.Path, net: PIAugNet, epoch: int) -> None:
    """Write the weights of the best epoch so far atomically."""
    with atomic_path(path) as tmp:
        torch.save({'epoch': epoch, 'model': net.state_dict()}, tmp)


def load_best(path: pathlib.Path, net: PIAugNet, epoch: int) -> None:
    """Load the best weights into ``net``; they must be those of ``epoch``."""
    state = _read(path, {'epoch': int, 'model': dict}, str(path), 'a file of best weights')
    if state['epoch'] != epoch:
        raise UserError(f'{path} holds epoch {state["epoch"]}, the history says {epoch}: '
                        'delete the run directory and train again')
    try:
        net.load_state_dict(state['model'])
    except (RuntimeError, KeyError, ValueError, TypeError) as exc:
        raise UserError(f'{path}: the best weights do not fit the network: '
                        f'{str(exc).splitlines()[0] if str(exc) else exc!r}') from None
