"""Training checkpoints: written atomically every epoch, carrying their config (nanoGPT)."""

import pathlib
from typing import Any, Dict, List, Tuple

import torch

from piaug_nav.core.config import flatten
from piaug_nav.core.dynamics.network import PIAugNet
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import atomic_path
from piaug_nav.core.training.config import TrainConfig


# Settings that do not change what a run computes: threads, and patience (it only decides
# when to stop, so a run that stopped early can be continued with more of it; the epochs
# must stay, they set the learning-rate schedule).
FREE = ('threads', 'patience')


def _comparable(config: Dict[str, Any]) -> Dict[str, Any]:
    return {k: v for k, v in config.items() if k not in FREE}


def save(path: pathlib.Path, cfg: TrainConfig, net: PIAugNet, optimiser,
         history: List[Dict], seconds: float) -> None:
    """Write the checkpoint atomically: it carries its config (nanoGPT)."""
    state = {'config': flatten(cfg), 'epoch': len(history), 'model': net.state_dict(),
             'optimizer': optimiser.state_dict(), 'history': history, 'seconds': seconds}
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def load(path: pathlib.Path, cfg: TrainConfig, net: PIAugNet,
         optimiser) -> Tuple[int, List[Dict], float]:
    """Restore model and optimiser; return (epochs done, history, training seconds)."""
    if not path.is_file():
        raise UserError(f'--resume: no checkpoint at {path}')
    try:
        state = torch.load(path, map_location='cpu', weights_only=False)
    except Exception:
        raise UserError(f'--resume: {path} is not a readable checkpoint') from None
    if _comparable(state['config']) != _comparable(flatten(cfg)):
        changed = sorted(k for k, v in _comparable(flatten(cfg)).items()
                         if state['config'].get(k) != v)
        raise UserError(f'--resume: the checkpoint was made with other settings '
                        f'({", ".join(changed)})')
    net.load_state_dict(state['model'])
    optimiser.load_state_dict(state['optimizer'])
    return int(state['epoch']), list(state['history']), float(state['seconds'])


def best_path(path: pathlib.Path) -> pathlib.Path:
    """Return where the best epoch's weights of the checkpoint ``path`` are kept."""
    return pathlib.Path(path).with_name('best.pt')


def save_best(path: pathlib.Path, net: PIAugNet, epoch: int) -> None:
    """Write the weights of the best epoch so far atomically."""
    with atomic_path(path) as tmp:
        torch.save({'epoch': epoch, 'model': net.state_dict()}, tmp)


def load_best(path: pathlib.Path, net: PIAugNet, epoch: int) -> None:
    """Load the best weights into ``net``; they must be those of ``epoch``."""
    try:
        state = torch.load(path, map_location='cpu', weights_only=False)
    except Exception:
        raise UserError(f'{path}: the best weights are not readable') from None
    if int(state['epoch']) != epoch:
        raise UserError(f'{path} holds epoch {state["epoch"]}, the history says {epoch}: '
                        'delete the run directory and train again')
    net.load_state_dict(state['model'])
