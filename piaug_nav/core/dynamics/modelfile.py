"""Dynamics model files: export to TorchScript and load with validation (``contract.py``).

A model file is a ``torch.jit.script`` module with ``encode`` and ``rollout`` and the
attributes ``dt``, ``method``, ``model_name`` and ``metadata`` (a JSON string); it loads with
plain ``torch.jit.load``, without this package. :func:`load_model` rejects a wrong, truncated
or foreign file with a one-line :class:`UserError`.

A model file holds no path of the machine that wrote it: the metadata's strings lose the
working directory's and the repository's absolute prefix (:func:`portable`), and the
TorchScript debug records (``*.debug_pkl``: source ranges that name every source file by its
absolute path) are left out of the archive. Without them a TorchScript runtime error names
the operation but not the Python source line; the code in the archive is still readable.
"""

import copy
import dataclasses
import io
import json
import os
import pathlib
import tempfile
from typing import Any, Dict, Iterable, List, Mapping, Sequence, Union
import zipfile

import torch
from torch import nn, Tensor

from piaug_nav.core.dynamics.contract import ATTRIBUTES, IMAGE_SHAPE, MAPS_SHAPE, METHODS
from piaug_nav.core.dynamics.state import ACTION_DIM, STATE_DIM
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import atomic_path
from piaug_nav.core.paths import not_a_file, share_dir

PathLike = Union[str, pathlib.Path]
PROBE_K, PROBE_T = 3, 4


@dataclasses.dataclass(frozen=True)
class LoadedModel:
    """A validated model file; ``encode``/``rollout`` call the TorchScript module."""

    module: torch.jit.ScriptModule
    path: pathlib.Path
    device: torch.device
    dt: float
    method: str
    model_name: str
    context_size: int
    metadata: Dict[str, Any]

    def encode(self, state: Tensor, image: Tensor, maps: Tensor) -> Tensor:
        """Return context (B, Z) for state (B, 16), image (B, 3, 128, 128), maps (B, 7, 64, 64)."""
        return self.module.encode(state, image, maps)

    def rollout(self, context: Tensor, state: Tensor, actions: Tensor) -> Tensor:
        """Return states (K, T, 16) for context (B, Z), state (B, 16), actions (K, T, 2)."""
        return self.module.rollout(context, state, actions)


def _one_line(exc: BaseException) -> str:
    """Return the informative sentence of an exception (TorchScript puts it last), shortened."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    text = (lines[-1] if len(lines) > 1 else lines[0]) if lines else type(exc).__name__
    text = text.split('. ')[0]
    return text if len(text) <= 160 else text[:157] + '...'


def probe_inputs(device: Union[str, torch.device] = 'cpu') -> Dict[str, Tensor]:
    """Return a valid B = 1 probe: level vehicle at 2 m/s, grey image, flat maps, K x T actions."""
    state = torch.zeros(1, STATE_DIM, device=device)
    state[0, 3], state[0, 6], state[0, 9], state[0, 15] = 1.0, 1.0, 2.0, 0.05
    actions = torch.zeros(PROBE_K, PROBE_T, ACTION_DIM, device=device)
    actions[..., 0] = 0.5
    actions[..., 1] = torch.linspace(-0.5, 0.5, PROBE_K, device=device).unsqueeze(-1)
    return {'state': state, 'image': torch.full((1,) + IMAGE_SHAPE, 0.5, device=device),
            'maps': torch.zeros((1,) + MAPS_SHAPE, device=device), 'actions': actions}


def _check_tensor(name: str, value: Any, shape: tuple) -> None:
    if not isinstance(value, Tensor):
        raise UserError(f'{name} returned {type(value).__name__}, not a tensor')
    if tuple(value.shape) != shape or value.dtype != torch.float32:
        raise UserError(f'{name} returned {value.dtype} {list(value.shape)}, expected '
                        f'float32 {list(shape)}')
    if not bool(torch.isfinite(value).all()):
        raise UserError(f'{name} returned non-finite values on the probe input')


def _probe(module: Any, device: Union[str, torch.device]) -> int:
    """Run encode and rollout (B = 1 and B = K) on the probe; return the context size Z."""
    p = probe_inputs(device)
    k, t = PROBE_K, PROBE_T
    with torch.inference_mode():
        context = module.encode(p['state'], p['image'], p['maps'])
        z = context.shape[-1] if isinstance(context, Tensor) and context.dim() == 2 else -1
        _check_tensor('encode', context, (1, z))
        shared = module.rollout(context, p['state'], p['actions'])
        _check_tensor('rollout (B = 1)', shared, (k, t, STATE_DIM))
        per_sample = module.rollout(context.expand(k, z), p['state'].expand(k, STATE_DIM),
                                    p['actions'])
        _check_tensor('rollout (B = K)', per_sample, (k, t, STATE_DIM))
    tol = probe_tolerance(shared.device)
    if not torch.allclose(shared, per_sample, rtol=tol, atol=tol):
        diff = float((shared - per_sample).abs().max())
        raise UserError(f'rollout with B = 1 differs from B = K on the probe by {diff:.2g} '
                        f'(> {tol:g} on {shared.device.type}): broken NN_OPT')
    return int(z)


def probe_tolerance(device: Union[str, torch.device]) -> float:
    """Return the B = 1 vs B = K tolerance (rtol = atol) of the load-time probe on ``device``.

    CPU: 1e-5, 40x the largest difference measured on the shipped models (2.4e-7: vanilla,
    pinn, piaug; 0 for the KBM files), so a file whose shared-encoding path is wrong by more
    than float32 rounding is rejected. CUDA: 1e-3, for TF32 and batch-size-dependent GPU
    kernels (not measured on this project's CPU-only machines).
    """
    return 1e-3 if torch.device(device).type == 'cuda' else 1e-5


def _validate(module: Any, device: Union[str, torch.device]) -> Dict[str, Any]:
    """Check interface, attributes and metadata; return the parsed metadata."""
    for name in ('encode', 'rollout'):
        if not (hasattr(module, '_c') and module._c._has_method(name)):
            raise UserError(f'it has no {name}() method: not a dynamics model file')
    missing = [name for name in ATTRIBUTES if not hasattr(module, name)]
    if missing:
        raise UserError(f'it lacks the attribute(s) {", ".join(missing)}')
    if not isinstance(module.dt, float) or not module.dt > 0:
        raise UserError(f'attribute dt must be a positive float, got {module.dt!r}')
    if module.method not in METHODS:
        raise UserError(f'attribute method must be one of {", ".join(METHODS)}')
    try:
        metadata = json.loads(module.metadata)
    except (TypeError, ValueError):
        raise UserError('attribute metadata is not a JSON string') from None
    if not isinstance(metadata, dict):
        raise UserError('attribute metadata is not a JSON object')
    try:
        metadata['context_size'] = _probe(module, device)
    except UserError:
        raise
    except Exception as exc:  # anything a foreign module does on the probe is its fault
        raise UserError(f'probe failed: {_one_line(exc)}') from None
    return metadata


def load_model(path: PathLike, device: Union[str, torch.device] = 'cpu') -> LoadedModel:
    """Load and validate a model file; raise UserError with a one-line reason if it is bad."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise UserError(f'model file {path} {not_a_file(path)}')
    if not os.access(path, os.R_OK):
        raise UserError(f'model file {path} is not readable (permission denied)')
    try:
        module = torch.jit.load(str(path), map_location=device)
    except Exception as exc:  # torch raises RuntimeError, ValueError, ... for foreign bytes
        raise UserError(f'{path} is not a TorchScript model file ({_one_line(exc)})') from None
    try:
        metadata = _validate(module, device)
    except UserError as exc:
        raise UserError(f'{path}: {exc}') from None
    return LoadedModel(module=module, path=path, device=torch.device(device), dt=module.dt,
                       method=module.method, model_name=module.model_name,
                       context_size=metadata['context_size'], metadata=metadata)


def load_models(paths: Sequence[PathLike],
                device: Union[str, torch.device] = 'cpu') -> List[LoadedModel]:
    """Load several model files for one table; raise UserError unless their names differ.

    Reports key their columns by ``model_name`` (stored in the file, not its path), so two
    files of one name, e.g. ``a/piaug.pt`` and ``b/piaug.pt``, would show one of them twice.
    """
    models = [load_model(path, device) for path in paths]
    names = [m.model_name for m in models]
    if len(set(names)) != len(names):
        raise UserError(f'model names must differ, got {", ".join(names)} (the name '
                        'is stored in the file: export one again with piaug export --name)')
    return models


def export_model(module: nn.Module, path: PathLike, *, dt: float, method: str,
                 model_name: str, metadata: Mapping[str, Any]) -> LoadedModel:
    """
    Script ``module`` with the contract attributes, write it atomically and return it loaded.

    The file is validated (as by :func:`load_model`) before it replaces ``path``, so a
    failing export leaves the old file in place.
    :param module: an eager module with exported ``encode`` and ``rollout``
    :param metadata: JSON-serialisable facts (sizes, normalisation, constants, data, metrics)
    """
    if method not in METHODS:
        raise UserError(f'method must be one of {", ".join(METHODS)}, got {method!r}')
    module = copy.deepcopy(module).cpu().float().eval()
    meta = {'dt': float(dt), 'method': method, 'model_name': model_name,
            'state_dim': STATE_DIM, 'action_dim': ACTION_DIM, 'image_shape': list(IMAGE_SHAPE),
            'maps_shape': list(MAPS_SHAPE), 'context_size': _probe(module, 'cpu'), **metadata}
    module.dt, module.method, module.model_name = float(dt), method, model_name
    module.metadata = json.dumps(portable(meta), sort_keys=True)
    return _write(torch.jit.script(module), pathlib.Path(path))


def make_portable(path: PathLike) -> LoadedModel:
    """Rewrite the model file ``path`` in place as :func:`export_model` writes one today.

    Its code and weights are kept as they are; the metadata loses absolute prefixes and the
    archive its debug records (for files written before exports did so).
    """
    path = pathlib.Path(path)
    load_model(path)  # a one-line UserError for anything that is not a model file
    scripted = torch.jit.load(str(path), map_location='cpu')
    scripted.metadata = json.dumps(portable(json.loads(scripted.metadata)), sort_keys=True)
    return _write(scripted, path)


def portable(value: Any, roots: Iterable[PathLike] = ()) -> Any:
    """Return JSON-like ``value`` with ``<root>/`` removed from its strings, recursively.

    The roots are the working directory, the repository (share dir) and ``roots``: what a
    command line or a report says about its data reads the same on every machine. A path
    outside them under the temporary directory or the home directory is written
    ``<tmp>/...`` or ``~/...``: no report names a directory of the machine that made it.
    """
    prefixes = sorted({f'{pathlib.Path(r).resolve().as_posix().rstrip("/")}/' for r in
                       (os.getcwd(), share_dir(), *roots)}, key=len, reverse=True)
    placeholders = [(f'{pathlib.Path(d).resolve().as_posix().rstrip("/")}/', name)
                    for d, name in ((tempfile.gettempdir(), '<tmp>/'),
                                    (pathlib.Path.home(), '~/'))
                    if pathlib.Path(d).resolve() != pathlib.Path('/')]

    def clean(v: Any) -> Any:
        if isinstance(v, str):
            for prefix in prefixes:
                v = v.replace(prefix, '')
            for prefix, name in placeholders:
                v = v.replace(prefix, name)
            return v
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v
    return clean(value)


def without_debug_records(archive: bytes) -> bytes:
    """Return a TorchScript archive without its ``*.debug_pkl`` records (absolute paths)."""
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(archive)) as zin, \
            zipfile.ZipFile(out, 'w', zipfile.ZIP_STORED) as zout:
        for info in zin.infolist():
            if not info.filename.endswith('.debug_pkl'):
                zout.writestr(zipfile.ZipInfo(info.filename, date_time=(1980, 1, 1, 0, 0, 0)),
                              zin.read(info))
    return out.getvalue()


def _write(scripted: torch.jit.ScriptModule, path: pathlib.Path) -> LoadedModel:
    buffer = io.BytesIO()  # saved from memory, the archive's inner folder is named 'archive'
    torch.jit.save(scripted, buffer)
    with atomic_path(path) as tmp:
        tmp.write_bytes(without_debug_records(buffer.getvalue()))
        loaded = load_model(tmp)
    return dataclasses.replace(loaded, path=path)
