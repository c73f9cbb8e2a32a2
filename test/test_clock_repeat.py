"""core.control.clock_repeat: what mppi_node does with a lockstep clock that repeats its time.

Times in ns on the simulated clock, wall times in s; period 0.1 s (ticks every 100_000_000 ns).
"""

from piaug_nav.core.control.clock_repeat import ClockRepeats, CROSSED_S, Repeat

TICK = 100_000_000  # ns: one period of 0.1 s


def seen(t_ns: int, wall: float) -> ClockRepeats:
    """Return a watcher that has seen ``t_ns`` first at ``wall``."""
    repeats = ClockRepeats(period_s=0.1)
    assert repeats.on_clock(t_ns, wall, None, 0.0, busy=False) is Repeat.NOTHING
    return repeats


def test_a_new_time_needs_nothing_and_is_remembered():
    repeats = seen(5 * TICK, 10.0)
    assert (repeats.last_ns, repeats.since) == (5 * TICK, 10.0)
    assert repeats.on_clock(6 * TICK, 10.3, 5 * TICK, 10.01, busy=False) is Repeat.NOTHING
    assert (repeats.last_ns, repeats.since) == (6 * TICK, 10.3)


def test_a_repeat_after_the_answer_was_sent_sends_it_again():
    repeats = seen(5 * TICK, 10.0)
    # answered at 10.05; the simulator repeats at 10.2 (republish_clock 0.2 s): it was lost
    assert repeats.on_clock(5 * TICK, 10.2, 5 * TICK, 10.05, busy=False) is Repeat.RESEND


def test_a_repeat_that_crossed_the_answer_in_flight_is_not_answered_twice():
    repeats = seen(5 * TICK, 10.0)
    answered = 10.18  # a slow solve: the answer went 20 ms before the repeat came
    assert repeats.on_clock(5 * TICK, answered + 0.02, 5 * TICK, answered,
                            busy=False) is Repeat.NOTHING
    # the bound itself: at CROSSED_S after the answer it counts as lost again
    assert repeats.on_clock(5 * TICK, answered + CROSSED_S, 5 * TICK, answered,
                            busy=False) is Repeat.RESEND


def test_an_unanswered_tick_is_decided_after_one_and_a_half_periods():
    repeats = seen(5 * TICK, 10.0)
    # the last answer was the tick before; the timer has not fired for this one
    assert repeats.on_clock(5 * TICK, 10.14, 4 * TICK, 9.9, busy=False) is Repeat.NOTHING
    assert repeats.on_clock(5 * TICK, 10.16, 4 * TICK, 9.9, busy=False) is Repeat.DECIDE
    # nothing answered yet at all (the first tick)
    first = seen(0, 3.0)
    assert first.on_clock(0, 3.2, None, 0.0, busy=False) is Repeat.DECIDE


def test_a_duplicate_right_after_the_first_is_no_repeat_of_waiting():
    """A bag may hold the same clock twice: that is not the simulator waiting."""
    repeats = seen(5 * TICK, 10.0)
    assert repeats.on_clock(5 * TICK, 10.001, 4 * TICK, 9.9, busy=False) is Repeat.NOTHING
    assert repeats.since == 10.0  # the first sighting counts, not the duplicate


def test_a_time_between_ticks_is_never_decided():
    repeats = seen(5 * TICK + 50_000_000, 10.0)
    assert repeats.on_clock(5 * TICK + 50_000_000, 11.0, 5 * TICK, 9.9,
                            busy=False) is Repeat.NOTHING


def test_nothing_while_a_solve_runs_or_the_node_closes():
    repeats = seen(5 * TICK, 10.0)
    for answered in (5 * TICK, 4 * TICK):  # answered (resend) or not (decide) but busy
        assert repeats.on_clock(5 * TICK, 11.0, answered, 10.05, busy=True) is Repeat.NOTHING


def test_an_answer_of_a_later_time_is_not_resent_for_an_earlier_one():
    """The clock went back (a bag looped, the simulator reset): answer nothing old again."""
    repeats = seen(5 * TICK, 10.0)
    assert repeats.on_clock(5 * TICK, 11.0, 9 * TICK, 10.5, busy=False) is Repeat.NOTHING
