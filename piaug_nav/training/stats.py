"""Statistics of the training data: the network's normalisation and the loss scales.

Computed from training sequences only (a seeded sample of B_D). The network normalises its
state input in the initial heading frame and predicts per-step state deltas in that frame
(``dynamics.network``), so those are what the statistics describe.
"""

from typing import Dict, NamedTuple, Tuple

import numpy as np
import torch
from torch import Tensor

from piaug_nav.data.dataset import Dataset, Windows
from piaug_nav.dynamics.network import heading_frame, rotate_channels
from piaug_nav.dynamics.state import network_to_kbm
from piaug_nav.training.losses import kbm_residual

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


def compute(dataset: Dataset, windows: Windows, count: int, seed: int) -> Statistics:
    """Return the statistics of up to ``count`` sequences of ``windows`` (seeded sample)."""
    rng = np.random.default_rng(seed)
    pick = np.sort(rng.choice(len(windows), size=min(count, len(windows)), replace=False))
    parts: Dict[str, list] = {k: [] for k in ('state', 'action', 'image', 'maps', 'delta',
                                              'data', 'kbm')}
    for i in range(0, len(pick), CHUNK):
        b = dataset.batch(windows, pick[i:i + CHUNK])
        local, c, s = heading_frame(b.state)
        path = torch.cat([b.state.unsqueeze(1), b.targets], dim=1)  # (B, T + 1, 16)
        step = path[:, 1:] - path[:, :-1]
        parts['state'].append(local)
        parts['action'].append(b.actions.reshape(-1, 2))
        parts['image'].append(_channels(b.image[:, :, ::4, ::4]))
        parts['maps'].append(_channels(b.maps[:, :, ::2, ::2]))
        parts['delta'].append(rotate_channels(step, c[:, None], -s[:, None]).reshape(-1, 16))
        parts['data'].append((b.targets - b.state.unsqueeze(1)).reshape(-1, 16))
        start = network_to_kbm(b.state)[0].unsqueeze(1)
        parts['kbm'].append(kbm_residual(network_to_kbm(b.targets)[0], start).reshape(-1, 5))
    cat = {k: torch.cat(v) for k, v in parts.items()}
    norm = {name: _moments(cat[name]) for name in ('state', 'action', 'image', 'maps', 'delta')}
    scale = {name: cat[name].double().std(0, unbiased=False).clamp(min=MIN_SCALE).float()
             for name in ('data', 'kbm')}
    return Statistics(norm, scale['data'], scale['kbm'], len(pick))
