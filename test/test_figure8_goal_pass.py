"""tools/figure8_goal_pass.py on hand-made runs: closest approaches, odometry error, ratios."""

from helpers.scripts import load_tool
import numpy as np
import pytest

gp = load_tool('figure8_goal_pass')

T0 = 100.0  # s, the first ground-truth stamp


def _straight_run():
    """5 m/s along +x on y = 0 from x = 0 at T0; odometry 0.05 m to the left of the truth."""
    t = T0 + np.arange(0.0, 10.0, 0.05)
    x = 5.0 * (t - T0)
    truth = np.stack([t, x, np.zeros_like(t), np.zeros_like(t), np.full_like(t, 5.0)], 1)
    odom = truth.copy()
    odom[:, 2] = 0.05
    plans = []
    for s in (T0 + 3.0, T0 + 3.5, T0 + 6.0):  # 50 poses 0.1 s apart, each 0.5 m to the left
        k = np.arange(50)
        xy = np.stack([5.0 * (s - T0) + 0.5 * k, np.full(50, 0.5), np.zeros(50)], 1)
        plans.append((s, xy))
    cmd = np.array([[T0 + 3.0, 0.4, -0.2], [T0 + 3.5, 0.3, 0.1], [T0 + 6.0, 0.2, 0.0]])
    return {'plans': plans, 'cmd': cmd, 'odom': odom, 'truth': truth}


def test_goal_pass_gives_the_closest_approaches_by_hand():
    goal = np.array([20.0, 1.0])  # passed at t = 4 s, 1 m from the true path
    out = gp.goal_pass(_straight_run(), goal, (2.5, 4.0))
    # plan at 3.0 s starts at x = 15: x = 20 at k = 10 (1.0 s ahead), 0.5 m from the goal;
    # plan at 3.5 s starts at x = 17.5: k = 5; the plan at 6.0 s is outside the window
    assert out['plans'] == [
        {'t': 3.0, 'closest_m': 0.5, 'at_s': 1.0, 'throttle': 0.4, 'steer': -0.2},
        {'t': 3.5, 'closest_m': 0.5, 'at_s': 0.5, 'throttle': 0.3, 'steer': 0.1}]
    assert out['truth_closest_m'] == pytest.approx(1.0)
    assert out['odom_closest_m'] == pytest.approx(0.95)
    assert out['truth_speed_there'] == out['odom_speed_there'] == 5.0
    assert out['odom_error_m'] == {'median': 0.05, 'max': 0.05}


def test_heading_ratios_compare_plans_with_the_turn_driven():
    """A vehicle turning at 0.5 rad/s, plans that turn at 0.4: ratio 0.8 in the bin driven."""
    t = T0 + np.arange(0.0, 10.0, 0.05)
    yaw = 0.5 * (t - T0)
    truth = np.stack([t, np.zeros_like(t), np.zeros_like(t), np.angle(np.exp(1j * yaw)),
                      np.full_like(t, 5.0)], 1)
    plans = []
    for s in T0 + np.arange(1.0, 5.0, 0.5):
        k = np.arange(50)
        plans.append((s, np.stack([np.zeros(50), np.zeros(50),
                                   np.angle(np.exp(1j * (0.5 * (s - T0) + 0.04 * k)))], 1)))
    cmd = np.stack([t, np.full_like(t, 0.3), np.full_like(t, 0.5)], 1)
    rows = gp.heading_ratios({'plans': plans, 'cmd': cmd, 'truth': truth}, 1.0)
    assert rows == [{'speed': (4, 5.5), 'abs_steer': (0.3, 0.6), 'n': 8, 'ratio': 0.8}]


def test_heading_ratios_leave_out_straight_driving():
    run = _straight_run()
    assert gp.heading_ratios(run, 1.0) == []
