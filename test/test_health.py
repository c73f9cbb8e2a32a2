"""piaug_nav.core.health (the /diagnostics bookkeeping) and piaug_nav.core.viz, by hand."""

import math

from hypothesis import given, strategies as st
import numpy as np
import pytest

from piaug_nav.core import health, viz
from piaug_nav.core.health import Health, HealthConfig


def values(snap):
    return dict(snap.values)


def test_rate_is_n_minus_one_over_the_span():
    assert health.rate([0.0, 0.1, 0.2, 0.3, 0.4]) == pytest.approx(10.0)
    assert health.rate([5.0]) == 0.0 and health.rate([]) == 0.0
    assert health.rate([1.0, 1.0]) == 0.0


@given(st.floats(0.5, 100.0), st.integers(2, 50))
def test_rate_of_a_regular_stream(hz, n):
    assert health.rate(np.arange(n) / hz) == pytest.approx(hz, rel=1e-9)


def test_required_input_never_received_then_fresh_then_stale():
    h = Health(HealthConfig(stale_after=1.0, rate_window=5.0), required=['odom'])
    snap = h.snapshot(10.0)
    assert snap.level == health.WARN and snap.message == 'waiting for odom'
    for k in range(11):  # 10 Hz from t = 10.0 to 11.0
        h.received('odom', 10.0 + 0.1 * k, ms=2.0)
    snap = h.snapshot(11.5)
    assert snap.level == health.OK and snap.message == 'OK'
    v = values(snap)
    assert v['odom count'] == '11' and float(v['odom rate Hz']) == pytest.approx(10.0)
    assert float(v['odom age s']) == pytest.approx(0.5)
    snap = h.snapshot(12.5)  # 1.5 s after the last message
    assert snap.level == health.WARN and snap.message == 'odom 1.5 s old'


def test_rate_window_forgets_old_arrivals():
    h = Health(HealthConfig(rate_window=1.0))
    for t in (0.0, 0.5, 1.0, 10.0, 10.2):
        h.received('x', t)
    assert float(values(h.snapshot(10.2))['x rate Hz']) == pytest.approx(5.0)


def test_the_rate_of_an_input_that_stopped_falls_to_zero():
    h = Health(HealthConfig(rate_window=1.0))
    for k in range(11):
        h.received('x', 0.1 * k)
    assert float(values(h.snapshot(1.0))['x rate Hz']) == pytest.approx(10.0)
    assert float(values(h.snapshot(1.05))['x rate Hz']) == pytest.approx(10.0)  # 0.1 .. 1.0
    assert float(values(h.snapshot(2.5))['x rate Hz']) == 0.0  # nothing in (1.5, 2.5]


def test_drops_and_warnings_are_counted_by_kind():
    h = Health()
    h.warned('dropped odometry: quaternion is not unit')
    h.warned('dropped odometry: NaN position')
    h.warned('skipped a cloud at 12.345: no INS within 0.25 s')
    h.warned('no FPV image within 0.2 s of the sweep at 3.0')
    v = values(h.snapshot(0.0))
    assert v['dropped: dropped odometry'] == '2'
    assert v['dropped: skipped a cloud at #'] == '1'
    assert v['warning: no FPV image within # s of the sweep at #'] == '1'
    assert v['dropped total'] == '3'


@pytest.mark.parametrize('status, reason, level', [
    ('OK', '', health.OK), ('DONE', 'last waypoint reached', health.OK),
    ('STALE_INPUT', 'waiting for odometry', health.WARN),
    ('STALE_INPUT', 'stale input: odometry 0.61 s old', health.ERROR),
    ('NO_PLAN', 'plan failed validation: collision', health.ERROR),
    ('STOPPED', 'human intervention: output paused', health.WARN),
    ('OK', 'stalled: no progress for 5 s', health.WARN),
    ('OK', 'missed goal: waypoint_index 2 (of 13) passed 2.10 m from its centre', health.WARN)])
def test_controller_levels(status, reason, level):
    assert health.controller_level(status, reason) == level


def test_report_is_the_worst_with_its_reason_and_values():
    h = Health(required=['odom'])
    h.received('odom', 0.0)
    h.report(health.ERROR, 'NO_PLAN: solve failed', **{'solve ms': 12.5})
    h.timed('on_timer', 3.0)
    h.timed('on_timer', 1.0)
    snap = h.snapshot(0.5)
    assert snap.level == health.ERROR and snap.message == 'NO_PLAN: solve failed'
    v = values(snap)
    assert v['solve ms'] == '12.500' and v['on_timer ms'] == '1.00 (max 3.00, 2 runs)'
    h.report(health.OK, 'OK')
    assert h.snapshot(0.5).level == health.OK


def test_bad_config_is_refused():
    with pytest.raises(ValueError):
        HealthConfig(period=0.0)


def test_cost_colours_green_to_red_grey_for_non_finite():
    c = viz.cost_colours([1.0, 3.0, 2.0, math.inf])
    np.testing.assert_allclose(c[:, :3], [[0, 1, 0], [1, 0, 0], [0.5, 0.5, 0], [0.5, 0.5, 0.5]])
    assert (viz.cost_colours([4.0, 4.0])[:, :3] == [0, 1, 0]).all()


def test_circle_is_closed_and_at_the_radius():
    xy = viz.circle((2.0, -1.0), 3.0, 8)
    assert xy.shape == (9, 2) and np.allclose(xy[0], xy[-1]) and np.allclose(xy[0], [5, -1])
    assert np.allclose(np.hypot(xy[:, 0] - 2.0, xy[:, 1] + 1.0), 3.0)


def test_height_cells_map_the_range_and_mark_unobserved():
    layer = np.array([[-2.0, 0.0], [2.0, 5.0], [np.nan, 1.0]], np.float32)
    valid = np.array([[1, 1], [1, 1], [1, 0]], np.uint8)
    cells = viz.height_cells(layer, valid, (-2.0, 2.0))
    assert cells.dtype == np.int8
    assert cells.tolist() == [[0, 50], [100, 100], [-1, -1]]


def test_a_verdict_without_a_next_report_turns_warn():
    h = Health(HealthConfig(stale_after=1.0))
    h.report(health.OK, 'OK', until=11.0)
    assert h.snapshot(10.5).level == health.OK
    snap = h.snapshot(11.5)
    assert snap.level == health.WARN and snap.message == 'no new report for 0.5 s after: OK'
    h.report(health.ERROR, 'NO_PLAN: x', until=12.0)
    assert h.snapshot(13.0).level == health.ERROR
