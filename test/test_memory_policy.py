"""core.memory: which readers a node re-creates to give memory back, and what a jump is."""

from piaug_nav.core.memory import LargeMessagePolicy, ResidentRise, RSS_JUMP, TRIM_BYTES

MB = 1 << 20


def test_a_one_off_large_message_is_given_back_once_the_stream_is_small_again():
    policy = LargeMessagePolicy(resident=100 * MB)
    policy.delivered(0, 2 * MB)
    policy.delivered(0, 60 * MB)
    # the period in which it arrived: the buffer may still be in use by the stream
    assert policy.period(resident=160 * MB, readers=2) == {}
    policy.delivered(0, 2 * MB)
    why = policy.period(resident=160 * MB, readers=2)
    assert list(why) == [0] and why[0].startswith('a 63 MB message, 2.1 MB ones since')
    policy.recreated(resident=100 * MB)
    policy.delivered(0, 2 * MB)
    assert policy.period(resident=100 * MB, readers=2) == {}  # once only


def test_a_large_message_then_silence_is_given_back():
    policy = LargeMessagePolicy(resident=0)
    policy.delivered(1, TRIM_BYTES)
    assert policy.period(resident=0, readers=2) == {}
    assert policy.period(resident=0, readers=2) == {1: 'a 8 MB message, none since'}


def test_a_stream_of_large_messages_keeps_its_reader():
    """A 12 MB cloud at 10 Hz (a 128-beam lidar): re-creating would only lose messages."""
    policy = LargeMessagePolicy(resident=0)
    for second in range(5):
        for _ in range(10):
            policy.delivered(0, 12 * MB + second)  # sizes vary a little
        assert policy.period(resident=0, readers=1) == {}
    # a spike three times the stream's size is given back; the stream's own size is not
    policy.delivered(0, 36 * MB)
    policy.delivered(0, 12 * MB)
    assert policy.period(resident=0, readers=1) == {}
    policy.delivered(0, 12 * MB)
    assert list(policy.period(resident=0, readers=1)) == [0]
    policy.delivered(0, 12 * MB)
    assert policy.period(resident=0, readers=1) == {}


def test_messages_under_the_threshold_are_never_given_back():
    policy = LargeMessagePolicy(resident=0)
    policy.delivered(0, TRIM_BYTES - 1)
    assert policy.period(resident=0, readers=1) == {}
    assert policy.period(resident=0, readers=1) == {}


def test_a_resident_jump_with_nothing_large_delivered_re_creates_every_reader():
    policy = LargeMessagePolicy(resident=50 * MB)
    policy.delivered(0, 1 * MB)
    assert policy.period(resident=50 * MB, readers=3) == {}  # its first message: started
    policy.delivered(0, 1 * MB)
    why = policy.period(resident=50 * MB + RSS_JUMP, readers=3)
    assert sorted(why) == [0, 1, 2] and 'one too large to arrive whole' in why[2]
    # just under the jump: nothing
    assert policy.period(resident=50 * MB + 2 * RSS_JUMP - 1, readers=3) == {}


def test_a_resident_jump_explained_by_a_large_delivery_is_not_a_lost_message():
    policy = LargeMessagePolicy(resident=0)
    policy.delivered(0, 40 * MB)
    assert policy.period(resident=2 * RSS_JUMP, readers=3) == {}


def test_the_jump_is_measured_from_the_memory_after_the_re_creation():
    policy = LargeMessagePolicy(resident=0)
    policy.delivered(0, 60 * MB)
    policy.period(resident=60 * MB, readers=1)
    assert list(policy.period(resident=60 * MB, readers=1)) == [0]
    policy.recreated(resident=1 * MB)
    # 60 MB -> 1 MB -> 1 MB + RSS_JUMP: a jump of RSS_JUMP from the trimmed base
    assert list(policy.period(resident=1 * MB + RSS_JUMP, readers=1)) == [0]


def test_without_the_resident_watch_a_jump_re_creates_nothing():
    """mppi_node: its solve's own first allocations jump; only delivered messages count."""
    policy = LargeMessagePolicy(resident=0, rss_jump=None)
    assert policy.period(resident=10 * RSS_JUMP, readers=3) == {}
    policy.delivered(2, 20 * MB)
    policy.period(resident=10 * RSS_JUMP, readers=3)
    assert list(policy.period(resident=20 * RSS_JUMP, readers=3)) == [2]


def test_a_rise_is_measured_within_the_window_not_between_two_late_ticks():
    """A busy executor held the tick off: slow growth over seconds is no jump; a fast one is."""
    rise = ResidentRise(window=1.0)
    for k in range(21):  # 5 s of 20 MB/s, sampled every 0.25 s: 100 MB in all
        rise.sample(0.25 * k, 100 * MB + k * 5 * MB)
    assert rise.take() == 20 * MB  # the most within 1 s
    policy = LargeMessagePolicy(100 * MB)
    assert policy.period(resident=200 * MB, readers=2, rise=20 * MB) == {}  # was a jump
    rise.sample(5.25, 200 * MB)
    rise.sample(5.5, 200 * MB + RSS_JUMP)  # a message's buffer reserved at once
    rise.sample(5.75, 200 * MB + RSS_JUMP)
    jump = rise.take()
    assert jump == RSS_JUMP and rise.take() == 0  # taken once
    assert policy.period(resident=200 * MB + RSS_JUMP, readers=2, rise=jump) == dict.fromkeys(
        range(2), '34 MB resident gained in 1 s, no message that large delivered: one too '
        'large to arrive whole?')


def test_a_gap_between_samples_is_measured_across_it():
    rise = ResidentRise(window=1.0)
    rise.sample(0.0, 10 * MB)
    rise.sample(3.0, 50 * MB)  # the sampler itself held off for 3 s
    assert rise.take() == 40 * MB
    rise.sample(3.25, 45 * MB)  # a fall is no rise
    assert rise.take() == 0


def test_a_jump_in_the_period_of_a_readers_first_message_is_the_nodes_own_start():
    """map_node's first sweep allocates +50 MB at once: no reader holds that."""
    policy = LargeMessagePolicy(50 * MB)
    policy.delivered(0, 1 * MB)  # the first sweep
    assert policy.period(resident=50 * MB, readers=2, rise=2 * RSS_JUMP) == {}
    policy.delivered(0, 1 * MB)  # later sweeps: a jump with nothing large delivered counts
    assert list(policy.period(resident=50 * MB, readers=2, rise=RSS_JUMP)) == [0, 1]
    policy.delivered(1, 1 * MB)  # the other reader's first message
    assert policy.period(resident=50 * MB, readers=2, rise=RSS_JUMP) == {}
