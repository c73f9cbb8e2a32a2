"""The training loop: Vanilla, PINN and PIAug (paper III-C, III-D, Eq. 2), nanoGPT-sized.

``train(cfg)`` reads top to bottom: data and B_D, normalisation from the training data,
optimiser, resume, then epochs of mini-batches: L_D on B_D (Eq. 2e); for PINN / PIAug also
L_P on B_P (the raw batch, or the batch with X_k's velocities scaled, Eq. 2d) against the
KBM's midpoint rollout (Eq. 2b); L = L_D + lambda_PI L_P (Eq. 2f). Each epoch ends with a
validation pass (on held-out worlds when ``val_data`` is set) and an atomic checkpoint (model,
optimiser, config, history) plus, whenever the validation ``select`` metric improves, the best
weights (best.pt beside it); with ``patience`` the run stops early and the model file gets the
best epoch's weights (issue 14: choose by validation on other worlds). A run resumes
from it with the same results as an uninterrupted one (batch order and augmentation are
drawn from generators seeded by (seed, epoch)). Under ``torchrun`` every process takes its
share of each global batch and DDP averages the gradients.

Run as ``piaug train ...`` (``--nproc N``: under torchrun, ``-m piaug_nav train ...``).
"""

import contextlib
import math
import pathlib
import sys
import time
from typing import Any, Dict, Iterator, NamedTuple, Optional, Tuple

import numpy as np
import torch
from torch import nn, Tensor

from piaug_nav.core.config import build
from piaug_nav.core.data.dataset import check_dt, check_held_out, Dataset, Windows
from piaug_nav.core.dynamics.kbm import KBMConfig
from piaug_nav.core.dynamics.network import PIAugNet
from piaug_nav.core.errors import UserError
from piaug_nav.core.evaluation.metrics import errors
from piaug_nav.core.training import checkpoint, ddp, losses, stats
from piaug_nav.core.training.config import TrainConfig

VAL_CHUNK = 128


class Predictor(nn.Module):
    """The network's predictions on B_D and (PINN, PIAug) B_P, in one forward for DDP."""

    def __init__(self, net: PIAugNet, physics: bool) -> None:
        super().__init__()
        self.net, self.physics = net, physics

    def forward(self, state: Tensor, state_p: Optional[Tensor], image: Tensor, maps: Tensor,
                actions: Tensor) -> Tuple[Tensor, Optional[Tensor]]:
        """Return (X^NN of B_D (B, T, 16), X^NN of B_P or None) (Eq. 2a)."""
        states = [state, state_p] if self.physics else [state]
        contexts = losses.encode_shared(self.net, states, image, maps)
        predicted = [self.net.rollout(c, s, actions) for c, s in zip(contexts, states)]
        return predicted[0], (predicted[1] if self.physics else None)


class Paths(NamedTuple):
    """Where a run writes."""

    model: pathlib.Path
    checkpoint: pathlib.Path


def paths(cfg: TrainConfig) -> Paths:
    """Return the model file and checkpoint paths of a config."""
    model = pathlib.Path(cfg.out or f'models/{cfg.method}.pt')
    checkpoint = pathlib.Path(cfg.checkpoint or f'runs/train/{model.stem}/checkpoint.pt')
    return Paths(model, checkpoint)


def get_lr(step: int, total: int, cfg: TrainConfig) -> float:
    """Linear warm-up, then cosine decay from lr to min_lr over ``total`` steps (nanoGPT)."""
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    progress = min(1.0, (step - cfg.warmup_steps) / max(1, total - cfg.warmup_steps))
    return cfg.min_lr + 0.5 * (1.0 + math.cos(math.pi * progress)) * (cfg.lr - cfg.min_lr)


def epoch_batches(n: int, steps: int, batch: int, seed: int, epoch: int) -> Tensor:
    """Return (steps, batch) indices of B_D for one epoch (permutations, seeded by epoch)."""
    g = torch.Generator().manual_seed(seed * 100_003 + epoch)
    need = steps * batch
    order = torch.cat([torch.randperm(n, generator=g) for _ in range(-(-need // n))])
    return order[:need].view(steps, batch)


def kbm_config(cfg: TrainConfig) -> Tuple[KBMConfig, str]:
    """Return the KBM of L_P: the fitted model file's constants, else the kbm.* parameters."""
    if cfg.method == 'vanilla':
        return cfg.kbm, 'not used (Vanilla)'
    if not cfg.kbm_model:
        return cfg.kbm, 'kbm.* parameters of the training config'
    from piaug_nav.core.dynamics.modelfile import load_model
    model = load_model(cfg.kbm_model)
    constants = model.metadata.get('constants')
    if model.method != 'kbm' or not isinstance(constants, dict):
        raise UserError(f'kbm_model {cfg.kbm_model} is not a KBM model file with constants')
    return build(KBMConfig, constants), cfg.kbm_model


def validation_data(cfg: TrainConfig, data: Dataset) -> Dataset:
    """Return the dataset validation sequences come from (held-out worlds, or ``data``).

    ``--val-data`` naming the training dataset itself is refused: it would validate on the
    training sequences and call them held-out worlds.
    """
    if not cfg.val_data:
        return data
    check_held_out(cfg.val_data, data.path)
    return Dataset(cfg.val_data)


def training_sets(cfg: TrainConfig, data: Dataset,
                  val_data: Optional[Dataset] = None) -> Tuple[Windows, Windows]:
    """Return (B_D: training sequences with mean |v| <= max_speed, validation sequences).

    With ``val_data`` (other worlds) B_D comes from every sequence of ``data`` and validation
    from every sequence of ``val_data``; else from the time split of ``data``.
    """
    held_out = val_data is not None and val_data is not data
    train = data.windows(cfg.horizon, 'all' if held_out else 'train', cfg.train_stride,
                         cfg.data_minutes)
    b_d = train.select(train.stats['speed'] <= cfg.max_speed)
    val = (val_data if held_out else data).windows(cfg.horizon, 'all' if held_out else 'val',
                                                   cfg.val_stride)
    if len(b_d) < cfg.batch_size:
        raise UserError(f'{cfg.data} has {len(b_d)} training sequences of T = {cfg.horizon} '
                        f'at <= {cfg.max_speed} m/s, fewer than batch_size {cfg.batch_size}')
    return b_d, val


def batch_loss(runner: nn.Module, b, scales: Tensor, cfg: TrainConfig,
               statistics: stats.Statistics, constants: Tensor,
               kbm: KBMConfig) -> Tuple[Tensor, Tensor, Tensor]:
    """Return (L, L_D, L_P) of one mini-batch (Eq. 2); Vanilla never builds B_P (L_P = 0)."""
    state_p = None  # B_P: the raw batch (PINN) or X_AUG (PIAug, III-D)
    if cfg.method == 'piaug':
        state_p = losses.augment(b.state, scales)
    elif cfg.method == 'pinn':
        state_p = b.state
    predicted, predicted_p = runner(b.state, state_p, b.image, b.maps, b.actions)  # Eq. 2a
    l_d = losses.data_loss(predicted, b.targets, statistics.data_scale)  # Eq. 2e
    if predicted_p is None:
        return l_d, l_d, torch.zeros(())
    labels = losses.kbm_labels(state_p, b.actions, constants, kbm)  # Eq. 2b, 2c
    l_p = losses.physics_loss(predicted_p, labels, statistics.kbm_scale)  # Eq. 2d
    return losses.total_loss(l_d, l_p, cfg.lambda_used), l_d, l_p  # Eq. 2f


def physics_statistics(cfg: TrainConfig, constants: Tensor, kbm: KBMConfig):
    """Return batch -> B_P path for the normalisation statistics (None for Vanilla)."""
    if cfg.method == 'vanilla':
        return None
    g = torch.Generator().manual_seed(cfg.seed * 100_003 + 99_999)

    def path(b) -> Tensor:
        state_p = b.state
        if cfg.method == 'piaug':
            scales = losses.sample_scales(len(b.state), cfg.aug_low, cfg.aug_high, g)
            state_p = losses.augment(b.state, scales)
        return losses.physics_path(state_p, b.actions, constants, kbm)
    return path


def validate(model: Predictor, data: Dataset, val: Windows, scale: Tensor,
             place: ddp.Dist) -> Dict[str, float]:
    """Return mean L_D and errors (position, yaw, speed, final position) over ``val``."""
    mine = np.array_split(np.arange(len(val)), place.world)[place.rank]
    sums = torch.zeros(6, dtype=torch.float64)
    failure = None  # a damaged batch of one process's share stops them all together
    with torch.no_grad():
        try:
            for i in range(0, len(mine), VAL_CHUNK):
                b = data.batch(val, mine[i:i + VAL_CHUNK])
                context = losses.encode_shared(model.net, [b.state], b.image, b.maps)[0]
                predicted = model.net.rollout(context, b.state, b.actions)
                err = errors(predicted, b.targets)
                l_d = ((predicted - b.targets) / scale).square().sum(-1).mean(-1)
                sums += torch.stack([l_d.sum(), *(err[k].sum() for k in err),
                                     torch.tensor(float(len(l_d)))]).double()
        except UserError as exc:
            failure = exc
    ddp.raise_together(failure, place)
    sums = ddp.all_reduce_sum(sums, place)
    n = max(sums[-1].item(), 1.0)
    names = ('val_l_d', 'val_position', 'val_yaw', 'val_speed', 'val_final_position')
    return {name: sums[i].item() / n for i, name in enumerate(names)}


def train(cfg: TrainConfig, *, resume: bool = False, stop_after: int = 0,
          show_progress: bool = True, command: str = '') -> Dict[str, Any]:
    """
    Train, checkpoint every epoch and (when all epochs are done) export the model file.

    :param resume: continue from the checkpoint (same config, threads and patience aside)
    :param stop_after: stop after this many epochs in total (0 = run to ``cfg.epochs``); used
        to test that an interrupted run resumes exactly
    :return: the run's summary (history, metrics, paths)
    """
    place = ddp.setup()
    torch.set_num_threads(cfg.threads or max(1, (torch.get_num_threads()) // place.world))
    out = paths(cfg)
    if cfg.batch_size % place.world:
        raise UserError(f'batch_size {cfg.batch_size} is not divisible by {place.world} '
                        'processes')
    # 1. data: B_D and the validation split; statistics from training data only
    data = Dataset(cfg.data)
    val_data = validation_data(cfg, data)
    for d in (data, val_data):  # the same dataset twice when no --val-data: cheap
        check_dt(d, cfg.network.dt, 'the network (network.dt)')
    b_d, val = training_sets(cfg, data, val_data)
    kbm, kbm_source = kbm_config(cfg)
    constants = torch.tensor(kbm.constants(), dtype=torch.float32)
    torch.manual_seed(cfg.seed)
    net = PIAugNet(cfg.network)
    statistics = stats.compute(data, b_d, cfg.stat_windows, cfg.seed, cfg.loss_units,
                               physics_statistics(cfg, constants, kbm))
    for name, (mean, std) in statistics.normalisation.items():
        net.set_normalisation(name, mean, std)
    optimiser = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    # 2. resume
    start, history, seconds = 0, [], 0.0
    if resume:
        start, history, seconds = checkpoint.load(out.checkpoint, cfg, net, optimiser)
    else:
        checkpoint.check_fresh(out.checkpoint, out.model)
    best = checkpoint.best_path(out.checkpoint)
    model = Predictor(net, cfg.method != 'vanilla').to(place.device)
    runner = model if place.world == 1 else nn.parallel.DistributedDataParallel(model)
    steps = cfg.steps_per_epoch or len(b_d) // cfg.batch_size
    total = steps * cfg.epochs
    bar = _progress(total, start * steps, cfg, show_progress and place.main)
    mine = ddp.shard(cfg.batch_size, place)
    # 3. epochs
    for epoch in range(start, cfg.epochs):
        if stopped(history, cfg):
            break
        order = epoch_batches(len(b_d), steps, cfg.batch_size, cfg.seed, epoch)
        g_aug = torch.Generator().manual_seed(cfg.seed * 100_003 + epoch + 50_000)
        sums, begin = torch.zeros(3, dtype=torch.float64), time.perf_counter()
        for step in range(steps):
            scales = losses.sample_scales(cfg.batch_size, cfg.aug_low, cfg.aug_high, g_aug)
            failure = None  # one process's failure stops them all (ddp.raise_together)
            try:
                b = data.batch(b_d, order[step, mine].numpy())
                loss, l_d, l_p = batch_loss(runner, b, scales[mine], cfg, statistics,
                                            constants, kbm)
                if not bool(torch.isfinite(loss)):  # stop before NaN reaches the weights
                    failure = UserError(
                        f'non-finite loss (L_D {l_d.item():g}, L_P {l_p.item():g}) at epoch '
                        f'{epoch + 1}, step {step + 1}: the loss or the weights diverged (the '
                        'batch inputs are finite: the dataset checks them); the last '
                        'checkpoint is kept')
            except UserError as exc:
                failure = exc
            ddp.raise_together(failure, place)
            for group in optimiser.param_groups:
                group['lr'] = get_lr(epoch * steps + step, total, cfg)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip > 0:
                nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip)
            optimiser.step()
            sums += torch.tensor([l_d.item(), l_p.item(), 1.0], dtype=torch.float64)
            bar.update(1)
            bar.set_postfix(L_D=f'{l_d.item():.3f}', L_P=f'{l_p.item():.3f}', refresh=False)
        elapsed = time.perf_counter() - begin
        seconds += elapsed
        sums = ddp.all_reduce_sum(sums, place) / place.world
        row = {'epoch': epoch + 1, 'train_l_d': sums[0].item() / steps,
               'train_l_p': sums[1].item() / steps,
               'lr': get_lr((epoch + 1) * steps - 1, total, cfg),
               'samples_per_s': steps * cfg.batch_size / max(elapsed, 1e-9),
               **validate(model, val_data, val, statistics.data_scale, place)}
        row['best'] = all(row[cfg.select] < r[cfg.select] for r in history)
        history.append(row)
        bar.set_postfix(L_D=f'{row["train_l_d"]:.3f}', L_P=f'{row["train_l_p"]:.3f}',
                        val_pos=f'{row["val_position"]:.2f}m')
        if place.main:
            with _writing(out.checkpoint):
                if row['best']:
                    checkpoint.save_best(best, net, row['epoch'])
                checkpoint.save(out.checkpoint, cfg, net, optimiser, history, seconds)
        ddp.barrier(place)
        if stop_after and epoch + 1 >= stop_after:
            break
    bar.close()
    summary = {'history': history, 'seconds': seconds, 'paths': out, 'steps': steps,
               'world': place.world, 'windows': {'train': len(b_d), 'val': len(val)},
               'kbm_source': kbm_source, 'statistics': statistics,
               'done': len(history) == cfg.epochs or stopped(history, cfg),
               'best_epoch': best_epoch(history, cfg), 'val_data': val_data}
    if summary['done'] and place.main:
        from piaug_nav.core.training.export import export_network
        if cfg.patience:  # the model file holds the best epoch's weights
            checkpoint.load_best(best, net, summary['best_epoch'])
        with _writing(out.model):
            summary['model'] = export_network(net, cfg, data, b_d, summary, kbm, command)
    ddp.barrier(place)
    ddp.teardown(place)
    return summary


@contextlib.contextmanager
def _writing(path: pathlib.Path) -> Iterator[None]:
    """Turn an OSError of writing ``path`` (or the files beside it) into a UserError."""
    try:
        yield
    except OSError as exc:
        raise UserError(f'cannot write {path}: {exc.strerror or exc}') from None


def best_epoch(history, cfg: TrainConfig) -> int:
    """Return the epoch (1-based) with the lowest validation ``select`` metric (0: none)."""
    if not history:
        return 0
    return int(min(history, key=lambda r: r[cfg.select])['epoch'])


def stopped(history, cfg: TrainConfig) -> bool:
    """Early stopping: True when ``patience`` epochs went by without a new best."""
    return bool(cfg.patience and history
                and len(history) - best_epoch(history, cfg) >= cfg.patience)


def _progress(total: int, initial: int, cfg: TrainConfig, show: bool):
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, disable=not show, file=sys.stderr,
                unit='step', desc=f'train {cfg.method}', dynamic_ncols=True)
