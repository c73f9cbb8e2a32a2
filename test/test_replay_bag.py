"""Bag replay core: ROS 1 and ROS 2 bags as Jazzy CDR, topic selection, errors, schedule."""

import dataclasses
import struct

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import PointCloud2

from piaug_nav.core.replay.bag import BagError, BagSource, NS, ReplayConfig
from piaug_nav.core.replay.player import play, ReplayStats
from piaug_nav.core.sim.config import SimConfig
from piaug_nav.ros import msgs


def small_config(**sensors) -> SimConfig:
    c = SimConfig()
    world = dataclasses.replace(c.world, size=60.0)
    lidar = dataclasses.replace(c.lidar, azimuth_steps=360)
    imu = dataclasses.replace(c.imu, enabled=False)
    return dataclasses.replace(c, world=world, lidar=lidar, imu=imu, **sensors)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    from piaug_nav.core.sim.record import record
    out = tmp_path_factory.mktemp('bags')
    return {fmt: record(small_config(), 2.0, out, fmt, stem=f'drive_{fmt}').bag
            for fmt in ('ros1', 'ros2')}


@pytest.mark.parametrize('fmt', ['ros1', 'ros2'])
def test_topics_are_remapped_and_messages_are_jazzy_cdr(bags, fmt):
    source = BagSource(ReplayConfig(bag=str(bags[fmt])))
    try:
        outs = {p.out: p for p in source.topics}
        assert '/recorded/cmd' in outs and '/cmd' not in outs
        assert outs['/recorded/cmd'].name == '/cmd'
        assert outs['/wheel_rpm'].msgtype == 'racepak/msg/rp_wheel_encoders'  # registered
        assert abs(source.duration - 2.0) < 0.2
        seen = {}
        for plan, t, data in source.messages():
            seen.setdefault(plan.out, []).append((t, data))
        odom = deserialize_message(seen['/odometry/filtered_odom'][0][1], Odometry)
        assert odom.child_frame_id == 'vehicle' and odom.header.frame_id == 'odom'
        assert msgs.stamp_to_sec(odom.header.stamp) == pytest.approx(1.7e9 + 0.02, abs=1e-6)
        cloud = deserialize_message(seen['/velodyne_1/velodyne_points'][0][1], PointCloud2)
        pts = msgs.pointcloud2_to_arrays(cloud, ('x', 'y', 'z', 'ring', 'time'))
        assert cloud.width > 1000 and np.isfinite(pts['x']).all()
        assert len(seen['/recorded/cmd']) == 40  # 20 Hz x 2 s
        times = [t for values in seen.values() for t, _ in values]
        assert min(times) >= source.start and max(times) < source.stop
    finally:
        source.close()


def test_include_exclude_and_window(bags):
    cfg = ReplayConfig(bag=str(bags['ros1']), include=('/cmd', '/odometry/filtered_odom'),
                       exclude=('/odometry/filtered_odom',), start_offset=0.5, duration=1.0)
    source = BagSource(cfg)
    try:
        assert [p.out for p in source.topics] == ['/recorded/cmd']
        times = [t for _, t, _ in source.messages()]
        assert len(times) == 20
        assert min(times) >= source.bag_start + 0.5 * NS
        assert max(times) < source.bag_start + 1.5 * NS
    finally:
        source.close()


def test_a_custom_remap_replaces_the_default(bags):
    source = BagSource(ReplayConfig(bag=str(bags['ros2']), remap=('/cmd:=/driver/cmd', '')))
    try:
        assert '/driver/cmd' in {p.out for p in source.topics}
    finally:
        source.close()


def bad_bags(tmp_path, good):
    data = good.read_bytes()
    (tmp_path / 'truncated.bag').write_bytes(data[:len(data) // 2])
    i = data.index(b'index_pos=')
    unindexed = bytearray(data)
    unindexed[i + 10:i + 18] = struct.pack('<Q', 0)  # as a recorder killed before closing
    (tmp_path / 'unindexed.bag').write_bytes(bytes(unindexed))
    (tmp_path / 'garbage.bag').write_bytes(b'not a bag at all')
    return {'missing': tmp_path / 'missing.bag', 'truncated': tmp_path / 'truncated.bag',
            'unindexed': tmp_path / 'unindexed.bag', 'garbage': tmp_path / 'garbage.bag',
            'not a ros2 bag': tmp_path}


def test_bad_bags_give_one_line_errors(bags, tmp_path):
    expected = {'missing': 'does not exist', 'truncated': 'damaged', 'unindexed': 'not indexed',
                'garbage': 'magic', 'not a ros2 bag': 'metadata'}
    for name, path in bad_bags(tmp_path, bags['ros1']).items():
        with pytest.raises(BagError) as info:
            BagSource(ReplayConfig(bag=str(path)))
        text = str(info.value)
        assert expected[name] in text and '\n' not in text and str(path) in text, text


def test_bad_selections_are_errors(bags):
    with pytest.raises(BagError, match='no topic /nope'):
        BagSource(ReplayConfig(bag=str(bags['ros1']), include=('/nope',)))
    with pytest.raises(BagError, match='past the end'):
        BagSource(ReplayConfig(bag=str(bags['ros1']), start_offset=60.0))
    with pytest.raises(BagError, match='no bag'):
        BagSource(ReplayConfig())
    with pytest.raises(ValueError):
        ReplayConfig(bag='x', rate=0.0)


class FakeTime:
    """A clock that sleep() advances; publishing can cost time."""

    def __init__(self, publish_cost: float = 0.0) -> None:
        self.t, self.cost, self.published, self.clock = 100.0, publish_cost, [], []

    def now(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s

    def publish(self, topic: str, data: bytes) -> None:
        self.published.append((self.t, topic))
        self.t += self.cost


def test_schedule_follows_the_rate_and_the_clock_follows_the_bag(bags):
    cfg = ReplayConfig(bag=str(bags['ros1']), rate=2.0, include=('/cmd',), clock_period=0.05)
    source = BagSource(cfg)
    fake = FakeTime()
    try:
        stats = play(source, cfg, fake.publish, fake.clock.append, now=fake.now,
                     sleep=fake.sleep)
    finally:
        source.close()
    walls = np.array([w for w, _ in fake.published])
    assert len(walls) == 40 and stats.late == 0 and stats.done
    assert np.allclose(np.diff(walls), 0.05 / 2.0)  # 20 Hz recorded, played twice as fast
    clock = np.diff(fake.clock)
    assert (clock > 0).all() and clock.max() <= 0.05 * NS + 1
    assert fake.clock[0] == source.start


def test_late_messages_are_counted_or_dropped_never_silently_lost(bags):
    for drop in (False, True):
        cfg = ReplayConfig(bag=str(bags['ros1']), rate=4.0, include=('/cmd',),
                           late_tolerance=0.01, drop_late=drop)
        source = BagSource(cfg)
        fake = FakeTime(publish_cost=0.05)  # 50 ms per message, due every 12.5 ms
        try:
            stats = play(source, cfg, fake.publish, None, now=fake.now, sleep=fake.sleep)
        finally:
            source.close()
        s = stats.topics['/recorded/cmd']
        assert s.published + s.dropped == 40
        if drop:
            assert s.dropped > 20 and s.late == 0
            assert f'{s.dropped} dropped late (/recorded/cmd {s.dropped})' in stats.summary()
        else:
            assert s.late > 30 and s.max_late > 1.0 and s.published == 40
            assert 'late' in stats.summary() and '/recorded/cmd' in stats.summary()


def test_every_dropped_or_unconvertible_message_is_logged_and_summarised(bags):
    cfg = ReplayConfig(bag=str(bags['ros1']), rate=4.0,
                       include=('/cmd', '/ros_talon/current_position'), late_tolerance=0.01,
                       drop_late=True)
    source = BagSource(cfg)
    cmd = next(p for p in source.topics if p.out == '/recorded/cmd')
    calls = []

    def broken(raw):  # every /cmd message fails to convert, as a malformed record would
        calls.append(raw)
        raise ValueError(f'bad record {len(calls)}')

    source.converters[cmd.msgtype] = broken
    fake, lines = FakeTime(publish_cost=0.05), []  # late: steering messages are dropped
    try:
        stats = play(source, cfg, fake.publish, None, now=fake.now, sleep=fake.sleep,
                     warn=lines.append)
    finally:
        source.close()
    bad, steer = stats.topics['/recorded/cmd'], stats.topics['/ros_talon/current_position']
    assert bad.bad == len(calls) == 40 and bad.published == 0
    assert bad.error == 'ValueError: bad record 1', 'the first failure is kept'
    assert source.errors['/recorded/cmd'] == 'ValueError: bad record 40'
    assert steer.dropped > 0 and steer.published + steer.dropped == 40
    # one warning per message, each naming its topic: none is lost silently
    assert len(lines) == bad.bad + steer.dropped
    assert sum('/recorded/cmd' in ln and 'did not convert' in ln for ln in lines) == 40
    assert sum('/ros_talon/current_position' in ln and 'dropped' in ln for ln in lines) == \
        steer.dropped
    summary = stats.summary()
    assert '40 did not convert (/recorded/cmd 40: ValueError: bad record 1)' in summary
    assert f'dropped late (/ros_talon/current_position {steer.dropped})' in summary
    assert stats.as_dict()['topics']['/recorded/cmd']['bad'] == 40


def test_loop_plays_again_until_stopped(bags):
    cfg = ReplayConfig(bag=str(bags['ros2']), include=('/cmd',), loop=True, rate=10.0)
    source = BagSource(cfg)
    fake = FakeTime()
    try:
        stats = play(source, cfg, fake.publish, fake.clock.append, now=fake.now,
                     sleep=fake.sleep, should_stop=lambda: len(fake.published) >= 100)
    finally:
        source.close()
    assert len(fake.published) == 100 and stats.loops == 2 and not stats.done
    drops = [b for a, b in zip(fake.clock, fake.clock[1:]) if b < a]
    assert drops == [source.start] * 2, 'the clock starts again with the bag'


def test_a_read_error_part_way_still_reports_the_time_played(bags):
    # E4 (hostile audit 2026-12-25): the summary said '... s of bag in 0.0 s' after a read
    # error part-way, because the wall time was only taken when the bag was played out.
    cfg = ReplayConfig(bag=str(bags['ros1']), rate=2.0, include=('/cmd',))
    source = BagSource(cfg)
    real = source.messages

    def breaks_after_ten(skip):
        for i, item in enumerate(real(skip)):
            if i == 10:
                raise BagError('chunk 3 is corrupt or truncated')
            yield item
    source.messages = breaks_after_ten
    fake, stats = FakeTime(), None
    try:
        stats = ReplayStats(str(source.path), cfg.rate)
        with pytest.raises(BagError, match='corrupt'):
            play(source, cfg, fake.publish, None, now=fake.now, sleep=fake.sleep, stats=stats)
    finally:
        source.close()
    # 10 messages at 20 Hz played at rate 2: the 10th due 9 * 0.025 s after the first
    assert stats.published == 10 and not stats.done
    assert stats.wall_seconds == pytest.approx(9 * 0.05 / 2.0)
    assert f'in {stats.wall_seconds:.1f} s' in stats.summary()
