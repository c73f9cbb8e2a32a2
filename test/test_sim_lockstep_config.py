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
