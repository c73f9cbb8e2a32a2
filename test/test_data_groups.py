"""Table I groups on hand-made sequences, boundary values included."""

import math

import numpy as np

from piaug_nav.core.data.groups import BOUNDS, level, window_groups, window_stats


def test_levels_include_their_upper_bound_and_name_values_beyond():
    v = np.array([0.0, 3.0, 3.0001, 5.0, 5.0001, 7.0, 7.0001])
    np.testing.assert_array_equal(level(v, BOUNDS['V']), [0, 0, 1, 1, 2, 2, 3])
    p = np.array([0.05, 0.0501, 0.12, 0.1201, 1.57, 1.6])
    np.testing.assert_array_equal(level(p, BOUNDS['Theta']), [0, 1, 1, 2, 2, 3])
    np.testing.assert_array_equal(level(-p, BOUNDS['Psi']), [0, 1, 1, 2, 2, 3])  # magnitude


def _window(speed, pitch, yaw_rate, t=20, dt=0.1):
    """(T + 1, 16) states: constant body speed, pitch (nose up > 0) and yaw rate."""
    s = np.zeros((t + 1, 16))
    yaw = yaw_rate * dt * np.arange(t + 1)
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), math.cos(-pitch), math.sin(-pitch)
    s[:, 3], s[:, 4], s[:, 5], s[:, 6] = cy * cp, -sy, sy * cp, cy  # R = Rz(yaw) Ry(-pitch)
    s[:, 7], s[:, 8] = -sp, 0.0
    s[:, 9] = speed
    return s


def test_window_stats_are_means_over_the_ground_truth_and_give_table_i_groups():
    cases = [(3.0, 0.05, 0.05), (3.01, 0.0501, 0.0501), (5.0, 0.12, 0.12),
             (-6.5, -0.3, -0.5), (7.5, 0.0, 0.0)]
    windows = np.stack([_window(*c) for c in cases])
    windows[0, 0, 9] = 100.0  # X_k is not ground truth: it does not count
    stats = window_stats(windows, 0.1)
    np.testing.assert_allclose(stats['speed'], [3.0, 3.01, 5.0, 6.5, 7.5])
    np.testing.assert_allclose(stats['pitch'], [0.05, 0.0501, 0.12, 0.3, 0.0], atol=1e-12)
    np.testing.assert_allclose(stats['yaw_rate'], [0.05, 0.0501, 0.12, 0.5, 0.0], atol=1e-9)
    groups = window_groups({k: np.round(v, 9) for k, v in stats.items()})
    np.testing.assert_array_equal(groups['V'], [0, 1, 1, 2, 3])
    np.testing.assert_array_equal(groups['Theta'], [0, 1, 1, 2, 0])
    np.testing.assert_array_equal(groups['Psi'], [0, 1, 1, 2, 0])


def test_yaw_rate_is_wrapped_across_pi():
    w = _window(1.0, 0.0, 1.0, t=40)  # yaw passes pi after 3.2 s
    assert abs(window_stats(w[None], 0.1)['yaw_rate'][0] - 1.0) < 1e-9
