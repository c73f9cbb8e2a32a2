"""Train a Vanilla, PINN or PIAug dynamics network and export it to a model file.

Settings come from --config (node ``train``, e.g. params/train.yaml); --method, --data,
--out, --epochs, --seed override it. B_D is the dataset's training split at mean speed
<= max_speed; PINN and PIAug add lambda_PI L_P against the KBM of --kbm-model (models/kbm.pt
from piaug fit-kbm). Every epoch is validated and checkpointed (runs/train/<stem>/); --resume
continues an interrupted run. --nproc N trains data-parallel in N processes via torchrun
(gloo on CPU, nccl on GPU). Writes the model file (TorchScript, the model-file contract) and
its card (.md). Example:

  piaug train --method piaug --data runs/data/train --config params/train.yaml
"""

import argparse
import dataclasses
import os
import pathlib
import shlex
import signal
import sys

from piaug_nav.core import paths
from piaug_nav.core.errors import Interrupted, UserError
from piaug_nav.core.fileio import exclusive, probe_write
from piaug_nav.core.paths import not_a_file
from piaug_nav.tools.commands import argtypes

MAX_EPOCHS = 100_000
epochs_type = argtypes.integer(1, MAX_EPOCHS)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the train options."""
    parser.add_argument('--method', required=True, choices=('vanilla', 'pinn', 'piaug'))
    parser.add_argument('--data', required=True, type=argtypes.name,
                        help='dataset directory (piaug extract)')
    parser.add_argument('--config', type=argtypes.path, default=pathlib.Path(
        'params/train.yaml'), help='training parameters (default params/train.yaml)')
    parser.add_argument('--out', default='', help='model file (default models/<method>.pt)')
    parser.add_argument('--kbm-model', default=None,
                        help="KBM model file for L_P (default: the config's kbm_model)")
    parser.add_argument('--val-data', default=None, help='validation dataset of held-out '
                        "worlds (default: the config's val_data; '' = the time split)")
    parser.add_argument('--minutes', type=argtypes.nonnegative, default=None,
                        help='train on the first M minutes of driving of --data only')
    parser.add_argument('--patience', type=argtypes.natural, default=None,
                        help='early stopping after N epochs without improvement (0 = off)')
    parser.add_argument('--lambda-pi', type=argtypes.nonnegative, default=None,
                        help="weight of L_P for --method (pinn, piaug; default: the config's "
                        'lambda_pi, lambda_pi_piaug)')
    parser.add_argument('--epochs', type=epochs_type, default=0, help='override the epochs')
    parser.add_argument('--seed', type=argtypes.seed, default=None, help='override the seed')
    parser.add_argument('--checkpoint', default='', help='checkpoint path (default '
                        'runs/train/<stem>/checkpoint.pt)')
    parser.add_argument('--resume', action='store_true', help='continue from the checkpoint')
    parser.add_argument('--nproc', type=argtypes.count, default=1,
                        help='processes (torchrun, DDP)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


def config_from_args(args: argparse.Namespace):
    """Return the TrainConfig of the params file with the command-line overrides."""
    from piaug_nav.core.config import load_config
    from piaug_nav.core.training.config import TrainConfig
    config = paths.resolve(str(args.config))  # else the package's params/
    if not config.is_file():
        raise UserError(f'--config {args.config} {not_a_file(config)}')
    cfg = load_config(config, 'train', TrainConfig)
    changes = {'method': args.method, 'data': args.data}
    for name in ('out', 'checkpoint'):
        if getattr(args, name):
            changes[name] = getattr(args, name)
    for name, field in (('kbm_model', 'kbm_model'), ('val_data', 'val_data'),
                        ('minutes', 'data_minutes'), ('patience', 'patience')):
        if getattr(args, name) is not None:
            changes[field] = getattr(args, name)
    if args.epochs:
        changes['epochs'] = args.epochs
    if args.seed is not None:
        changes['seed'] = args.seed
    try:
        cfg = dataclasses.replace(cfg, **changes)
        return cfg if args.lambda_pi is None else cfg.with_lambda(args.lambda_pi)
    except ValueError as exc:
        raise UserError(str(exc)) from None


def _check(cfg, args: argparse.Namespace) -> None:
    """Catch user mistakes before any process starts."""
    from piaug_nav.core.data.dataset import Dataset
    from piaug_nav.core.training.train import paths
    Dataset(cfg.data, warn=False)  # the training opens them again and says what it drops
    if cfg.val_data:
        Dataset(cfg.val_data, warn=False)
    if cfg.method != 'vanilla' and cfg.kbm_model and not pathlib.Path(cfg.kbm_model).is_file():
        raise UserError(f'KBM model {cfg.kbm_model} {not_a_file(cfg.kbm_model)}: run piaug '
                        'fit-kbm first '
                        '(or set kbm_model: "" to use the kbm.* parameters)')
    out = paths(cfg).model
    if out.suffix != '.pt' or out.is_dir():
        raise UserError(f'--out {out} must be a .pt file name')
    from piaug_nav.core.training import checkpoint
    if args.resume:  # here, not only in each of --nproc's processes: one line
        checkpoint.check_resumable(paths(cfg).checkpoint, cfg)
    else:
        checkpoint.check_fresh(paths(cfg).checkpoint, paths(cfg).model)
    if args.nproc < 1 or cfg.batch_size % args.nproc:
        raise UserError(f'--nproc {args.nproc} must be >= 1 and divide batch_size '
                        f'{cfg.batch_size}')
    _check_outputs(cfg)


def _outputs(cfg) -> dict:
    """Return {what: path} of every file a run writes."""
    from piaug_nav.core.training import checkpoint
    from piaug_nav.core.training.train import paths
    where = paths(cfg)
    return {'--out': where.model, 'the model card': where.model.with_suffix('.md'),
            'the loss curve': where.model.with_name(f'{where.model.stem}_loss.png'),
            '--checkpoint': where.checkpoint,
            'the best weights': checkpoint.best_path(where.checkpoint)}


def _check_outputs(cfg) -> None:
    """Refuse outputs that overwrite an input or each other, or that cannot be written.

    Checked before training, so no run is lost at its end: the folders of the model file and
    the checkpoint are created and a file is written and removed in each.
    """
    outputs = _outputs(cfg)
    inputs = {'--kbm-model': cfg.kbm_model} if cfg.method != 'vanilla' and cfg.kbm_model \
        else {}
    seen = {}
    for what, path in [*inputs.items(), *outputs.items()]:
        key = pathlib.Path(path).resolve()
        if key in seen:
            raise UserError(f'{what} {path} is the same file as {seen[key]}; '
                            'give another --out or --checkpoint')
        seen[key] = f'{what} {path}' if what.startswith('--') else what
    for what in ('--checkpoint', 'the best weights', 'the model card', 'the loss curve'):
        if outputs[what].is_dir():
            raise UserError(f'{what} {outputs[what]} is a directory')
    for what in ('--out', '--checkpoint'):
        folder = outputs[what].parent
        try:
            folder.mkdir(parents=True, exist_ok=True)
            probe_write(folder)
        except OSError as exc:
            raise UserError(f'{what} {outputs[what]}: cannot write into {folder} '
                            f'({exc.strerror or exc})') from None


def _argv(args: argparse.Namespace) -> list:
    words = ['train', '--method', args.method, '--data', args.data, '--config',
             str(args.config)]
    for flag in ('out', 'checkpoint', 'kbm_model', 'val_data'):
        if getattr(args, flag):
            words += [f'--{flag.replace("_", "-")}', getattr(args, flag)]
    for flag in ('minutes', 'patience'):
        if getattr(args, flag) is not None:
            words += [f'--{flag}', f'{getattr(args, flag):g}']
    if args.epochs:
        words += ['--epochs', str(args.epochs)]
    if args.seed is not None:
        words += ['--seed', str(args.seed)]
    return words + (['--resume'] if args.resume else []) + (['--quiet'] if args.quiet else [])


TORCHRUN_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)


def _launch(nproc: int, argv: list) -> int:
    """Run ``piaug <argv>`` in ``nproc`` processes under torchrun, in this process.

    torchrun's failure report (a ChildFailedError traceback and a table) becomes one line
    after the failed processes' own; its log lines are quiet unless LOGLEVEL says otherwise. A
    signal it took over (SIGINT, SIGTERM: it stops the processes) ends the command as the
    CLI's own interruptions do.
    """
    import logging
    from torch.distributed.elastic.multiprocessing.api import SignalException
    from torch.distributed.elastic.multiprocessing.errors import ChildFailedError
    from torch.distributed.run import parse_args, run as torchrun
    from piaug_nav.core.training.ddp import torchrun_args
    if 'LOGLEVEL' not in os.environ:  # its 'failed (exitcode: 2) ...' ERROR line too: ours
        for name in list(logging.Logger.manager.loggerDict):  # below says it
            if name.startswith('torch.distributed'):
                logging.getLogger(name).setLevel(logging.CRITICAL)
    # torchrun installs its own handlers and leaves them (SIGINT would raise SignalException
    # in whatever runs next, e.g. the rest of `piaug study`) and sets an environment variable
    handlers = {s: signal.getsignal(s) for s in TORCHRUN_SIGNALS}
    environment = dict(os.environ)
    try:
        torchrun(parse_args(torchrun_args(nproc, argv)))
    except ChildFailedError as exc:
        codes = sorted((rank, failure.exitcode) for rank, failure in exc.failures.items())
        failed = [f'rank {rank} exit {code}' for rank, code in codes if code >= 0]
        stopped = [f'rank {rank} ended by torchrun ({signal.Signals(-code).name})'
                   for rank, code in codes if code < 0]  # after the first failure
        raise UserError(f'{len(failed) or len(codes)} of {nproc} training processes failed '
                        f'({", ".join(failed + stopped)}): their error is above') from None
    except SignalException as exc:
        raise Interrupted(exc.sigval) from None
    finally:
        for s, handler in handlers.items():
            signal.signal(s, handler)
        os.environ.clear()
        os.environ.update(environment)
    return 0


def run(args: argparse.Namespace) -> int:
    """Train (in this process, or relaunched under torchrun with --nproc > 1)."""
    cfg = config_from_args(args)
    if int(os.environ.get('WORLD_SIZE', '1')) > 1:  # one of --nproc's processes: the
        return _train(cfg, args)  # command that started torchrun checked and holds the locks
    _check(cfg, args)
    outputs = _outputs(cfg)
    with exclusive(outputs['--out'], f'--out {outputs["--out"]}'), \
            exclusive(outputs['--checkpoint'], f'--checkpoint {outputs["--checkpoint"]}'):
        if args.nproc > 1:
            return _launch(args.nproc, _argv(args))
        return _train(cfg, args)


def _train(cfg, args: argparse.Namespace) -> int:
    """Train in this process (all of it, or one rank of --nproc's)."""
    from piaug_nav.core.training.train import best_epoch, train
    command = ' '.join(['piaug'] + [shlex.quote(w) for w in _argv(args) if w != '--resume']
                       + ([f'--nproc {args.nproc}'] if args.nproc > 1 else []))
    summary = train(cfg, resume=args.resume, show_progress=not args.quiet, command=command)
    if int(os.environ.get('RANK', '0')) == 0 and summary.get('model') is not None:
        history = summary['history']
        kept = best_epoch(history, cfg) if cfg.patience else len(history)  # in the file
        print(f'wrote {summary["paths"].model} and its card ({cfg.method}, '
              f'{len(history)} epochs, {summary["seconds"]:.0f} s, '
              f'{history[-1]["samples_per_s"]:.0f} samples/s; validation position error '
              f'{history[kept - 1]["val_position"]:.3f} m, epoch {kept})', file=sys.stdout)
    return 0
