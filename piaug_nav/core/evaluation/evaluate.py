"""Roll every model file out on the same sequences and collect per-sequence errors (V-A).

All models are loaded with ``dynamics.modelfile.load_model`` and called through the one
contract, ``rollout(encode(X_k, O_k), X_k, U_k)``, so the KBM file and the networks are
evaluated identically (B = K: one context per sequence).
"""

import dataclasses
import time
from typing import Callable, Dict, List, NamedTuple, Tuple

import numpy as np
import torch

from piaug_nav.core.data.dataset import Dataset, SPLITS, Windows
from piaug_nav.core.evaluation.metrics import errors, METRICS


@dataclasses.dataclass(frozen=True)
class EvaluateConfig:
    """Evaluation settings (node ``evaluate`` of params/evaluate.yaml)."""

    horizons: Tuple[int, ...] = (20, 50)  # T of the sequences (2 s, 5 s)
    stride: int = 2  # steps between sequence starts
    split: str = 'all'  # all | train | val of the dataset
    batch: int = 128  # sequences per rollout call
    threads: int = 1  # torch threads

    def __post_init__(self) -> None:
        if not self.horizons or min(self.horizons) < 1 or self.stride < 1 or self.batch < 1:
            raise ValueError('horizons, stride and batch must be >= 1')
        if self.split not in SPLITS:
            raise ValueError(f'split must be one of {", ".join(SPLITS)}')
        if self.threads < 0:
            raise ValueError('threads must be >= 0')


class ModelErrors(NamedTuple):
    """Per-sequence errors of one model: {metric: (W,)}, and its rollout time."""

    name: str
    method: str
    errors: Dict[str, np.ndarray]
    seconds: float


class HorizonResult(NamedTuple):
    """Every model's errors on the sequences of one horizon."""

    horizon: int
    windows: Windows
    models: List[ModelErrors]


def model_errors(model, data: Dataset, windows: Windows, batch: int,
                 progress: Callable[[int], None]) -> ModelErrors:
    """Return the errors of one loaded model file on ``windows``."""
    parts: Dict[str, List[np.ndarray]] = {m: [] for m in METRICS}
    seconds = 0.0
    with torch.inference_mode():
        for i in range(0, len(windows), batch):
            b = data.batch(windows, np.arange(i, min(i + batch, len(windows))))
            start = time.perf_counter()
            predicted = model.rollout(model.encode(b.state, b.image, b.maps), b.state, b.actions)
            seconds += time.perf_counter() - start
            for name, value in errors(predicted, b.targets).items():
                parts[name].append(value.double().numpy())
            progress(len(b.state))
    return ModelErrors(model.model_name, model.method,
                       {k: np.concatenate(v) for k, v in parts.items()}, seconds)


def evaluate(models: list, data: Dataset, cfg: EvaluateConfig,
             progress: Callable[[int], None] = lambda n: None) -> List[HorizonResult]:
    """Return, for every horizon, all models' errors on the same sequences."""
    out = []
    for horizon in cfg.horizons:
        windows = data.windows(horizon, cfg.split, cfg.stride)
        results = [model_errors(m, data, windows, cfg.batch, progress) for m in models]
        out.append(HorizonResult(horizon, windows, results))
    return out
