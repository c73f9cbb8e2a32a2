"""TartanDrive conventions from the data: extract and fit-kbm on an exact-KBM fixture bag.

The fixture (helpers/tartandrive_bag.py) is a ROS 1 bag whose vehicle is a known KBM (L 2.4 m,
steer gain -0.40: not the lab's constants) in TartanDrive's conventions (odometry yaw =
heading - pi/2, world-frame twist). Every convention is left ``auto``.
"""

import json
import math
import subprocess
import sys

from helpers import tartandrive_bag as td
import numpy as np
import pytest

from piaug_nav.core.data.dataset import Dataset

ROOT = td.pathlib.Path(__file__).resolve().parents[1]
NO_MAPS = 'extract:\n  ros__parameters:\n    maps: {source: none}\n'


def _piaug(*args):
    return subprocess.run([sys.executable, '-m', 'piaug_nav', *map(str, args)],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)


def _extract(bag, out, *params):
    return _piaug('extract', '--quiet', bag, '--out', out, '--params',
                  ROOT / 'params' / 'extract.yaml', *params)


@pytest.fixture(scope='module')
def tartandrive(tmp_path_factory):
    root = tmp_path_factory.mktemp('td')
    bag, drive = td.write_tartandrive_bag(root / 'td.bag', duration=40.0)
    (root / 'no_maps.yaml').write_text(NO_MAPS)
    result = _extract(bag, root / 'ds', root / 'no_maps.yaml')
    assert result.returncode == 0, result.stderr
    return root, drive, result


def _truth(ds, drive):
    stamps = np.load(ds.path / 'bags' / ds.ids[0] / 'stamps.npy')
    return drive.at((stamps - td.START_NS) * 1e-9)


def test_extract_detects_world_twist_and_quarter_turn_and_gives_body_velocities(tartandrive):
    root, drive, result = tartandrive
    ds = Dataset(root / 'ds')
    s, truth = np.asarray(ds.arrays[0]['states']), _truth(ds, drive)
    assert np.abs(s[:, 9] - truth[:, 3]).max() < 0.05  # body forward speed
    assert np.abs(s[:, 10]).max() < 0.05  # no sideways speed: the vehicle never slid
    heading = np.arctan2(s[:, 5], s[:, 3])  # R_wb's first column
    assert np.abs(np.angle(np.exp(1j * (heading - truth[:, 2])))).max() < 0.02
    meta = json.loads((root / 'ds' / 'bags' / 'td' / 'meta.json').read_text())
    assert meta['twist_frame'] == 'world' and meta['heading_offset'] == pytest.approx(math.pi / 2)
    assert meta['heading_offset_from'] == 'detected'
    det = meta['detection']
    assert det['residual_world'] < 0.05 < 1.0 < det['residual_child']
    assert det['heading_residual'] < 0.02
    # logged once, with both residuals
    assert result.stderr.count('residual child') == 1, result.stderr
    assert 'twist frame world' in result.stderr and 'heading offset +1.5708' in result.stderr


def test_fit_kbm_recovers_the_vehicle_constants(tartandrive, tmp_path):
    root, _, _ = tartandrive
    cfg = tmp_path / 'fit.yaml'
    cfg.write_text('fit_kbm:\n  ros__parameters:\n    horizon: 20\n    stride: 10\n'
                   f'    iterations: 200\n    init_params: {ROOT / "params" / "kbm.yaml"}\n')
    result = _piaug('fit-kbm', '--data', root / 'ds', '--out', tmp_path / 'kbm.pt', '--config',
                    cfg)
    assert result.returncode == 0, result.stderr
    import torch
    constants = json.loads(torch.jit.load(str(tmp_path / 'kbm.pt')).metadata)['constants']
    truth = td.true_kbm()
    assert constants['wheelbase'] == pytest.approx(truth.wheelbase, rel=0.05)
    assert constants['steer_gain'] == pytest.approx(truth.steer_gain, rel=0.05)


def test_a_simulator_convention_bag_is_detected_as_such(tmp_path):
    bag, drive = td.write_tartandrive_bag(tmp_path / 'sim.bag', duration=15.0, seed=1,
                                          convention='simulator')
    (tmp_path / 'no_maps.yaml').write_text(NO_MAPS)
    result = _extract(bag, tmp_path / 'ds', tmp_path / 'no_maps.yaml')
    assert result.returncode == 0, result.stderr
    meta = json.loads((tmp_path / 'ds' / 'bags' / 'sim' / 'meta.json').read_text())
    assert meta['twist_frame'] == 'child' and meta['heading_offset'] == 0.0
    det = meta['detection']
    assert det['residual_child'] < 0.05 < 1.0 < det['residual_world']
    ds = Dataset(tmp_path / 'ds')
    s = np.asarray(ds.arrays[0]['states'])
    assert np.abs(s[:, 9] - _truth(ds, drive)[:, 3]).max() < 0.05


def test_an_undecidable_bag_is_refused_in_one_line_unless_given(tmp_path):
    bag, _ = td.write_tartandrive_bag(tmp_path / 'still.bag', duration=5.0, standing=True)
    (tmp_path / 'no_maps.yaml').write_text(NO_MAPS)
    result = _extract(bag, tmp_path / 'ds', tmp_path / 'no_maps.yaml')
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if 'error' in line]
    assert len(errors) == 1 and 'conventions undecidable: twist frame undecidable' in errors[0]
    assert 'only 0 odometry samples while moving' in errors[0]
    assert 'conventions.twist_frame' in errors[0]
    (tmp_path / 'child.yaml').write_text('extract:\n  ros__parameters:\n    conventions: '
                                         '{twist_frame: world, heading_offset: 1.5707963}\n')
    given = _extract(bag, tmp_path / 'ds2', tmp_path / 'no_maps.yaml', tmp_path / 'child.yaml')
    assert given.returncode == 0, given.stderr


def _contradicted(root, name: str, conventions: str) -> str:
    """Extract the fixture with ``conventions`` given; return its one contradiction line."""
    (root / f'{name}.yaml').write_text('extract:\n  ros__parameters:\n    conventions: '
                                       f'{conventions}\n')
    result = _extract(root / 'td.bag', root / f'ds_{name}', root / 'no_maps.yaml',
                      root / f'{name}.yaml')
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stderr.splitlines() if 'contradicted' in line]
    assert len(lines) == 1, result.stderr
    return lines[0]


def test_given_conventions_the_data_contradict_are_named_and_kept(tartandrive):
    """Conventions set by hand are used, but a bag that says otherwise gets one warning."""
    root, _, _ = tartandrive
    line = _contradicted(root, 'wrong', '{twist_frame: child, heading_offset: 0.0}')
    assert "conventions contradicted by the bag's odometry" in line
    assert 'twist frame world (in force: child' in line
    assert 'heading offset +1.5708 rad (in force: +0.0000' in line
    meta = json.loads((root / 'ds_wrong' / 'bags' / 'td' / 'meta.json').read_text())
    assert meta['twist_frame'] == 'child' and meta['heading_offset'] == 0.0  # as given
    (root / 'right.yaml').write_text('extract:\n  ros__parameters:\n    conventions: '
                                     '{twist_frame: world, heading_offset: 1.5707963}\n')
    right = _extract(root / 'td.bag', root / 'ds_right', root / 'no_maps.yaml',
                     root / 'right.yaml')
    assert right.returncode == 0 and 'contradicted' not in right.stderr, right.stderr


def test_a_given_offset_is_checked_while_the_twist_frame_is_detected(tartandrive):
    """Only one convention given, the other ``auto``: the given one is still checked."""
    line = _contradicted(tartandrive[0], 'offset0', '{heading_offset: 0.0}')
    assert 'heading offset +1.5708 rad (in force: +0.0000)' in line
    assert 'reverse' not in line and 'twist frame world (in force' not in line


def test_a_bag_without_one_valid_sequence_is_an_error_naming_the_stream(tartandrive):
    root, _, _ = tartandrive
    (root / 'stale_image.yaml').write_text('extract:\n  ros__parameters:\n    image: '
                                           '{max_age: 0.001}\n')  # images 20 ms after a step
    result = _extract(root / 'td.bag', root / 'ds_stale', root / 'no_maps.yaml',
                      root / 'stale_image.yaml')
    assert result.returncode == 2, result.stderr
    errors = [line for line in result.stderr.splitlines() if 'error:' in line]
    assert len(errors) == 1 and 'no sequence of 20 valid steps' in errors[0], result.stderr
    assert 'odometry, steering or cmd missing or stale: ' in errors[0]
    assert 'no fresh decodable image: ' in errors[0]


def test_the_bags_own_map_topics_are_refused_naming_what_differs(tmp_path):
    (tmp_path / 'topic.yaml').write_text(
        'extract:\n  ros__parameters:\n    maps: {source: topic}\n')
    bag = tmp_path / 'any.bag'  # refused before any bag is read
    result = _extract(bag, tmp_path / 'ds', tmp_path / 'topic.yaml')
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    for words in ('maps.source topic is refused', 'std = 0', 'relative to the vehicle origin',
                  'x [-2, 10] m', 'maps.source lidar'):
        assert words in result.stderr, words
