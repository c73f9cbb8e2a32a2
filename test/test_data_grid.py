"""Alignment of streams to the dt grid: hold, the lab converter's rule, interpolation."""

import numpy as np

from piaug_nav.core.data import grid

MS = 1_000_000  # ns


def test_grid_starts_when_every_stream_exists_on_a_multiple_of_dt():
    times = grid.grid_times([5 * MS, 37 * MS, 0], [2985 * MS, 2937 * MS, 3000 * MS], 100 * MS)
    np.testing.assert_array_equal(times, np.arange(1, 30) * 100 * MS)
    assert len(grid.grid_times([500 * MS], [400 * MS], 100 * MS)) == 0


def test_hold_takes_the_latest_message_at_or_before_and_ages_out():
    stamps = np.array([0, 100, 150]) * MS
    values = np.array([[1.0], [2.0], [3.0]])
    out, valid = grid.align(stamps, values, np.array([-10, 0, 120, 150, 400]) * MS, 'hold',
                            200 * MS)
    np.testing.assert_array_equal(out[1:, 0], [1.0, 2.0, 3.0, 3.0])
    np.testing.assert_array_equal(valid, [False, True, True, True, False])


def test_lab_rule_is_the_first_message_after_the_previous_slot_forward_filled():
    # converter.py: slot = first grid time >= stamp, the first message of a slot wins,
    # empty slots take the last filled one
    stamps = np.array([50, 60, 250]) * MS
    values = np.array([[1.0], [2.0], [3.0]])
    out, valid = grid.align(stamps, values, np.array([0, 100, 200, 300]) * MS, 'lab', 1000 * MS)
    np.testing.assert_array_equal(valid, [False, True, True, True])
    np.testing.assert_array_equal(out[1:, 0], [1.0, 1.0, 3.0])
    _, fresh = grid.align(stamps, values, np.array([0, 100, 200, 300]) * MS, 'lab', 100 * MS)
    np.testing.assert_array_equal(fresh, [False, True, False, True])  # slot 2 held 150 ms


def test_interpolation_is_linear_and_refuses_wide_gaps():
    stamps = np.array([0, 100, 400]) * MS
    values = np.array([[0.0, 10.0], [1.0, 20.0], [4.0, 50.0]])
    out, valid = grid.align(stamps, values, np.array([25, 100, 250, 400, 450]) * MS,
                            'interpolate', 200 * MS)
    np.testing.assert_allclose(out[:2], [[0.25, 12.5], [1.0, 20.0]])
    np.testing.assert_array_equal(valid, [True, True, False, True, False])


def test_quaternions_interpolate_on_the_short_way_and_stay_unit():
    half = np.pi / 8  # yaw 0 and yaw pi/4, the second stored with the opposite sign
    q = np.array([[0, 0, 0, 1.0], [0, 0, -np.sin(half), -np.cos(half)]])
    out, valid = grid.align(np.array([0, 100]) * MS, q, np.array([50]) * MS, 'interpolate',
                            200 * MS, quaternions=slice(0, 4))
    assert valid.all()
    np.testing.assert_allclose(np.linalg.norm(out[0]), 1.0)
    np.testing.assert_allclose(2 * np.arctan2(out[0, 2], out[0, 3]), np.pi / 8, atol=1e-12)


def test_sort_stream_orders_and_drops_duplicate_stamps():
    stamps, values = grid.sort_stream(np.array([3, 1, 1, 2]), np.array([30, 10, 11, 20]))
    np.testing.assert_array_equal(stamps, [1, 2, 3])
    np.testing.assert_array_equal(values, [10, 20, 30])


def test_moving_average_is_the_lab_5_tap_filter_with_padded_edges():
    x = np.array([[0.0], [1.0], [2.0], [3.0], [10.0]])
    np.testing.assert_allclose(grid.moving_average(x, 2)[:, 0],
                               [0.6, 1.2, 3.2, 5.2, 7.0])
    assert grid.moving_average(x, 0) is x
