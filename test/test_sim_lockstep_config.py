"""sim_node's lockstep parameters (SimNodeConfig) refuse what cannot run."""

import pytest

from piaug_nav.core.sim.lockstep import SimNodeConfig

POSITIVE = ['controller_rate', 'controller_timeout', 'barrier_timeout', 'startup_timeout',
            'cmd_timeout', 'poll_period']


@pytest.mark.parametrize('name', POSITIVE)
@pytest.mark.parametrize('value', [0.0, -0.05])
def test_rates_timeouts_and_the_poll_period_must_be_positive(name, value):
    with pytest.raises(ValueError, match='must be positive'):
        SimNodeConfig(**{name: value})
    assert getattr(SimNodeConfig(**{name: 0.01}), name) == 0.01


def test_defaults_are_valid_and_a_wrong_mode_or_count_is_refused():
    assert SimNodeConfig().poll_period == 0.05 and SimNodeConfig().barrier_timeout == 3.0
    with pytest.raises(ValueError, match='absent_after >= 1'):
        SimNodeConfig(absent_after=0)
    with pytest.raises(ValueError, match='lockstep or realtime'):
        SimNodeConfig(mode='fast')


def test_a_hold_needs_a_node_to_wait_for():
    assert SimNodeConfig(hold_at=7.0, hold_for='costmap_node').hold_at == 7.0
    with pytest.raises(ValueError, match='hold_for name a node'):
        SimNodeConfig(hold_at=7.0)
    with pytest.raises(ValueError, match='hold_at must be >= 0'):
        SimNodeConfig(hold_at=-1.0, hold_for='costmap_node')


def test_an_absent_party_that_rejoins_is_awaited_again_as_for_a_first_message():
    from piaug_nav.core.sim.lockstep import Gate
    gate = Gate('local_costmap', timeout=3.0, absent_after=1)
    gate.seen(5_000_000_000)
    gate.expect(6_000_000_000, wall=0.0)
    assert not gate.released(2.9) and gate.released(3.1) and gate.absent  # one miss: absent
    gate.expect(7_000_000_000, wall=4.0)
    assert gate.released(4.0)  # absent: not waited for
    gate.rejoin()
    assert not gate.absent and gate.misses == 0 and gate.last == -1  # as before any message
    gate.expect(8_000_000_000, wall=10.0, timeout=30.0)
    assert not gate.released(35.0) and gate.released(40.1) and gate.timeouts == 2
    gate.seen(9_000_000_000)  # a party present is untouched by rejoin
    gate.rejoin()
    assert gate.last == 9_000_000_000
