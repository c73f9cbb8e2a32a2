"""Training and KBM-fit configurations (nodes ``train``, ``fit_kbm`` of params/train.yaml).

``lambda_pi`` weighs the physics loss of PINN, ``lambda_pi_piaug`` that of PIAug (Eq. 2f;
0.5, chosen on the held-out validation worlds: docs/results/eval/lambda_study_2026-12-25/);
Vanilla never computes it (lambda_PI = 0). B_D is every training sequence whose mean |v| is
at most ``max_speed`` (paper V-A: the low-speed domain); B_P is the same mini-batch raw
(PINN) or with X_k's linear and angular velocities scaled by s ~ U(aug_low, aug_high) per
sequence (PIAug, III-D).
"""

import dataclasses
import math
from typing import Tuple

from piaug_nav.core.dynamics.kbm import CONSTANT_NAMES, KBMConfig
from piaug_nav.core.dynamics.network import NetworkConfig

TRAIN_METHODS = ('vanilla', 'pinn', 'piaug')
# The setting that holds each method's lambda_PI (Eq. 2f); Vanilla has no physics loss.
LAMBDA_FIELDS = {'pinn': 'lambda_pi', 'piaug': 'lambda_pi_piaug'}
LOSS_UNITS = ('raw', 'normalised')
SELECT = ('val_position', 'val_l_d', 'val_final_position')
# The largest seed: a run's generators are seeded with seed * 100_003 + epoch + an offset
# < 10^5 (``training.train``), which must fit torch's 64 bits: 100_003 * 2^47 + 2^61 < 2^64.
MAX_SEED = 2 ** 47 - 1


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on; a checkpoint carries it."""

    method: str = 'piaug'  # vanilla | pinn | piaug
    data: str = ''  # dataset directory (piaug extract)
    # Validation dataset: held-out worlds (issue 14); '' = the last val_fraction of every bag
    # of ``data`` (then B_D is drawn from its training split only, else from all of it).
    val_data: str = ''
    data_minutes: float = 0.0  # > 0: only the first M minutes of driving of ``data``
    out: str = ''  # model file; '' = models/<method>.pt
    checkpoint: str = ''  # '' = runs/train/<model file stem>/checkpoint.pt
    seed: int = 0
    horizon: int = 20  # T, steps of dt (TartanDrive trained on 20)
    batch_size: int = 32  # global, split over the processes
    epochs: int = 10
    steps_per_epoch: int = 0  # 0 = one pass over B_D
    lr: float = 1.0e-3  # Adam (TartanDrive: 1e-3)
    min_lr: float = 1.0e-4  # end of the cosine decay
    warmup_steps: int = 20
    weight_decay: float = 0.0  # AdamW (decoupled) weight decay
    # Early stopping: stop after ``patience`` epochs without a lower validation ``select``;
    # the model file holds the best epoch's weights (0 = off: the last epoch's).
    patience: int = 0
    select: str = 'val_position'  # validation metric that picks the epoch (mean over T)
    grad_clip: float = 100.0  # max gradient norm (TartanDrive: 100); 0 = off
    lambda_pi: float = 1.0  # weight of L_P for pinn
    lambda_pi_piaug: float = 0.5  # weight of L_P for piaug (validation: 0.131 m vs 0.140 at 1)
    # Squared norms of Eq. 2d, 2e in physical units (raw: m, rad, m/s, rad/s, as the paper
    # writes them) or per dimension divided by the spread of the ground truth over the
    # horizon in the training data (normalised).
    loss_units: str = 'raw'
    aug_low: float = 2.5  # PIAug velocity scale s ~ U(aug_low, aug_high) (paper III-D)
    aug_high: float = 4.0
    max_speed: float = 3.0  # m/s, B_D = training sequences with mean |v| <= max_speed
    train_stride: int = 1  # steps between training sequence starts
    val_stride: int = 2
    stat_windows: int = 2000  # sequences sampled for the normalisation statistics
    threads: int = 0  # torch threads per process; 0 = cores / processes
    kbm_model: str = 'models/kbm.pt'  # KBM constants of L_P; '' = the kbm.* parameters
    network: NetworkConfig = NetworkConfig()
    kbm: KBMConfig = KBMConfig()

    def __post_init__(self) -> None:
        if self.method not in TRAIN_METHODS:
            raise ValueError(f'method must be one of {", ".join(TRAIN_METHODS)}')
        if min(self.horizon, self.batch_size, self.epochs, self.train_stride,
               self.val_stride, self.stat_windows) < 1:
            raise ValueError('horizon, batch_size, epochs, strides and stat_windows must be >= 1')
        if self.lr <= 0 or self.min_lr < 0 or self.grad_clip < 0 or not all(
                0 <= getattr(self, f) < math.inf for f in LAMBDA_FIELDS.values()):  # NaN too
            raise ValueError('lr > 0 and min_lr, lambda_pi, lambda_pi_piaug, grad_clip >= 0 '
                             'required (lambdas finite)')
        if not 0 < self.aug_low <= self.aug_high:
            raise ValueError('need 0 < aug_low <= aug_high')
        if self.loss_units not in LOSS_UNITS:
            raise ValueError(f'loss_units must be one of {", ".join(LOSS_UNITS)}')
        if self.steps_per_epoch < 0 or self.warmup_steps < 0 or self.threads < 0:
            raise ValueError('steps_per_epoch, warmup_steps and threads must be >= 0')
        if self.patience < 0 or self.data_minutes < 0 or self.weight_decay < 0:
            raise ValueError('patience, data_minutes and weight_decay must be >= 0')
        if not math.isfinite(self.data_minutes):
            raise ValueError(f'data_minutes must be a finite number, got {self.data_minutes}')
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) \
                or not 0 <= self.seed <= MAX_SEED:
            raise ValueError(f'seed must be an integer in [0, {MAX_SEED}], got {self.seed!r}')
        if self.select not in SELECT:
            raise ValueError(f'select must be one of {", ".join(SELECT)}')

    @property
    def lambda_used(self) -> float:
        """Return lambda_PI of Eq. 2f for this method (0 for Vanilla)."""
        field = LAMBDA_FIELDS.get(self.method)
        return getattr(self, field) if field else 0.0

    def with_lambda(self, value: float) -> 'TrainConfig':
        """Return a copy whose method trains with lambda_PI = ``value`` (not Vanilla)."""
        if self.method not in LAMBDA_FIELDS:
            raise ValueError('vanilla has no physics loss: lambda_PI applies to pinn and piaug')
        return dataclasses.replace(self, **{LAMBDA_FIELDS[self.method]: value})


@dataclasses.dataclass(frozen=True)
class FitKBMConfig:
    """KBM identification (node ``fit_kbm``): ``dynamics.identify.fit_kbm`` on sequences."""

    horizon: int = 20  # steps per fitted rollout (the training horizon)
    stride: int = 10  # steps between fitted sequences
    iterations: int = 200  # L-BFGS iterations per steer sign
    fit: Tuple[str, ...] = CONSTANT_NAMES  # constants to fit; the others stay as init_params
    init_params: str = 'params/kbm.yaml'  # start (node kbm); '' = KBMConfig defaults

    def __post_init__(self) -> None:
        if min(self.horizon, self.stride, self.iterations) < 1:
            raise ValueError('horizon, stride and iterations must be >= 1')
        unknown = set(self.fit) - set(CONSTANT_NAMES)
        if unknown or not self.fit:
            raise ValueError(f'fit must name some of {", ".join(CONSTANT_NAMES)}')
