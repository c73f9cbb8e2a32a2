"""Model files: the KBM behind the contract, export, load_model validation, models/kbm_lab.pt."""

import json
import pathlib
import tempfile
import zipfile

from helpers.checks import strings_where
import pytest
import torch
from torch import nn

from piaug_nav.core.config import flatten
from piaug_nav.core.dynamics import modelfile
from piaug_nav.core.dynamics.kbm import KBMConfig, KBMModelFile, KinematicBicycle
from piaug_nav.core.dynamics.state import network_to_kbm
from piaug_nav.core.errors import UserError
from piaug_nav.core.paths import models_dir


def _inputs(k=5, t=12, seed=0):
    g = torch.Generator().manual_seed(seed)
    p = modelfile.probe_inputs()
    state = p['state'].clone()
    state[0, 9] = 4.0
    actions = torch.rand(k, t, 2, generator=g) * torch.tensor([1.0, 2.0]) - torch.tensor([0, 1.0])
    return state, p['image'], p['maps'], actions


def _export(tmp_path, module=None, **kwargs):
    args = {'dt': 0.1, 'method': 'kbm', 'model_name': 'test', 'metadata': {}, **kwargs}
    return modelfile.export_model(module or KBMModelFile(), tmp_path / 'm.pt', **args)


def test_kbm_file_rollout_is_the_kbm_and_broadcasts_b1():
    model = KBMModelFile()
    state, image, maps, actions = _inputs()
    context = model.encode(state, image, maps)
    out = model.rollout(context, state, actions)
    assert out.shape == (5, 12, 16) and out.dtype == torch.float32
    x0, pitch, _ = network_to_kbm(state)
    expected = KinematicBicycle().rollout(x0, actions, pitch)
    assert torch.allclose(network_to_kbm(out)[0], expected, atol=1e-5)
    per_sample = model.rollout(context.expand(5, -1), state.expand(5, 16), actions)
    assert torch.allclose(per_sample, out, atol=1e-6)
    with pytest.raises(ValueError, match='batch'):
        model.rollout(context.expand(2, -1), state.expand(2, 16), actions)


def test_exported_file_equals_eager_and_carries_metadata(tmp_path):
    loaded = _export(tmp_path, metadata={'constants': flatten(KBMConfig())})
    plain = torch.jit.load(str(tmp_path / 'm.pt'))
    assert (plain.dt, plain.method, plain.model_name) == (0.1, 'kbm', 'test')
    meta = json.loads(plain.metadata)
    assert meta['constants']['wheelbase'] == 3.0 and meta['context_size'] == 1
    state, image, maps, actions = _inputs()
    eager = KBMModelFile()
    ctx = loaded.encode(state, image, maps)
    assert torch.allclose(loaded.rollout(ctx, state, actions),
                          eager.rollout(eager.encode(state, image, maps), state, actions),
                          atol=1e-6)


def test_shipped_kbm_lab_file():
    loaded = modelfile.load_model(models_dir() / 'kbm_lab.pt')
    assert (loaded.method, loaded.model_name, loaded.dt) == ('kbm', 'kbm_lab', 0.1)
    assert loaded.metadata['constants'] == pytest.approx(flatten(KBMConfig()))
    assert (models_dir() / 'kbm_lab.md').read_text().count('piaug export kbm') == 1


class _NoAttributes(nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x

    @torch.jit.export
    def encode(self, state: torch.Tensor, image: torch.Tensor, maps: torch.Tensor):
        return state

    @torch.jit.export
    def rollout(self, context: torch.Tensor, state: torch.Tensor, actions: torch.Tensor):
        return torch.full(actions.shape[:2] + (16,), float('nan'))


def _bad_files(tmp_path):
    good = _export(tmp_path).path.read_bytes()
    (tmp_path / 'random.pt').write_bytes(bytes(range(256)) * 40)
    (tmp_path / 'truncated.pt').write_bytes(good[:len(good) // 2])
    torch.save({'state_dict': torch.zeros(3)}, tmp_path / 'saved_dict.pt')

    class Plain(nn.Module):
        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return x
    torch.jit.script(Plain()).save(str(tmp_path / 'no_methods.pt'))
    torch.jit.script(_NoAttributes()).save(str(tmp_path / 'no_attributes.pt'))
    return {'missing.pt': 'does not exist', 'random.pt': 'not a TorchScript model file',
            'truncated.pt': 'not a TorchScript model file',
            'saved_dict.pt': 'not a TorchScript model file', 'no_methods.pt': 'no encode()',
            'no_attributes.pt': 'lacks the attribute'}


class _BrokenSharedEncoding(nn.Module):
    """The KBM file, except that a shared (B = 1) state's rollout is off by ``error``."""

    def __init__(self, error: float) -> None:
        super().__init__()
        self.kbm = KBMModelFile()
        self.error = error
        self.dt, self.method, self.model_name, self.metadata = 0.1, 'kbm', 'broken', '{}'

    @torch.jit.export
    def encode(self, state: torch.Tensor, image: torch.Tensor, maps: torch.Tensor):
        return self.kbm.encode(state, image, maps)

    @torch.jit.export
    def rollout(self, context: torch.Tensor, state: torch.Tensor, actions: torch.Tensor):
        out = self.kbm.rollout(context, state, actions)
        return out + self.error if state.shape[0] == 1 else out


@pytest.mark.parametrize('error', [1e-1, 1e-4])
def test_probe_rejects_a_file_whose_b1_rollout_differs_from_bk(tmp_path, error):
    # 1e-4 passed the former 1e-3 tolerance; on CPU the bound is 1e-5 (probe_tolerance)
    torch.jit.script(_BrokenSharedEncoding(error)).save(str(tmp_path / 'm.pt'))
    with pytest.raises(UserError, match='differs from B = K .* broken NN_OPT') as info:
        modelfile.load_model(tmp_path / 'm.pt')
    assert '\n' not in str(info.value)
    assert modelfile.probe_tolerance('cpu') == 1e-5 < error
    assert modelfile.probe_tolerance(torch.device('cuda', 0)) == 1e-3


def test_probe_accepts_every_shipped_model_on_cpu():
    for path in sorted(models_dir().glob('*.pt')):  # max |B = 1 - B = K| measured: 2.4e-7
        assert modelfile.load_model(path).path == path


def test_load_model_rejects_bad_files_with_one_line(tmp_path):
    cases = _bad_files(tmp_path)
    for name, reason in cases.items():
        with pytest.raises(UserError) as info:
            modelfile.load_model(tmp_path / name)
        message = str(info.value)
        assert reason in message and '\n' not in message and len(message) < 300, message


def test_export_validates_before_replacing(tmp_path):
    good = _export(tmp_path)
    before = good.path.read_bytes()
    with pytest.raises(UserError, match='non-finite|float32'):
        _export(tmp_path, module=_NoAttributes())
    assert good.path.read_bytes() == before
    with pytest.raises(UserError, match='method'):
        _export(tmp_path, method='magic')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['m.pt']  # no temporary files left


def _absolute_strings(value):
    """Return the strings of JSON-like ``value`` that hold an absolute path (a leading '/')."""
    return strings_where(value, lambda s: s.startswith('/') or ' /' in s or '=/' in s)


def test_an_export_holds_no_path_of_the_machine_that_wrote_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    data = tmp_path / 'build' / 'data'
    loaded = _export(tmp_path, metadata={'data': str(data), 'command': f'piaug train --data '
                                         f'{data} --out {tmp_path}/m.pt', 'runs': [str(data)]})
    assert loaded.metadata['data'] == 'build/data' and loaded.metadata['runs'] == ['build/data']
    assert loaded.metadata['command'] == 'piaug train --data build/data --out m.pt'
    raw = (tmp_path / 'm.pt').read_bytes()
    assert str(tmp_path).encode() not in raw
    names = zipfile.ZipFile(tmp_path / 'm.pt').namelist()
    assert not [n for n in names if n.endswith('.debug_pkl')]
    assert torch.jit.load(str(tmp_path / 'm.pt')).model_name == 'test'  # plain torch loads it


def test_portable_names_temporary_and_home_paths_outside_the_roots(tmp_path, monkeypatch):
    """Paths outside the working directory and the repository: ``<tmp>/`` and ``~/``.

    Not the directories of this machine (a replay of a bag in /tmp, a model from ~/data).
    """
    work = tmp_path / 'repo'
    work.mkdir()
    monkeypatch.chdir(work)
    tmp, home = pathlib.Path(tempfile.gettempdir()).resolve(), pathlib.Path.home().resolve()
    value = {'bag': f'{tmp}/simbag30/a.bag', 'runs': [f'{home}/data/x', f'{work}/m.pt'],
             'command': f'piaug replay {tmp}/b.bag --out {work}/out', 'n': 3}
    out = modelfile.portable(value)
    assert out['runs'][1] == 'm.pt' and out['command'].endswith(' --out out')
    if tmp_path.resolve().is_relative_to(tmp):  # pytest's tmp_path lies under it: usual
        assert out['bag'] == '<tmp>/simbag30/a.bag' and '<tmp>/b.bag' in out['command']
    if home != pathlib.Path('/') and not str(home).startswith(str(tmp)):
        assert out['runs'][0] == '~/data/x'
    assert out['n'] == 3 and _absolute_strings(out) == []


def test_make_portable_rewrites_an_old_file_and_keeps_its_numbers(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    module = KBMModelFile()
    module.dt, module.method, module.model_name = 0.1, 'kbm', 'old'
    module.metadata = json.dumps({'context_size': 1, 'dt': 0.1, 'method': 'kbm',
                                  'model_name': 'old', 'data': f'{tmp_path}/build/data'})
    torch.jit.save(torch.jit.script(module), str(tmp_path / 'old.pt'))  # as exports used to
    assert str(tmp_path).encode() in (tmp_path / 'old.pt').read_bytes()
    before = modelfile.load_model(tmp_path / 'old.pt')
    after = modelfile.make_portable(tmp_path / 'old.pt')
    assert after.metadata['data'] == 'build/data'
    assert str(tmp_path).encode() not in (tmp_path / 'old.pt').read_bytes()
    state, image, maps, actions = _inputs()
    assert torch.equal(before.rollout(before.encode(state, image, maps), state, actions),
                       after.rollout(after.encode(state, image, maps), state, actions))


def test_shipped_models_hold_no_absolute_path():
    for path in sorted(models_dir().glob('*.pt')):
        loaded = modelfile.load_model(path)
        assert _absolute_strings(loaded.metadata) == [], path
        assert not [n for n in zipfile.ZipFile(path).namelist() if n.endswith('.debug_pkl')]
    for card in sorted(models_dir().glob('*.md')):
        text = card.read_text()
        assert not [d for d in MACHINE_DIRS if d in text], card


MACHINE_DIRS = ('/work/', '/home/', '/root/', '/tmp/', '/Users/')
