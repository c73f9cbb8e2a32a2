"""Hostile input files for the core loaders: one clear UserError naming the file, no traceback.

Params and waypoint YAML (binary, syntax error, a directory), a dataset.json of the wrong shape,
damaged .npy arrays, non-finite or tiny ``minutes``, out-of-range seeds, a ``--resume``
checkpoint that is a model file or another dict, and a coverage set without a valid frame
(CLI audit D1-D3, D7-D9, D11, D13, D17, M1, M2).
"""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import torch

from piaug_nav.core.config import load_config, read_params
from piaug_nav.core.data.dataset import Dataset, FORMAT
from piaug_nav.core.dynamics.kbm import KBMConfig
from piaug_nav.core.dynamics.network import NetworkConfig, PIAugNet
from piaug_nav.core.errors import ConfigError, UserError
from piaug_nav.core.evaluation import coverage
from piaug_nav.core.training import checkpoint, stats
from piaug_nav.core.training.config import MAX_SEED, TrainConfig
from piaug_nav.core.waypoints import load_waypoints

BINARY = bytes([0xe3, 0x00, 0xff, 0xfe, 0x81]) * 20
SYNTAX = 'kbm:\n  ros__parameters:\n    wheelbase: [1, 2\n\n'
FRAMES = 40


def run(*args, cwd=None):
    return subprocess.run([sys.executable, '-m', 'piaug_nav', *map(str, args)],
                          capture_output=True, text=True, timeout=120, cwd=cwd)


def assert_user_error(result, *words):
    """Exit code 2, one line on stderr holding every word, no traceback."""
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    assert len(lines) == 1, result.stderr
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def write_dataset(root, bags=('a', 'b'), frames=FRAMES, states=None, index=None):
    """Write a minimal dataset by hand (two bags of ``frames`` steps of 0.1 s); return root."""
    root.mkdir(parents=True, exist_ok=True)
    for bag in bags:
        folder = root / 'bags' / bag
        folder.mkdir(parents=True)
        x = np.zeros((frames, 16), np.float32)
        x[:, 3], x[:, 6] = 1.0, 1.0  # r00, r11: level, heading along x
        x[:, 9] = 1.0  # 1 m/s forward
        x[:, 0] = 0.1 * np.arange(frames)
        if states is not None:
            x[:] = states
        arrays = {'states': x, 'actions': np.zeros((frames, 2), np.float32),
                  'valid': np.ones(frames, bool),
                  'image': np.zeros((frames, 3, 128, 128), np.uint8),
                  'maps_rgb': np.zeros((frames, 3, 64, 64), np.uint8),
                  'maps_height': np.zeros((frames, 4, 64, 64), np.float16)}
        for name, a in arrays.items():
            np.save(folder / f'{name}.npy', a)
    if index is None:
        index = {'format': FORMAT, 'version': 1, 'label': 'hand-made',
                 'params': {'extract': {'dt': 0.1, 'val_fraction': 0.25}},
                 'bags': [{'id': b, 'frames': frames, 'duration_s': frames * 0.1}
                          for b in bags]}
    (root / 'dataset.json').write_text(json.dumps(index))
    return root


# ------------------------------------------------------------- params and waypoint YAML
def test_binary_params_file_is_a_config_error_naming_it(tmp_path):  # D1
    path = tmp_path / 'garbage.yaml'
    path.write_bytes(BINARY)
    with pytest.raises(ConfigError, match='not a UTF-8 text file') as info:
        load_config(path, 'kbm', KBMConfig)
    assert str(path) in str(info.value)


@pytest.mark.parametrize('name,content,needle', [
    ('garbage.bin', 'binary', 'UTF-8'),  # D1
    ('bad.yaml', 'syntax', 'line 5, column 1'),  # D3
])
def test_a_bad_params_file_on_the_cli_is_one_line_exit_2(tmp_path, name, content, needle):
    path = tmp_path / name
    if content == 'binary':
        path.write_bytes(BINARY)
    else:
        path.write_text(SYNTAX)
    result = run('simulate', '--out', tmp_path / 'sim', '--duration', '0.2', '--profile', 'low',
                 '--params', path)
    assert_user_error(result, str(path), needle)
    assert not (tmp_path / 'sim').exists() or not any((tmp_path / 'sim').iterdir())


def test_binary_waypoint_file_is_a_user_error_naming_it(tmp_path):  # D2
    path = tmp_path / 'wp.yaml'
    path.write_bytes(BINARY)
    with pytest.raises(UserError, match='waypoint file .* is not a UTF-8 text file') as info:
        load_waypoints(path)
    assert str(path) in str(info.value)


def test_yaml_syntax_error_is_one_line_with_the_file_line_and_column(tmp_path):  # D3
    path = tmp_path / 'bad.yaml'
    path.write_text(SYNTAX)
    with pytest.raises(ConfigError) as info:
        read_params(path, 'kbm')
    text = str(info.value)
    assert '\n' not in text and '<unicode string>' not in text, text
    assert text.startswith(f'parameter file {path} is not valid YAML at line 5, column 1: ')
    wp = tmp_path / 'wp.yaml'
    wp.write_text('- {pose: {x: 1, y: 2}\n')
    with pytest.raises(UserError) as info:
        load_waypoints(wp)
    assert f'waypoint file {wp} is not valid YAML at line 2, column 1' in str(info.value)


@pytest.mark.parametrize('text, words', [
    ('a: 2001-13-45\n', 'month must be in 1..12'),  # a date the loader cannot build
    ('a: "\x00"\n', 'at character 5'),  # a character YAML refuses
    ('[' * 5000 + ']' * 5000, 'nested too deeply'),
])
def test_other_yaml_loader_failures_are_config_errors(tmp_path, text, words):  # D1, D3
    path = tmp_path / 'odd.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match='is not valid YAML') as info:
        read_params(path, 'kbm')
    assert words in str(info.value) and '\n' not in str(info.value)


def test_a_directory_is_reported_as_a_directory(tmp_path):  # M1
    with pytest.raises(ConfigError, match=f'parameter file {tmp_path} is a directory, not a '
                                          'file'):
        load_config(tmp_path, 'kbm', KBMConfig)
    with pytest.raises(UserError, match=f'waypoint file {tmp_path} is a directory'):
        load_waypoints(tmp_path)
    with pytest.raises(ConfigError, match='cannot read parameter file .*No such file'):
        load_config(tmp_path / 'none.yaml', 'kbm', KBMConfig)


# ------------------------------------------------------------- dataset.json and arrays
def _base_index():
    return {'format': FORMAT, 'version': 1,
            'params': {'extract': {'dt': 0.1, 'val_fraction': 0.25}},
            'bags': [{'id': 'a', 'frames': FRAMES, 'duration_s': 4.0}]}


def _with(**changes):
    index = _base_index()
    for key, value in changes.items():
        if key == 'extract':
            index['params']['extract'].update(value)
        elif key == 'bag':
            index['bags'][0].update(value)
        elif value is None:
            del index[key]
        else:
            index[key] = value
    return index


@pytest.mark.parametrize('index, words', [
    ([1, 2, 3], 'dataset.json is not a piaug dataset index: it holds a list, not a JSON object'),
    ('just a string', 'dataset.json is not a piaug dataset index: it holds a string'),
    (7, 'dataset.json is not a piaug dataset index: it holds a single value'),
    ({'format': 'other'}, 'is not a piaug dataset or holds no bag'),
    (_with(params=None), 'is damaged: it has no "params"'),
    (_with(params={'extract': 5}), 'is damaged: it has no "params"'),
    (_with(extract={'dt': 'fast'}), 'params.extract.dt must be a positive number of seconds'),
    (_with(extract={'dt': 0}), 'params.extract.dt must be a positive'),
    (_with(extract={'val_fraction': 1.5}), 'params.extract.val_fraction must be a number in'),
    (_with(bags={'a': 1}), '"bags" must be a list'),
    (_with(bags=['a']), 'bag 0 must be an object'),
    (_with(bag={'id': '../a'}), 'bag 0 needs a unique "id" that is a folder name'),
    (_with(bag={'frames': 'many'}), 'bag a: "frames" must be a count'),
    (_with(bag={'duration_s': None}), 'bag a: "duration_s" must be a number >= 0'),
])
def test_dataset_json_of_the_wrong_shape_is_a_user_error(tmp_path, index, words):  # D7
    root = write_dataset(tmp_path / 'ds', bags=('a',), index=index)
    with pytest.raises(UserError) as info:
        Dataset(root)
    assert words in str(info.value) and str(root) in str(info.value), str(info.value)


def test_dataset_json_of_the_wrong_shape_on_the_cli_is_one_line_exit_2(tmp_path):  # D7
    root = write_dataset(tmp_path / 'ds', bags=('a',), index=_with(params=None))
    result = run('fit-kbm', '--data', root, '--out', tmp_path / 'k.pt')
    assert_user_error(result, str(root / 'dataset.json'), 'damaged', '"params"')


def test_the_hand_made_dataset_is_valid(tmp_path):
    data = Dataset(write_dataset(tmp_path / 'ds'))
    assert data.ids == ['a', 'b'] and data.dt == 0.1 and data.val_fraction == 0.25
    assert len(data.windows(5)) == 2 * (FRAMES - 5)


@pytest.mark.parametrize('content, words', [
    (b'this is no array at all' * 10, 'states.npy is not a .npy array file'),
    (b'\x80\x04\x95' + bytes(40), 'states.npy is not a .npy array file'),  # a pickle
])
def test_garbage_npy_says_not_an_array_file_not_allow_pickle(tmp_path, content, words):  # M2
    root = write_dataset(tmp_path / 'ds', bags=('a',))
    (root / 'bags' / 'a' / 'states.npy').write_bytes(content)
    with pytest.raises(UserError) as info:
        Dataset(root)
    assert words in str(info.value) and 'pickle' not in str(info.value), str(info.value)


def test_truncated_missing_and_non_numeric_npy(tmp_path):  # M2
    root = write_dataset(tmp_path / 'ds', bags=('a',))
    folder = root / 'bags' / 'a'
    data = (folder / 'image.npy').read_bytes()
    (folder / 'image.npy').write_bytes(data[:len(data) // 2])
    with pytest.raises(UserError, match='image.npy is truncated or damaged'):
        Dataset(root)
    (folder / 'image.npy').unlink()
    with pytest.raises(UserError, match='is incomplete: image.npy is missing'):
        Dataset(root)
    np.save(folder / 'image.npy', np.zeros((FRAMES, 3, 128, 128), np.uint8))
    np.save(folder / 'actions.npy', np.full((FRAMES, 2), 'x'))
    with pytest.raises(UserError, match=r'actions.npy \(<U1\) hold no numbers'):
        Dataset(root)


# ------------------------------------------------------------- minutes
@pytest.mark.parametrize('minutes', [math.nan, math.inf, -math.inf])
def test_non_finite_minutes_are_refused(tmp_path, minutes):  # D8
    data = Dataset(write_dataset(tmp_path / 'ds'))
    with pytest.raises(UserError, match='minutes must be a finite number >= 0'):
        data.windows(5, 'train', minutes=minutes)


@pytest.mark.parametrize('minutes', [math.nan, math.inf])
def test_train_config_refuses_non_finite_minutes(minutes):  # D8
    with pytest.raises(ValueError, match='data_minutes must be a finite number'):
        TrainConfig(data_minutes=minutes)


def test_tiny_minutes_never_select_the_whole_dataset(tmp_path):  # D9
    data = Dataset(write_dataset(tmp_path / 'ds'))
    assert len(data.windows(5, 'all')) == 2 * (FRAMES - 5)
    with pytest.raises(UserError, match='the first 0.0001 min of driving .* hold no all '
                                        'sequence of 5 steps'):
        data.windows(5, 'all', minutes=0.0001)
    # 2 bags, 2 / 60 min = 1 s = 10 steps of each bag: starts 0 .. 4 end before step 10
    few = data.windows(5, 'all', minutes=2.0 / 60.0)
    assert len(few) == 10 and few.start.max() == 4
    assert len(data.windows(5, 'all', minutes=1e308)) == 2 * (FRAMES - 5)  # no overflow


# ------------------------------------------------------------- seeds
@pytest.mark.parametrize('seed', [-1, MAX_SEED + 1, 2 ** 63, 99999999999999999999999])
def test_train_config_refuses_seeds_out_of_range(seed):  # D11
    with pytest.raises(ValueError, match='seed must be an integer in'):
        TrainConfig(seed=seed)


def test_the_largest_seed_seeds_every_generator_of_a_run():  # D11
    TrainConfig(seed=MAX_SEED)
    torch.Generator().manual_seed(MAX_SEED * 100_003 + 10 ** 6 + 99_999)  # training.train


@pytest.mark.parametrize('seed', [-1, 2 ** 63])
def test_statistics_refuse_seeds_out_of_range(tmp_path, seed):  # D11
    data = Dataset(write_dataset(tmp_path / 'ds'))
    with pytest.raises(UserError, match=r'seed must be an integer in \[0, 2\^63\)'):
        stats.compute(data, data.windows(5), 4, seed)


# ------------------------------------------------------------- --resume checkpoints
TINY = NetworkConfig(latent=8, gru_hidden=8, action_hidden=4, state_hidden=8,
                     conv_channels=(2, 2, 2, 2))


class _Doubler(torch.nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return 2.0 * x


def _net_and_optimiser():
    net = PIAugNet(TINY)
    optimiser = torch.optim.AdamW(net.parameters(), lr=1e-3)
    return net, optimiser


def _config():
    return TrainConfig(network=TINY)


def test_a_real_checkpoint_round_trips_with_weights_only(tmp_path):  # D13
    net, optimiser = _net_and_optimiser()
    sum(p.sum() for p in net.parameters()).backward()
    optimiser.step()
    history = [{'epoch': 1, 'train_l_d': 0.5, 'val_position': 1.0, 'best': True}]
    path = tmp_path / 'ck.pt'
    checkpoint.save(path, _config(), net, optimiser, history, 2.5)
    other, other_opt = _net_and_optimiser()
    assert checkpoint.load(path, _config(), other, other_opt) == (1, history, 2.5)
    for key, value in net.state_dict().items():
        assert torch.equal(value, other.state_dict()[key]), key
    assert other_opt.state_dict()['state'].keys() == optimiser.state_dict()['state'].keys()
    checkpoint.save_best(tmp_path / 'best.pt', net, 1)
    checkpoint.load_best(tmp_path / 'best.pt', other, 1)
    with pytest.raises(UserError, match='holds epoch 1, the history says 2'):
        checkpoint.load_best(tmp_path / 'best.pt', other, 2)


def test_resume_from_a_torchscript_model_file_is_a_user_error(tmp_path):  # D13
    path = tmp_path / 'model.pt'
    torch.jit.script(_Doubler()).save(str(path))
    net, optimiser = _net_and_optimiser()
    with pytest.raises(UserError, match=f'--resume: {path} is a TorchScript model file, not a '
                                        'piaug train checkpoint'):
        checkpoint.load(path, _config(), net, optimiser)


@pytest.mark.parametrize('content, words', [
    ({'model': {}}, 'is not a piaug train checkpoint (no config, epoch, optimizer, history, '
                    'seconds)'),
    ({'config': [], 'epoch': 1, 'model': {}, 'optimizer': {}, 'history': [{}],
      'seconds': 1.0}, 'is not a piaug train checkpoint (wrong type of config)'),
    ([1, 2], 'is not a piaug train checkpoint (it holds a list, not a dict)'),
    (torch.zeros(3), 'is not a piaug train checkpoint (it holds a Tensor, not a dict)'),
    ({'config': {}, 'epoch': 3, 'model': {}, 'optimizer': {}, 'history': [],
      'seconds': 1.0}, 'is damaged: epoch 3 but 0 epoch(s) of history'),
])
def test_resume_from_another_torch_save_is_a_user_error(tmp_path, content, words):  # D13
    path = tmp_path / 'ck.pt'
    torch.save(content, path)
    net, optimiser = _net_and_optimiser()
    with pytest.raises(UserError) as info:
        checkpoint.load(path, _config(), net, optimiser)
    assert str(info.value) == f'--resume: {path} {words}'


def test_resume_never_unpickles_code(tmp_path):  # D13: weights_only
    path = tmp_path / 'ck.pt'
    torch.save({'config': {}, 'epoch': 0, 'model': {}, 'optimizer': {}, 'history': [],
                'seconds': 0.0, 'extra': _Doubler()}, path)
    net, optimiser = _net_and_optimiser()
    with pytest.raises(UserError, match='is not a piaug train checkpoint \\(it cannot be read'):
        checkpoint.load(path, _config(), net, optimiser)


def test_resume_with_weights_of_another_network_is_a_user_error(tmp_path):  # D13
    net, optimiser = _net_and_optimiser()
    path = tmp_path / 'ck.pt'
    checkpoint.save(path, _config(), net, optimiser, [], 0.0)
    state = torch.load(path, weights_only=True)
    state['model'] = {'nothing': torch.zeros(1)}
    torch.save(state, path)
    with pytest.raises(UserError, match='do not fit the network'):
        checkpoint.load(path, _config(), net, optimiser)


# ------------------------------------------------------------- coverage
def test_coverage_of_a_training_set_without_a_valid_frame_is_a_user_error(tmp_path):  # D17
    good = Dataset(write_dataset(tmp_path / 'good'))
    nan = Dataset(write_dataset(tmp_path / 'nan', states=np.nan))
    assert coverage.coverage(good, [good])['quantities']['speed']['stats']['train']['frames']
    with pytest.raises(UserError, match=f'{nan.path} \\(training set\\) has no valid frame'):
        coverage.coverage(nan, [good])
    with pytest.raises(UserError, match=f'{nan.path} \\(evaluation set\\) has no valid frame'):
        coverage.coverage(good, [nan])


def test_a_value_given_for_a_group_of_parameters_is_called_a_group(tmp_path):  # M4
    path = tmp_path / 'sim.yaml'
    path.write_text('sim_node:\n  ros__parameters:\n    vehicle: 3\n')
    from piaug_nav.core.sim.config import SimConfig
    with pytest.raises(ConfigError, match=r'vehicle of sim_node is a group of parameters '
                                          r'\(vehicle\.\*\), not a value'):
        load_config(path, 'sim_node', SimConfig)
