"""Export a trained network to the model-file contract (``export_model``) with its card."""

from typing import Any, Dict

from piaug_nav.core.config import flatten
from piaug_nav.core.data.dataset import Dataset, Windows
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
    last = summary['history'][-1]
    samples = sum(row['samples_per_s'] for row in summary['history']) / len(summary['history'])
    speed = b_d.stats['speed']
    meta = {
        'data': {**data.describe(), 'split': 'train', 'horizon': cfg.horizon,
                 'b_d_sequences': len(b_d), 'val_sequences': summary['windows']['val'],
                 'b_d_max_mean_speed': cfg.max_speed,
                 'b_d_mean_speed': [round(float(speed.min()), 3),
                                    round(float(speed.mean()), 3), round(float(speed.max()), 3)]},
        'training': {'method': cfg.method, 'lambda_pi': cfg.lambda_used, 'epochs': cfg.epochs,
                     'steps_per_epoch': summary['steps'], 'batch_size': cfg.batch_size,
                     'lr': cfg.lr, 'seed': cfg.seed, 'processes': summary['world'],
                     'augmentation': [cfg.aug_low, cfg.aug_high] if cfg.method == 'piaug'
                     else None, 'seconds': round(summary['seconds'], 1),
                     'samples_per_s': round(samples, 1), 'loss_scales': {
                         'data': summary['statistics'].data_scale.tolist(),
                         'kbm': summary['statistics'].kbm_scale.tolist()}},
        'kbm': {'source': summary['kbm_source'], 'constants': flatten(kbm)}
        if cfg.method != 'vanilla' else None,
        'metrics': _rounded({k: v for k, v in last.items() if k not in ('epoch', 'lr')}),
        'history': [_rounded(row) for row in summary['history']],
        'config': flatten(cfg), 'command': command, **net.describe()}
    loaded = export_model(net, path, dt=cfg.network.dt, method=cfg.method,
                          model_name=path.stem, metadata=meta)
    _card(path, cfg, meta, command, data)
    return loaded


def _card(path, cfg: TrainConfig, meta: Dict[str, Any], command: str, data: Dataset) -> None:
    label = data.label or 'recorded data'
    intro = [METHOD_TEXT[cfg.method],
             f'Data: `{data.path}` ({label}), training split, {meta["data"]["b_d_sequences"]} '
             f'sequences of T = {cfg.horizon} steps of {cfg.network.dt} s with mean speed at '
             f'most {cfg.max_speed} m/s (B_D); validation on the last '
             f'{data.val_fraction:.0%} of every bag. Metrics are on that validation split '
             '(in-domain, low speed); the out-of-domain comparison is in '
             '`docs/results/eval/`.']
    history = {f'epoch {row["epoch"]}': f'L_D {row["train_l_d"]:.4f}, L_P '
               f'{row["train_l_p"]:.4f}, val L_D {row["val_l_d"]:.4f}, val position '
               f'{row["val_position"]:.3f} m' for row in meta['history']}
    sections = {'Metrics (validation split, averaged over the horizon)': meta['metrics'],
                'Training': {k: v for k, v in meta['training'].items() if k != 'loss_scales'},
                'Network': {**meta['network'], 'parameters': meta['parameters']},
                'History': history}
    if meta['kbm']:
        sections['KBM constants of L_P'] = {'source': meta['kbm']['source'],
                                            **meta['kbm']['constants']}
    write_card(path.with_suffix('.md'), path.stem, intro, command, sections, path.as_posix())
