"""bag_replay_node as a real process: topics, /clock, the remapped /cmd, rate, bad bags."""

import dataclasses
import json
import subprocess

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import pytest
import ros_harness
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, PointCloud2
from std_msgs.msg import Float32

from piaug_nav.core.sim.config import SimConfig
from piaug_nav.ros import msgs

TOPICS = {'/recorded/cmd': TwistStamped, '/cmd': TwistStamped, '/clock': Clock,
          '/odometry/filtered_odom': Odometry, '/ros_talon/current_position': Float32,
          '/velodyne_1/velodyne_points': PointCloud2,
          '/multisense/left/image_rect_color': Image}


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    from piaug_nav.core.sim.record import record
    c = SimConfig()
    c = dataclasses.replace(c, world=dataclasses.replace(c.world, size=60.0),
                            lidar=dataclasses.replace(c.lidar, azimuth_steps=600),
                            imu=dataclasses.replace(c.imu, enabled=False))
    return record(c, 2.0, tmp_path_factory.mktemp('bag'), 'ros1', stem='drive').bag


def play(launch, ros_client, tmp_path, bag, **params):
    received = {t: ros_client.subscribe(tp, t, 100) for t, tp in TOPICS.items()}
    stats = tmp_path / 'stats.json'
    args = [f'{k}:={v}' for k, v in {'bag': bag, 'stats_file': stats,
                                     'wait_for_subscribers': 10.0, **params}.items()]
    proc = launch('bag_replay_node', 'bag_replay_node', wait=False,
                  ros_args=[a for p in args for a in ('-p', p)])
    ros_client.spin_until(lambda: not proc.alive(), 60)
    ros_client.spin_for(0.5)
    assert proc.wait(10) == 0, proc.output()
    return received, json.loads(stats.read_text()), proc.output()


def test_plays_every_topic_with_clock_and_the_recorded_cmd_elsewhere(launch, ros_client,
                                                                     tmp_path, bag):
    got, stats, log = play(launch, ros_client, tmp_path, bag)
    assert not got['/cmd'], 'the recorded command must not be on /cmd'
    assert len(got['/recorded/cmd']) == 40 and len(got['/odometry/filtered_odom']) == 100
    assert len(got['/velodyne_1/velodyne_points']) == 20
    assert got['/velodyne_1/velodyne_points'][0].width > 1000
    assert len(got['/multisense/left/image_rect_color']) == 20
    clock = [msgs.stamp_to_sec(m.clock) for m in got['/clock']]
    assert clock == sorted(clock) and clock[0] == pytest.approx(1.7e9, abs=0.02)
    assert clock[-1] == pytest.approx(1.7e9 + 2.0, abs=0.05)
    odom = got['/odometry/filtered_odom'][-1]
    assert msgs.stamp_to_sec(odom.header.stamp) == pytest.approx(1.7e9 + 2.0, abs=0.03)
    assert stats['topics']['/recorded/cmd']['published'] == 40 and stats['done']
    assert '/wheel_rpm' in stats['skipped'] and 'skipping /wheel_rpm' in log
    assert '/cmd -> /recorded/cmd' in log


@pytest.mark.parametrize('rate', [4.0])
def test_rate_factor_scales_playback(launch, ros_client, tmp_path, bag, rate):
    got, stats, _ = play(launch, ros_client, tmp_path, bag, rate=rate,
                         include=['/cmd', '/odometry/filtered_odom'])
    clock = [msgs.stamp_to_sec(m.clock) for m in got['/clock']]
    assert clock == sorted(clock) and clock[-1] - clock[0] == pytest.approx(2.0, abs=0.05)
    assert stats['rate'] == rate and len(got['/recorded/cmd']) == 40
    assert stats['bag_seconds'] == pytest.approx(2.0, abs=0.05)
    # The node's own accounting, not the client's receipt times: no message is published
    # before its due time w0 + t / rate, so however slow the machine the wall time is at
    # least bag / rate (load only makes it longer). That the schedule is bag / rate and not
    # slower is test_replay_bag's fake-clock test of the same loop.
    assert stats['wall_seconds'] >= stats['bag_seconds'] / rate, stats
    assert not got['/velodyne_1/velodyne_points']  # not included


def test_a_replay_that_cannot_keep_up_says_so(launch, ros_client, tmp_path, bag):
    # a zero tolerance counts every message published after its due time as late
    got, stats, log = play(launch, ros_client, tmp_path, bag, rate=50.0, late_tolerance=0.0,
                           stats_period=0.02)
    assert stats['late'] > 0 and stats['published'] == sum(
        s['published'] for s in stats['topics'].values())
    assert 'late' in log
    assert len(got['/recorded/cmd']) == 40, 'late messages are still delivered'


@pytest.mark.parametrize('kind', ['missing', 'truncated'])
def test_a_bad_bag_is_one_line_and_exit_2(tmp_path, bag, kind):
    path = tmp_path / 'missing.bag'
    if kind == 'truncated':
        data = bag.read_bytes()
        path = tmp_path / 'truncated.bag'
        path.write_bytes(data[:len(data) // 3])
    cmd = ros_harness.executable('bag_replay_node') + ['--ros-args', '-p', f'bag:={path}']
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and str(path) in lines[0] and 'Traceback' not in result.stderr
