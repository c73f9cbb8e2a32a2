"""Statistics of the training data: the network's normalisation and the loss scales.

Computed from training sequences only (a seeded sample of B_D). The network normalises its
state input in the initial heading frame and predicts per-step state deltas in that frame
(``dynamics.network``), so those are what the statistics describe. For PINN and PIAug the
state and delta statistics also cover B_P as the network is trained on it (``physics``:
X_P and the KBM rollout from it); for PIAug that is the velocity range of the augmented
states, which would otherwise sit many standard deviations out, in the saturated range of
the state encoder's tanh.
"""

from typing import Callable, Dict, NamedTuple, Optional, Tuple

import numpy as np
import torch
from torch import Tensor

from piaug_nav.core.data.dataset import Dataset, Windows
from piaug_nav.core.dynamics.network import heading_frame, rotate_channels
from piaug_nav.core.dynamics.state import network_to_kbm
from piaug_nav.core.errors import UserError
from piaug_nav.core.training.losses import kbm_residual

CHUNK = 256
MIN_SCALE = 1e-2  # floor of a loss scale (m, rad, m/s, rad/s): noise-only dimensions


class Statistics(NamedTuple):
    """Normalisation {name: (mean, std)} and loss scales (16,), (5,)."""

    normalisation: Dict[str, Tuple[Tensor, Tensor]]
    data_scale: Tensor
    kbm_scale: Tensor
    windows: int


def _moments(x: Tensor) -> Tuple[Tensor, Tensor]:
    """Return the per-column mean and std (std 1 where a column is constant)."""
    x = x.double()
    mean, std = x.mean(0), x.std(0, unbiased=False)
    return mean.float(), torch.where(std > 1e-6, std, torch.ones_like(std)).float()


def _channels(x: Tensor) -> Tensor:
    return x.transpose(0, 1).reshape(x.shape[1], -1).t()


def _local_steps(path: Tensor) -> Tuple[Tensor, Tensor]:
    """Return (X_k in its heading frame (B, 16), per-step deltas in that frame (B * T, 16))."""
    local, c, s = heading_frame(path[:, 0])
    step = path[:, 1:] - path[:, :-1]
    return local, rotate_channels(step, c[:, None], -s[:, None]).reshape(-1, 16)


def compute(dataset: Dataset, windows: Windows, count: int, seed: int, units: str = 'raw',
            physics: Optional[Callable[[object], Tensor]] = None) -> Statistics:
    """Return the statistics of up to ``count`` sequences of ``windows`` (seeded sample).

    Loss scales are 1 for ``units`` 'raw' (Eq. 2 in physical units), else the per-dimension
    spread of Y_k - X_k over the horizon (floored at ``MIN_SCALE``).
    :param physics: batch -> (B, T + 1, 16) path of B_P, whose states and deltas are added
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) \
            or not 0 <= seed < 2 ** 63:
        raise UserError(f'seed must be an integer in [0, 2^63), got {seed!r}')
    rng = np.random.default_rng(seed)
    pick = np.sort(rng.choice(len(windows), size=min(count, len(windows)), replace=False))
    parts: Dict[str, list] = {k: [] for k in ('state', 'action', 'image', 'maps', 'delta',
                                              'data', 'kbm')}
    for i in range(0, len(pick), CHUNK):
        b = dataset.batch(windows, pick[i:i + CHUNK])
        paths = [torch.cat([b.state.unsqueeze(1), b.targets], dim=1)]  # (B, T + 1, 16)
        if physics is not None:
            paths.append(physics(b))
        for path in paths:
            local, steps = _local_steps(path)
            parts['state'].append(local)
            parts['delta'].append(steps)
        parts['action'].append(b.actions.reshape(-1, 2))
        parts['image'].append(_channels(b.image[:, :, ::4, ::4]))
        parts['maps'].append(_channels(b.maps[:, :, ::2, ::2]))
        parts['data'].append((b.targets - b.state.unsqueeze(1)).reshape(-1, 16))
        start = network_to_kbm(b.state)[0].unsqueeze(1)
        parts['kbm'].append(kbm_residual(network_to_kbm(b.targets)[0], start).reshape(-1, 5))
    cat = {k: torch.cat(v) for k, v in parts.items()}
    norm = {name: _moments(cat[name]) for name in ('state', 'action', 'image', 'maps', 'delta')}
    scale = {name: cat[name].double().std(0, unbiased=False).clamp(min=MIN_SCALE).float()
             if units == 'normalised' else torch.ones(cat[name].shape[1])
             for name in ('data', 'kbm')}
    return Statistics(norm, scale['data'], scale['kbm'], len(pick))
