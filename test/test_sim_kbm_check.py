"""The KBM check's plumbing: windows, alignment of actions with states, error measures."""

import numpy as np
import pytest

from piaug_nav.core.dynamics.kbm import KBMConfig
from piaug_nav.tools.harness import kbm_check


def _straight_truth(speed, seconds=12.0, yaw_rate=0.0, dt=0.01):
    """Ground truth at the integration rate of a KBM-exact steady drive (flat, no brake)."""
    c = KBMConfig(wheelbase=2.1)
    t = np.arange(1, int(round(seconds / dt)) + 1) * dt
    yaw = yaw_rate * t
    delta = np.full_like(t, np.arctan(yaw_rate * c.wheelbase / speed))
    if yaw_rate:
        radius = speed / yaw_rate
        x, y = radius * np.sin(yaw), radius * (1 - np.cos(yaw))
    else:
        x, y = speed * t, np.zeros_like(t)
    throttle = (c.k_brake * speed + c.k_friction) / c.k_throttle
    zeros = np.zeros_like(t)
    truth = {'t': t, 'x': x, 'y': y, 'yaw': yaw, 'vx': np.full_like(t, speed), 'delta': delta,
             'pitch': zeros, 'brake': zeros, 'throttle_cmd': np.full_like(t, throttle),
             'steer_cmd': delta / c.steer_gain}
    return truth, c


@pytest.mark.parametrize('speed, yaw_rate', [(2.0, 0.0), (6.0, 0.3)])
def test_a_kbm_exact_drive_gives_zero_error_and_the_right_groups(speed, yaw_rate):
    truth, config = _straight_truth(speed, yaw_rate=yaw_rate)
    data = kbm_check.windows(truth)
    assert data['states'].shape == (len(data['speed']), 51, 5)
    assert data['actions'].shape == (len(data['speed']), 50, 2)
    assert np.allclose(data['speed'], speed) and np.allclose(data['yaw_rate'], yaw_rate)
    err = kbm_check.errors(config, data)
    assert err['position'].max() < 2e-3 and err['speed'].max() < 1e-9  # midpoint method
    assert np.all(kbm_check.level(data['speed'], kbm_check.BANDS['V'])
                  == (0 if speed <= 3 else 2))


def test_a_wrong_kbm_has_an_error_that_grows_over_the_horizon():
    truth, config = _straight_truth(4.0)
    wrong = KBMConfig(wheelbase=2.1, k_throttle=2 * config.k_throttle)
    err = kbm_check.errors(wrong, kbm_check.windows(truth))
    assert np.all(err['final_position'] > 2 * err['position']) and err['speed'].min() > 0.5


def test_braking_marks_the_windows_it_falls_in():
    truth, _ = _straight_truth(2.0)
    truth['brake'][(truth['t'] > 6.0) & (truth['t'] < 6.2)] = 0.5
    data = kbm_check.windows(truth)
    starts = np.arange(len(data['braked'])) * kbm_check.STRIDE * kbm_check.DT + kbm_check.DT
    covers = (starts < 6.2) & (starts + 5.0 > 6.0)
    assert np.array_equal(data['braked'], covers)
