"""piaug extract on tiny hand-made bags: known values on the 0.1 s grid, resume, bad bags."""

import json
import math
import subprocess
import sys

from helpers import tiny_bag
from helpers.checks import assert_one_error_line
import numpy as np
import pytest
import torch

from piaug_nav.core.data.bagread import bag_format
from piaug_nav.core.data.dataset import Dataset
from piaug_nav.core.dynamics.state import talon_to_delta
from piaug_nav.core.errors import UserError
from piaug_nav.tools import cli

GRID_T = 0.1 * np.arange(1, 30)  # s after START: latest first stamp 0.037 -> 0.1, last 2.937


@pytest.fixture(scope='module')
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp('tiny')
    tiny_bag.write_tiny_bag(root / 'tiny.bag', 'ros1')
    tiny_bag.write_tiny_bag(root / 'tiny2', 'ros2')
    return root


def _extract(*args):
    return subprocess.run([sys.executable, '-m', 'piaug_nav', 'extract', '--quiet',
                           *map(str, args)], capture_output=True, text=True, timeout=120)


@pytest.fixture(scope='module')
def dataset(tiny):
    params = tiny_bag.params_file(tiny / 'params.yaml')
    result = _extract(tiny / 'tiny.bag', tiny / 'tiny2', '--out', tiny / 'ds', '--params',
                      params)
    assert result.returncode == 0, result.stderr
    return Dataset(tiny / 'ds'), result


@pytest.mark.parametrize('bag', [0, 1], ids=['ros1', 'ros2'])
def test_states_and_actions_are_known_values_on_the_grid(dataset, bag):
    ds, _ = dataset
    a = ds.arrays[bag]
    stamps = np.load(ds.path / 'bags' / ds.ids[bag] / 'stamps.npy')
    np.testing.assert_array_equal(stamps, tiny_bag.START_NS + np.round(GRID_T * 1e9))
    s, t = np.asarray(a['states']), GRID_T
    np.testing.assert_allclose(s[:, 0], 2 * t, atol=1e-9)  # interpolated odometry
    np.testing.assert_allclose(s[:, 1], 0.5 * t, atol=1e-9)
    np.testing.assert_allclose(s[:, 2], 0.3, atol=1e-9)
    np.testing.assert_allclose(np.arctan2(s[:, 5], s[:, 3]), 0.1 * t, atol=1e-6)
    np.testing.assert_allclose(s[:, 9:15], np.tile([2.0, 0.1, 0, 0, 0, 0.1], (29, 1)),
                               atol=1e-9)
    delta = talon_to_delta(torch.as_tensor(tiny_bag.talon(t))).numpy()
    np.testing.assert_allclose(s[:, 15], delta, atol=1e-9)  # steering interpolated
    actions = np.asarray(a['actions'])
    np.testing.assert_allclose(actions[:, 0], 0.2 * t, atol=1e-6)  # cmd j = t / 0.05 held
    np.testing.assert_allclose(actions[:, 1], -0.5)
    assert np.asarray(a['valid']).all()


@pytest.mark.parametrize('bag', [0, 1], ids=['ros1', 'ros2'])
def test_observations_are_the_held_image_and_the_mapped_ground(dataset, bag):
    ds, _ = dataset
    a = ds.arrays[bag]
    image = np.asarray(a['image'])
    assert image.shape == (29, 3, 128, 128) and image.dtype == np.uint8
    k = np.arange(29)  # image j stamped 0.1 j + 0.02 is the latest at t = 0.1 (j + 1)
    np.testing.assert_array_equal(image[:, :, 0, 0], np.stack([k, 2 * k, 3 * k], axis=1))
    assert (image == image[:, :, :1, :1]).all()
    heights = np.asarray(a['maps_height']).astype(np.float32)
    assert heights.shape == (29, 4, 64, 64) and a['maps_height'].dtype == np.float16
    seen = heights[:, 2] != 0
    assert seen.mean() > 0.5  # ground 0.2 m above the vehicle origin (z 0.3) in view
    np.testing.assert_allclose(heights[:, 2][seen], tiny_bag.GROUND_Z - 0.3, atol=2e-3)
    np.testing.assert_allclose(heights[:, :2][np.stack([seen] * 2, 1)], 0.2, atol=2e-3)
    assert (heights[:, 3] == 0).all()  # one flat surface: no spread
    assert (heights[:, :3][np.stack([~seen] * 3, 1)] == 0).all()  # empty cells are 0


def test_sequences_have_table_i_stats_and_splits(dataset):
    ds, result = dataset
    table = np.load(ds.path / 'bags' / 'tiny' / 'sequences.npy')
    assert len(table) == 29 - 5 and (table['start'] == np.arange(24)).all()
    np.testing.assert_allclose(table['speed'], 2.0, atol=1e-6)
    np.testing.assert_allclose(table['yaw_rate'], 0.1, atol=1e-6)
    assert (table['V'] == 0).all() and (table['Psi'] == 1).all() and (table['Theta'] == 0).all()
    train, val = ds.windows(5, 'train'), ds.windows(5, 'val')
    cut = round(0.75 * 29)
    assert (train.start + 5 < cut).all() and (val.start >= cut).all() and len(val)
    assert 'sequences/s' in result.stdout
    assert 'skipping 2 topic(s): /extra (unused), /wheel_rpm (unused)' in result.stderr


def test_batch_is_float32_relative_to_the_initial_position(dataset):
    ds, _ = dataset
    w = ds.windows(5)
    b = ds.batch(w, [3, 0])
    assert b.state.dtype == torch.float32 and b.targets.shape == (2, 5, 16)
    assert b.maps.shape == (2, 7, 64, 64) and b.image.shape == (2, 3, 128, 128)
    assert (b.state[:, :3] == 0).all()
    np.testing.assert_allclose(b.targets[0, :, 0].numpy(), 0.2 * np.arange(1, 6), atol=1e-5)
    np.testing.assert_allclose(b.image[0, :, 0, 0].numpy(), np.array([3, 6, 9]) / 255.0,
                               atol=1e-7)


def test_heading_offset_comes_from_the_simulator_metadata(tmp_path):
    tiny_bag.write_tiny_bag(tmp_path / 'run.bag', 'ros1', duration=1.0)
    (tmp_path / 'run.yaml').write_text(f'run:\n  heading_offset: {math.pi / 2}\n')
    params = tiny_bag.params_file(tmp_path / 'params.yaml', source='none')
    assert _extract(tmp_path / 'run.bag', '--out', tmp_path / 'ds', '--params',
                    params).returncode == 0
    s = np.asarray(Dataset(tmp_path / 'ds').arrays[0]['states'])
    np.testing.assert_allclose(np.arctan2(s[:, 5], s[:, 3]), 0.1 * GRID_T[:9] + math.pi / 2,
                               atol=1e-6)
    np.testing.assert_allclose(s[:, 9:12], np.tile([0.1, -2.0, 0.0], (9, 1)), atol=1e-9)
    meta = json.loads((tmp_path / 'ds' / 'bags' / 'run' / 'meta.json').read_text())
    assert meta['heading_offset_from'] == 'simulator metadata'


def test_a_finished_bag_is_skipped_and_a_partial_one_removed(dataset, tiny, capsys):
    ds, _ = dataset
    stale = ds.path / 'bags' / '.partial-tiny-99999'
    stale.mkdir()
    before = (ds.path / 'bags' / 'tiny' / 'meta.json').stat().st_mtime_ns
    code = cli.main(['extract', str(tiny / 'tiny.bag'), str(tiny / 'tiny2'), '--out',
                     str(ds.path), '--params', str(tiny / 'params.yaml'), '--quiet'])
    assert code == 0 and capsys.readouterr().out.count('already extracted') == 2
    assert not stale.exists()
    assert (ds.path / 'bags' / 'tiny' / 'meta.json').stat().st_mtime_ns == before


def test_truncated_and_foreign_bags_fail_in_one_line_and_keep_the_rest(tiny, tmp_path):
    data = (tiny / 'tiny.bag').read_bytes()
    (tmp_path / 'cut.bag').write_bytes(data[:len(data) // 2])
    (tmp_path / 'junk.bag').write_bytes(b'not a bag at all' * 100)
    params = tiny_bag.params_file(tmp_path / 'params.yaml')
    result = _extract(tmp_path / 'cut.bag', tiny / 'tiny.bag', tmp_path / 'junk.bag', '--out',
                      tmp_path / 'ds', '--params', params)
    assert result.returncode == 2 and 'Traceback' not in result.stderr
    errors = [line for line in result.stderr.splitlines() if 'error:' in line]
    assert len(errors) == 2 and 'cut.bag' in errors[0] and 'junk.bag' in errors[1]
    assert Dataset(tmp_path / 'ds').ids == ['tiny']


def test_user_mistakes_exit_2_without_traceback(tiny, tmp_path):
    params = tiny_bag.params_file(tmp_path / 'params.yaml')
    missing = _extract(tmp_path / 'nothing.bag', '--out', tmp_path / 'ds', '--params', params)
    assert_one_error_line(missing.returncode, missing.stderr, 'does not exist')
    bad = params.read_text().replace('horizon: 5', 'horizon: 0')
    (tmp_path / 'bad.yaml').write_text(bad)
    result = _extract(tiny / 'tiny.bag', '--out', tmp_path / 'ds', '--params',
                      tmp_path / 'bad.yaml')
    assert_one_error_line(result.returncode, result.stderr, 'horizon')
    other = params.read_text() + '    cmd:\n      topic: /nope\n'
    (tmp_path / 'other.yaml').write_text(other)
    result = _extract(tiny / 'tiny.bag', '--out', tmp_path / 'ds2', '--params',
                      tmp_path / 'other.yaml')
    # the unused-topic warning comes first (a warning, not the error): one error line
    errors = [line for line in result.stderr.splitlines() if 'error:' in line]
    assert result.returncode == 2 and len(errors) == 1 and 'has no /nope' in errors[0]
    for r in (missing, result):
        assert 'Traceback' not in r.stderr


def test_missing_dataset_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match='not a dataset'):
        Dataset(tmp_path)


def test_ros2_directory_and_ros1_file_are_detected(tiny, tmp_path):
    assert bag_format(tiny / 'tiny.bag') == 'ros1' and bag_format(tiny / 'tiny2') == 'ros2'
    (tmp_path / 'x.txt').write_text('')
    with pytest.raises(UserError, match='neither'):
        bag_format(tmp_path / 'x.txt')


def test_a_damaged_dataset_is_refused_and_non_finite_steps_are_not_used(
        dataset, tmp_path, capsys):
    import shutil
    ds, _ = dataset
    copy = tmp_path / 'ds'
    shutil.copytree(ds.path, copy)
    bag = copy / 'bags' / 'tiny'
    before = Dataset(copy).windows(5)
    states = np.load(bag / 'states.npy')
    states[10, 9] = np.nan  # one valid step's forward speed
    np.save(bag / 'states.npy', states)
    damaged = Dataset(copy)
    assert damaged.non_finite == 1
    assert 'not used' in capsys.readouterr().err
    after = damaged.windows(5)
    # the windows through step 10 of bag 'tiny' (starts 5 .. 10) are gone, the rest kept
    tiny = damaged.ids.index('tiny')
    kept = set(after.start[after.bag == tiny])
    assert kept == set(before.start[before.bag == tiny]) - set(range(5, 11))
    assert np.isfinite(damaged.states(after)).all()
    np.save(bag / 'actions.npy', np.load(bag / 'actions.npy')[:-3])  # three steps short
    with pytest.raises(UserError, match='different lengths'):
        Dataset(copy)


def test_a_broken_type_definition_costs_its_topic_only(tmp_path):
    """A bag with one garbled definition (rosbags refuses it) opens without that one."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import get_typestore, Stores

    from piaug_nav.core.data import bagread
    store = get_typestore(Stores.ROS1_NOETIC)
    msg = store.types['std_msgs/msg/Float32'](data=1.5)
    with Writer(tmp_path / 'broken.bag') as writer:
        good = writer.add_connection('/steer', 'std_msgs/msg/Float32', typestore=store)
        bad = writer.add_connection('/wheel_rpm', 'racepak/msg/rp_wheel_encoders',
                                    msgdef='float32 front_left\nthis is ] not a msg ((\n',
                                    md5sum='0' * 32)
        for i in range(3):
            writer.write(good, 10 ** 9 * (2000 + i), store.serialize_ros1(msg, good.msgtype))
            writer.write(bad, 10 ** 9 * (2000 + i), b'\0' * 4)
    reader = bagread.open_bag(tmp_path / 'broken.bag')
    try:
        assert len(reader.broken) == 1 and reader.broken[0].startswith(
            '/wheel_rpm (racepak/msg/rp_wheel_encoders): ')
        sel = bagread.select(reader, ['/steer', '/wheel_rpm'])
        assert sel.undecodable == ['/wheel_rpm (racepak/msg/rp_wheel_encoders)']
        steer = sel.connections['/steer']
        values = [bagread.scalar(m) for _, _, m in bagread.messages(reader, steer)]
        assert values == [1.5, 1.5, 1.5]
    finally:
        reader.close()
    with Writer(tmp_path / 'clean.bag') as writer:  # a well-formed bag: rosbags' own reader
        good = writer.add_connection('/steer', 'std_msgs/msg/Float32', typestore=store)
        writer.write(good, 10 ** 9 * 2000, store.serialize_ros1(msg, good.msgtype))
    reader = bagread.open_bag(tmp_path / 'clean.bag')
    assert reader.broken == [] and type(reader).__name__ == 'AnyReader'
    reader.close()


def test_stamps_running_backwards_or_shared_are_named():
    from piaug_nav.core.data.streams import stamp_disorder
    ns = 10 ** 9
    stamps = np.array([0, 1, 2, 3, 2, 5]) * ns // 10  # one step back by 0.1 s
    values = np.arange(6.0)[:, None]
    line = stamp_disorder(stamps, values)
    assert '1 header stamps run backwards in bag order (by up to 0.100 s)' in line
    assert '1 messages share a stamp with another of different content' in line
    same = stamp_disorder(np.array([0, 1, 1, 2]) * ns, np.array([[0.0], [1.0], [1.0], [2.0]]))
    assert same == ''  # a duplicated message is harmless
    assert stamp_disorder(np.arange(5) * ns, np.arange(5.0)[:, None]) == ''


def test_a_chunk_that_runs_past_the_end_of_the_file_is_said_to_be_corrupt(tiny, tmp_path):
    """A bare AssertionError or struct error from rosbags is said to be a corrupt bag."""
    from piaug_nav.core.data import bagread
    import struct
    raw = bytearray((tiny / 'tiny.bag').read_bytes())
    pos = 13  # after the '#ROSBAG V2.0\n' magic: records of header_len, header, data_len, data
    while pos < len(raw):
        (header_len,) = struct.unpack_from('<I', raw, pos)
        header = bytes(raw[pos + 4:pos + 4 + header_len])
        (data_len,) = struct.unpack_from('<I', raw, pos + 4 + header_len)
        if b'op=\x05' in header:  # the first chunk record: its data now runs past the end
            struct.pack_into('<I', raw, pos + 4 + header_len, data_len + 10_000_000)
            break
        pos += 8 + header_len + data_len
    else:
        pytest.fail('no chunk in the tiny bag')
    (tmp_path / 'long_chunk.bag').write_bytes(bytes(raw))
    with pytest.raises(bagread.BagError) as info:
        reader = bagread.open_bag(tmp_path / 'long_chunk.bag')
        list(bagread.messages(reader, list(reader.connections)))
    assert 'corrupt or truncated' in str(info.value) and 'AssertionError' not in str(info.value)
