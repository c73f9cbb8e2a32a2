"""Fuzz mppi_node (KBM) with hypothesis-drawn hostile messages on every topic it subscribes.

PIAug's image and local maps topics: test_fuzz_mppi_piaug.py.
A real node process and a real client per module; hypothesis draws batches of invalid
messages (seeded: ``derandomize``), and ``MppiEnv.starve`` checks that the node survives,
that every /cmd is finite and in range, that throttle is 0 after the topic's stale timeout
plus one period (by the node's stamps) and that status is OK again once valid input resumes.
"""

import time

from fuzz_env import MppiEnv
from helpers import hostile
from hypothesis import given, HealthCheck, settings, strategies as st
import pytest
from std_msgs.msg import Bool, Float32


def fuzz(examples: int):
    """Hypothesis settings: few, seeded examples, each a real round trip to the node."""
    return settings(max_examples=examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))


@pytest.fixture(scope='module')
def kbm(tmp_path_factory):
    env = MppiEnv(tmp_path_factory.mktemp('fuzz_kbm'))
    yield env
    code = env.close()
    assert code == 0, env.node.output()[-2000:]
    assert 'Traceback' not in env.node.output()


def batch(strategy):
    return st.lists(strategy, min_size=1, max_size=4)


@fuzz(6)
@given(data=st.data())
def test_hostile_odometry_stops_the_vehicle(kbm, data):
    now = time.time()
    messages = data.draw(batch(hostile.hostile_odometry(now, 0.5)))
    kbm.starve('odometry', messages, now)


@fuzz(6)
@given(data=st.data())
def test_hostile_costmap_stops_the_vehicle(kbm, data):
    now = time.time()
    kbm.starve('costmap', data.draw(batch(hostile.hostile_costmap(now, 1.0))), now)


@fuzz(3)
@given(messages=batch(hostile.hostile_steering()))
def test_hostile_steering_stops_the_vehicle(kbm, messages):
    kbm.starve('steering', messages, -1.0)


@fuzz(3)
@given(paths=batch(hostile.hostile_path()))
def test_hostile_waypoints_keep_the_mission(kbm, paths):
    kbm.wait_ok()
    index = kbm.statuses[-1].waypoint_index
    start = len(kbm.cmds)
    for path in paths:
        kbm.waypoints.publish(path)
        kbm.client.spin_for(0.1)
    kbm.waypoints.publish(hostile.msgs.numpy_to_path(
        hostile.np.array([[300.0, 0.0], [600.0, 0.0]]),
        header=hostile.msgs.make_header(0, 'odom')))  # the valid mission, latched again
    kbm.wait_ok()
    assert kbm.statuses[-1].waypoint_index == index and kbm.node.alive()
    kbm.check_commands(start)


@fuzz(2)
@given(flags=st.lists(st.booleans(), min_size=1, max_size=6))
def test_intervention_toggles_survive(kbm, flags):
    kbm.wait_ok()
    start = len(kbm.cmds)
    for flag in flags + [False]:
        kbm.pubs['intervention'].publish(Bool(data=flag))
        kbm.client.spin_for(0.05)
    kbm.wait_ok()
    kbm.check_commands(start)


# ---------------------------------------------------------------- the issue's cases
def _odometry_cases():
    now = time.time()
    return {'quaternion norm 1.4': hostile.odometry(now, quaternion=(0, 0, 0, 1.4)),
            'position 1e30': hostile.odometry(now, position=(1e30, 0, 0)),
            'speed 1e6 m/s': hostile.odometry(now, linear=(1e6, 0, 0)),
            'stamped 1970': hostile.odometry(1.0)}, now


def _costmap_cases():
    now = time.time()
    return {'negative resolution': hostile.costmap(now, resolution=-0.5),
            'infinite resolution': hostile.costmap(now, resolution=float('inf')),
            'resolution 1e-4': hostile.costmap(now, resolution=1e-4),
            'non-finite origin': hostile.costmap(now, origin=(float('nan'), 0, 0)),
            'NaN orientation': hostile.costmap(now, quaternion=(0, 0, 0, float('nan'))),
            'zero orientation': hostile.costmap(now, quaternion=(0, 0, 0, 0)),
            'another frame': hostile.costmap(now, frame='map'),
            'stamped 1970': hostile.costmap(1.0)}, now


@pytest.mark.parametrize('case', sorted(_odometry_cases()[0]))
def test_issue_odometry_cases_stop_the_vehicle(kbm, case):
    cases, now = _odometry_cases()
    kbm.starve('odometry', [cases[case]], now)


@pytest.mark.parametrize('case', sorted(_costmap_cases()[0]))
def test_issue_costmap_cases_stop_the_vehicle(kbm, case):
    cases, now = _costmap_cases()
    kbm.starve('costmap', [cases[case]], now)


def test_issue_steering_1e30_stops_the_vehicle(kbm):
    kbm.starve('steering', [Float32(data=1e30)], -1.0)


def test_a_slightly_denormalised_quaternion_is_normalised_and_used(kbm):
    kbm.wait_ok()
    kbm.feeding.discard('odometry')
    try:
        start = len(kbm.statuses)
        now = time.time()
        kbm.send_until('odometry', [hostile.odometry(now, quaternion=(0, 0, 0, 1.02))], now,
                       lambda: len(kbm.statuses) > start + 15 or not kbm.node.alive())
        assert kbm.ok(), kbm.tail()  # 2 % off: normalised, not rejected
    finally:
        kbm.feeding.add('odometry')
