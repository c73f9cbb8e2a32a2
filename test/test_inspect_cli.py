"""piaug inspect on the TartanDrive-convention fixture, a simulator-convention one, bad bags."""

import json
import subprocess
import sys

from helpers import tartandrive_bag as td
import pytest

ROOT = td.pathlib.Path(__file__).resolve().parents[1]


def _inspect(*args):
    return subprocess.run([sys.executable, '-m', 'piaug_nav', 'inspect', *map(str, args)],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('inspect')
    return {name: td.write_tartandrive_bag(root / f'{name}.bag', duration=8.0, seed=3,
                                           convention=name, standing=False)[0]
            for name in ('tartandrive', 'simulator')}


def test_markdown_lists_topics_streams_conventions_and_a_verdict(bags):
    result = _inspect(bags['tartandrive'])
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert '| `/odometry/filtered_odom` | nav_msgs/msg/Odometry | 396 | 50.0 | 0.020 |' in out
    assert 'bgr8 64x34' in out and 'fields x y z intensity ring time' in out
    assert 'racepak/msg/rp_wheel_encoders' in out
    assert '- lidar: `/velodyne_1/velodyne_points` present' in out
    assert 'twist frame detected: world' in out and 'heading offset detected: 1.5708' in out
    assert out.count('**Verdict:** READY for extract: twist frame world, heading offset '
                     '+1.5708 rad (detected)') == 1


def test_json_of_both_conventions(bags):
    result = _inspect(bags['tartandrive'], bags['simulator'], '--json')
    assert result.returncode == 0, result.stderr
    tdr, sim = json.loads(result.stdout)
    assert tdr['duration_s'] == pytest.approx(7.9, abs=0.01)
    assert tdr['topics']['/cmd']['rate_hz'] == pytest.approx(79 / 7.89)  # first at 0, then 0.09
    d = tdr['conventions']['detection']
    assert d['residual_world'] < 0.05 and d['residual_child'] > 1.0
    s = sim['conventions']
    assert (s['twist_frame'], s['heading_offset'], s['source']) == ('child', 0.0, 'detected')
    assert s['detection']['residual_child'] < 0.05 < 1.0 < s['detection']['residual_world']
    assert all(n['present'] for n in sim['extract_needs'].values())


def test_not_ready_and_unreadable_bags(tmp_path):
    still, _ = td.write_tartandrive_bag(tmp_path / 'still.bag', duration=3.0, standing=True)
    result = _inspect(still)
    assert result.returncode == 0 and 'NOT READY for extract: twist frame undecidable' in \
        result.stdout
    (tmp_path / 'junk.bag').write_bytes(b'not a bag' * 50)
    for bad in (tmp_path / 'junk.bag', tmp_path / 'missing.bag'):
        result = _inspect(bad)
        assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
        assert result.stderr.startswith('piaug inspect: error: ') and str(bad) in result.stderr


def test_a_bad_bag_among_good_ones_still_reports_the_good_ones(bags, tmp_path):
    """Every readable bag is reported, then the unreadable ones: one line, exit 2."""
    still, _ = td.write_tartandrive_bag(tmp_path / 'still.bag', duration=3.0, standing=True)
    (tmp_path / 'junk.bag').write_bytes(b'not a bag' * 50)
    result = _inspect(bags['tartandrive'], tmp_path / 'junk.bag', bags['simulator'])
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert str(tmp_path / 'junk.bag') in result.stderr
    assert result.stdout.count('**Verdict:** READY for extract') == 2
    # strict JSON: the residuals of an undecidable bag are null, not NaN
    result = _inspect(still, '--json')
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout, parse_constant=lambda c: pytest.fail(f'{c} in JSON'))
    assert report['conventions']['detection']['residual_child'] is None


def _inspect_with(bag, tmp_path, settings: str):
    """Inspect ``bag`` with extract params holding ``settings`` (YAML lines); exit 0."""
    params = tmp_path / 'given.yaml'
    params.write_text('extract:\n  ros__parameters:\n' + settings)
    result = _inspect(bag, '--params', ROOT / 'params' / 'extract.yaml', params)
    assert result.returncode == 0, result.stderr
    return result


def test_given_conventions_the_bag_contradicts_are_flagged(bags, tmp_path):
    result = _inspect_with(bags['tartandrive'], tmp_path, '    conventions: '
                           '{twist_frame: child, heading_offset: 0.0}\n')
    assert "- WARNING: conventions contradicted by the bag's odometry: twist frame world" \
        in result.stdout
    assert 'contradicted' not in _inspect(bags['tartandrive']).stdout  # detected: agrees


def test_every_reason_a_bag_is_not_ready_is_in_the_verdict(bags, tmp_path):
    """A stream slower than its max_age and a contradicted convention: both named."""
    result = _inspect_with(bags['tartandrive'], tmp_path, '    image: {max_age: 0.05}\n'
                           '    conventions: {heading_offset: 0.0}\n')
    verdict = [line for line in result.stdout.splitlines() if line.startswith('**Verdict')]
    assert len(verdict) == 1 and 'NOT READY for extract: ' in verdict[0]
    assert 'FPV image (/multisense/left/image_rect_color) at 10.0' in verdict[0]
    assert 'exceeds max_age 0.05 s' in verdict[0]
    assert 'heading offset +1.5708 rad (in force: +0.0000)' in verdict[0]


def test_a_ros2_bag_listing_its_storage_file_twice_is_refused(tmp_path):
    """Every message was counted twice (READY) and extracted twice, stamps running backwards."""
    import yaml
    from piaug_nav.core.sim.config import SimConfig, WorldConfig
    from piaug_nav.core.sim.record import record
    files = record(SimConfig(world=WorldConfig(size=60.0, clear_radius=8.0)), 0.5, tmp_path,
                   'ros2')
    meta_path = files.bag / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    info = meta['rosbag2_bagfile_information']
    assert _inspect(files.bag).returncode == 0
    info['relative_file_paths'] = info['relative_file_paths'] * 2
    meta_path.write_text(yaml.safe_dump(meta))
    result = _inspect(files.bag)
    assert result.returncode == 2 and result.stdout == '', result.stdout
    name = f'{files.bag.name}.db3'
    assert result.stderr == (f'piaug inspect: error: cannot read {files.bag}: its metadata.yaml '
                             f'lists {name} more than once (relative_file_paths): each message '
                             'would be read as many times\n')
