"""Export a trained network to the model-file contract (``export_model``) with its card."""

from typing import Any, Dict

from piaug_nav.core.config import flatten
from piaug_nav.core.data.dataset import Dataset, relative, Windows
from piaug_nav.core.dynamics.kbm import KBMConfig
from piaug_nav.core.dynamics.modelfile import export_model, LoadedModel
from piaug_nav.core.dynamics.network import PIAugNet
from piaug_nav.core.training.card import write_card
from piaug_nav.core.training.config import TrainConfig

METHOD_TEXT = {
    'vanilla': 'Vanilla: the PIAug network trained on the data loss L_D only (paper Eq. 2e; '
               'lambda_PI = 0, Sec. V-B).',
    'pinn': 'PINN: L = L_D + lambda_PI L_P with B_P = the raw training batch (paper Eq. 2).',
    'piaug': 'PIAug: L = L_D + lambda_PI L_P with B_P = the training batch with the initial '
             'linear and angular velocities scaled by s ~ U(aug_low, aug_high) per sequence, '
             'same actions and observations, labels from the KBM rolled out with the '
             'midpoint method (paper III-D, Eq. 2).',
}


def _rounded(values: Dict[str, Any]) -> Dict[str, Any]:
    return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in values.items()}


def export_network(net: PIAugNet, cfg: TrainConfig, data: Dataset, b_d: Windows,
                   summary: Dict[str, Any], kbm: KBMConfig, command: str) -> LoadedModel:
    """Export ``net`` to ``summary['paths'].model`` and write the card beside it."""
    path = summary['paths'].model
    best = summary['best_epoch'] if cfg.patience else len(summary['history'])
    last = summary['history'][best - 1]
    val_data = summary['val_data']
    validation = (f'held-out worlds {relative(val_data.path)} (all sequences)'
                  if val_data is not data else f'last {data.val_fraction:.0%} of every bag')
    samples = sum(row['samples_per_s'] for row in summary['history']) / len(summary['history'])
    speed = b_d.stats['speed']
    meta = {
        'data': {**data.describe(), 'split': 'all' if val_data is not data else 'train',
                 'minutes_used': cfg.data_minutes or round(data.minutes(), 2),
                 'validation': validation, 'horizon': cfg.horizon,
                 'b_d_sequences': len(b_d), 'val_sequences': summary['windows']['val'],
                 'b_d_max_mean_speed': cfg.max_speed,
                 'b_d_mean_speed': [round(float(speed.min()), 3),
                                    round(float(speed.mean()), 3), round(float(speed.max()), 3)]},
        'training': {'method': cfg.method, 'lambda_pi': cfg.lambda_used, 'epochs': cfg.epochs,
                     'steps_per_epoch': summary['steps'], 'batch_size': cfg.batch_size,
                     'lr': cfg.lr, 'min_lr': cfg.min_lr, 'weight_decay': cfg.weight_decay,
                     'schedule': f'linear warm-up {cfg.warmup_steps} steps, cosine to min_lr',
                     'patience': cfg.patience, 'select': cfg.select,
                     'epochs_run': len(summary['history']), 'best_epoch': best,
                     'seed': cfg.seed, 'processes': summary['world'],
                     'augmentation': [cfg.aug_low, cfg.aug_high] if cfg.method == 'piaug'
                     else None, 'seconds': round(summary['seconds'], 1),
                     'samples_per_s': round(samples, 1), 'loss_scales': {
                         'data': summary['statistics'].data_scale.tolist(),
                         'kbm': summary['statistics'].kbm_scale.tolist()}},
        'kbm': {'source': summary['kbm_source'], 'constants': flatten(kbm)}
        if cfg.method != 'vanilla' else None,
        'metrics': _rounded({k: v for k, v in last.items()
                             if k not in ('epoch', 'lr', 'best')}),
        'history': [_rounded(row) for row in summary['history']],
        'config': flatten(cfg), 'command': command, **net.describe()}
    loaded = export_model(net, path, dt=cfg.network.dt, method=cfg.method,
                          model_name=path.stem, metadata=meta)
    curve = path.with_name(f'{path.stem}_loss.png')
    loss_curve(summary['history'], best, f'{cfg.method}: {validation}', curve)
    _card(path, cfg, meta, command, data, curve.name)
    return loaded


def gap(row: Dict[str, Any]) -> float:
    """Return the validation / training L_D ratio of one epoch (the generalisation gap)."""
    return row['val_l_d'] / max(row['train_l_d'], 1e-12)


def loss_curve(history, best: int, title: str, path) -> None:
    """Write the loss-curve PNG: train and validation L_D per epoch, the chosen epoch."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from piaug_nav.core.fileio import atomic_path
    epochs = [r['epoch'] for r in history]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot(epochs, [r['train_l_d'] for r in history], 'o-', label='train L_D')
    ax.plot(epochs, [r['val_l_d'] for r in history], 's-', label='validation L_D')
    if any(r['train_l_p'] for r in history):
        ax.plot(epochs, [r['train_l_p'] for r in history], '^--', label='train L_P')
    ax.axvline(best, color='grey', ls=':', label=f'chosen epoch {best}')
    ax.set_yscale('log')
    ax.set_xlabel('epoch')
    ax.set_ylabel('loss (Eq. 2)')
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format='png', dpi=100)
    plt.close(fig)


def _card(path, cfg: TrainConfig, meta: Dict[str, Any], command: str, data: Dataset,
          curve: str) -> None:
    label = data.label or 'recorded data'
    d, t = meta['data'], meta['training']
    intro = [METHOD_TEXT[cfg.method],
             f'Data: `{relative(data.path)}` ({label}), split {d["split"]}, '
             f'{d["minutes_used"]:g} min of driving in {len(data.ids)} bags, '
             f'{d["b_d_sequences"]} sequences of T = {cfg.horizon} steps of {cfg.network.dt} s '
             f'with mean speed at most {cfg.max_speed} m/s (B_D); validation on the '
             f'{d["validation"]} ({d["val_sequences"]} sequences). AdamW, weight decay '
             f'{cfg.weight_decay:g}, {t["schedule"]}; '
             + (f'early stopping on {cfg.select} (patience {cfg.patience}): {t["epochs_run"]} '
                f'epochs run, the model holds epoch {t["best_epoch"]}. ' if cfg.patience
                else 'the model holds the last epoch. ')
             + 'Metrics are those of that epoch on the validation data (low speed); the '
             'out-of-domain comparison is in `docs/results/eval/`.',
             f'![loss curve]({curve})']
    history = {f'epoch {row["epoch"]}': f'L_D {row["train_l_d"]:.4f}, L_P '
               f'{row["train_l_p"]:.4f}, val L_D {row["val_l_d"]:.4f} (gap x{gap(row):.2f}), '
               f'val position {row["val_position"]:.3f} m'
               + (' (best)' if row.get('best') else '') for row in meta['history']}
    sections = {'Metrics (validation data, averaged over the horizon)': meta['metrics'],
                'Training': {k: v for k, v in meta['training'].items() if k != 'loss_scales'},
                'Network': {**meta['network'], 'parameters': meta['parameters']},
                'History': history}
    if meta['kbm']:
        sections['KBM constants of L_P'] = {'source': meta['kbm']['source'],
                                            **meta['kbm']['constants']}
    write_card(path.with_suffix('.md'), path.stem, intro, command, sections, path.as_posix())
