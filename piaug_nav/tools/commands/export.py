"""Export a dynamics model to a TorchScript model file plus a Markdown model card.

The file follows the model-file contract of docs/conventions.md (``encode`` / ``rollout``,
attributes ``dt``, ``method``, ``model_name``, ``metadata``) and loads with
``torch.jit.load``. The card (same path, ``.md``) records the exact command. Both are
written atomically and the file is validated before it replaces an old one. Examples:

  piaug export kbm --params params/kbm.yaml --out models/kbm_lab.pt
  piaug export network --params params/network.yaml --method piaug --out /tmp/untrained.pt
  piaug export network --from models/piaug.pt --precision int8 --out models/piaug_int8.pt

``--from`` re-exports the weights of an existing network file with this package's code (an
older file is re-exported with the current rollout; same numbers within float rounding);
``--precision int8`` writes the dynamic int8 variant (GRU and linear layers, CPU).
"""

import argparse
import pathlib
import shlex
from typing import Any, Dict, Tuple

from piaug_nav.core import paths
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import write_text_atomic
from piaug_nav.tools.commands import argtypes

KINDS = ('kbm', 'network')
NOTES = {
    'kbm': 'The extended kinematic bicycle model of paper Eq. 1, integrated with the midpoint '
           'method (Eq. 2b). It ignores image and maps; pitch, roll and z come from the '
           "state's pose and are held constant over the rollout; the context is the pitch "
           '(B, 1), for information only. Eq. 1 symbols: L = wheelbase, Kt = k_throttle, '
           'Kb = k_brake, Kf = k_friction, Kg = k_gravity, Ks = k_steer, delta_target = '
           'steer_gain * steer. Not modelled: throttle delay, tyre slip, terrain.',
    'network': 'The PIAug multimodal network (paper III-B) with an untrained random '
               'initialisation (--seed): for plumbing and benchmarks only, its predictions '
               'mean nothing. Trained networks are exported by the training pipeline.',
    'network_from': 'The PIAug multimodal network (paper III-B) re-exported from an existing '
                    'model file (see `source`) with the current code; `precision` int8 = dynamic '
                    'int8 quantisation of the GRU and the linear layers except the readout '
                    '(CPU inference only).',
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the export options."""
    parser.add_argument('kind', choices=KINDS, help='which model to export')
    parser.add_argument('--out', required=True, help='model file to write (e.g. models/x.pt)')
    parser.add_argument('--params', default='',
                        help='params YAML (node "kbm" or "network"); default: built-in defaults')
    parser.add_argument('--name', default='', help='model_name attribute (default: file stem)')
    parser.add_argument('--method', default='piaug', choices=('vanilla', 'pinn', 'piaug'),
                        help='training method recorded for a network (default: piaug)')
    parser.add_argument('--seed', type=argtypes.seed, default=0,
                        help='initialisation seed (network)')
    parser.add_argument('--data', default='', help='where the constants or weights come from')
    parser.add_argument('--from', dest='source', default='', metavar='PT',
                        help='network: take the weights, method and metadata of this model file')
    parser.add_argument('--precision', choices=('fp32', 'int8'), default='fp32',
                        help='network: int8 = dynamic int8 quantisation of the GRU and linear '
                             'layers (CPU only; default fp32)')
    parser.add_argument('--no-card', action='store_true', help='do not write the .md card')


def _command_line(args: argparse.Namespace) -> str:
    parts = ['piaug', 'export', args.kind]
    if args.params:
        parts += ['--params', args.params]
    parts += ['--out', args.out]
    if args.name:
        parts += ['--name', args.name]
    if args.kind == 'network' and args.source:
        parts += ['--from', args.source]
    elif args.kind == 'network':
        parts += ['--method', args.method, '--seed', str(args.seed)]
    if args.kind == 'network' and args.precision != 'fp32':
        parts += ['--precision', args.precision]
    if args.data:
        parts += ['--data', args.data]
    return ' '.join(shlex.quote(p) for p in parts)


def _build_kbm(args: argparse.Namespace) -> Tuple[Any, float, str, Dict[str, Any]]:
    from piaug_nav.core.config import flatten, load_config
    from piaug_nav.core.dynamics.kbm import KBMConfig, KBMModelFile
    # a relative --params not found here is the package's (params/kbm.yaml from anywhere)
    config = load_config(paths.resolve(str(args.params)), 'kbm', KBMConfig) if args.params \
        else KBMConfig()
    data = args.data or (f'constants from {args.params}' if args.params else
                         'KBMConfig defaults (lab fit, TARTANDRIVE.md §3.2 kbm_50)')
    metadata = {'constants': flatten(config), 'normalisation': 'none', 'data': data,
                'equations': 'paper Eq. 1, midpoint integration Eq. 2b'}
    return KBMModelFile(config), config.dt, 'kbm', metadata


def _build_network(args: argparse.Namespace) -> Tuple[Any, float, str, Dict[str, Any]]:
    import torch

    from piaug_nav.core.config import load_config
    from piaug_nav.core.dynamics.network import NetworkConfig, PIAugNet
    config = load_config(args.params, 'network', NetworkConfig) if args.params else \
        NetworkConfig()
    if args.source:
        net, dt, method, metadata = _from_file(args.source)
    else:
        torch.manual_seed(args.seed)
        net, dt, method = PIAugNet(config), config.dt, args.method
        metadata = {**net.describe(),
                    'data': args.data or f'untrained: random initialisation, seed {args.seed}'}
    if args.precision == 'int8':
        from piaug_nav.core.dynamics.network import QuantizedPIAugNet
        net = QuantizedPIAugNet(net.eval())
    return net, dt, method, {**metadata, 'precision': args.precision}


def _from_file(source: str, flag: str = '--from') -> Tuple[Any, float, str, Dict[str, Any]]:
    """Return (PIAugNet with the weights of network file ``source``, dt, method, metadata).

    ``flag`` is the option that named the file, for the error messages.
    """
    from piaug_nav.core.dynamics.modelfile import load_model
    from piaug_nav.core.dynamics.network import NetworkConfig, PIAugNet
    loaded = load_model(source)
    meta = dict(loaded.metadata)
    if loaded.method == 'kbm' or not isinstance(meta.get('network'), dict):
        raise UserError(f'{flag} {source}: not a network model file (no network sizes)')
    if meta.get('precision', 'fp32') != 'fp32':
        raise UserError(f'{flag} {source}: re-export from the fp32 file, not an int8 one')
    fields = NetworkConfig.__dataclass_fields__
    sizes = {k: tuple(v) if isinstance(v, list) else v for k, v in meta['network'].items()
             if k in fields}
    net = PIAugNet(NetworkConfig(**sizes))
    try:
        net.load_state_dict(loaded.module.state_dict())
    except RuntimeError as exc:
        raise UserError(f'{flag} {source}: weights do not fit PIAugNet '
                        f'({str(exc).splitlines()[0]})') from None
    for key in ('context_size', 'dt', 'method', 'model_name', 'precision'):
        meta.pop(key, None)
    meta['source'] = f'weights of {source} (model_name {loaded.model_name})'
    return net.eval(), loaded.dt, loaded.method, meta


def _card(name: str, path: pathlib.Path, kind: str, command: str, meta: Dict[str, Any]) -> str:
    scalars = [(k, v) for k, v in sorted(meta.items()) if not isinstance(v, dict)]
    lines = [f'# Model card: {name}', '', NOTES[kind], '',
             'Produced by (run in the repository root):', '', '```bash', command, '```', '',
             '| field | value |', '|---|---|']
    lines += [f'| {k} | `{v}` |' for k, v in scalars]
    for key, table in sorted((k, v) for k, v in meta.items() if isinstance(v, dict)):
        lines += ['', f'## {key}', '', '| name | value |', '|---|---|']
        lines += [f'| {k} | `{v}` |' for k, v in table.items()]
    lines += ['', '## Use', '', '```python',
              'from piaug_nav.core.dynamics.modelfile import load_model',
              f"model = load_model('{path.as_posix()}', 'cpu')  # validated",
              'context = model.encode(state, image, maps)  # [1,16], [1,3,128,128], [1,7,64,64]',
              'states = model.rollout(context, state, actions)  # [K,T,2] -> [K,T,16]', '```',
              '', 'Contract and state layout: `docs/conventions.md`.', '']
    return '\n'.join(lines)


def run(args: argparse.Namespace) -> int:
    """Build the model, export it, write the card."""
    from piaug_nav.core.dynamics.modelfile import export_model
    out = pathlib.Path(args.out)
    if out.is_dir():
        raise UserError(f'--out {out} is a directory; give a file name such as {out}/model.pt')
    if out.suffix != '.pt':
        raise UserError(f'--out {out} must end in .pt')
    name = args.name or out.stem
    if args.kind == 'kbm' and (args.source or args.precision != 'fp32'):
        raise UserError('--from and --precision are for network files')
    build = _build_kbm if args.kind == 'kbm' else _build_network
    module, dt, method, metadata = build(args)
    try:
        loaded = export_model(module, out, dt=dt, method=method, model_name=name,
                              metadata=metadata)
        if not args.no_card:
            note = 'network_from' if args.kind == 'network' and args.source else args.kind
            card = _card(name, out, note, _command_line(args), loaded.metadata)
            from piaug_nav.core.dynamics.modelfile import portable  # torch: not for --help
            write_text_atomic(out.with_suffix('.md'), portable(card))  # no machine paths
    except OSError as exc:
        raise UserError(f'cannot write {out}: {exc.strerror or exc}') from None
    print(f'wrote {out} ({method}, dt {dt} s, context {loaded.context_size})'
          + ('' if args.no_card else f' and {out.with_suffix(".md")}'))
    return 0
