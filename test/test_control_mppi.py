"""MPPI core: weights, bounds, determinism, critics, validation, safety on NaN."""

import time

from helpers.toy_model import state_at, ToyModel
import numpy as np
import pytest
import torch

from piaug_nav.core.control import config as cc, critics, mppi as mppi_mod
from piaug_nav.core.control.mission import Mission
from piaug_nav.core.control.mppi import importance_weights, MPPI, Observation, Validation
from piaug_nav.core.waypoints import Waypoints

EMPTY = (torch.zeros(3, 8, 8), torch.zeros(7, 8, 8))


def make(**overrides) -> MPPI:
    cfg = cc.MPPIConfig(**{'num_samples': 256, 'horizon': 20, **overrides})
    return MPPI(ToyModel(), cfg, cc.CostConfig())


def scene(*points, radius=2.0, costmap=None) -> critics.Scene:
    wps = torch.tensor(points, dtype=torch.float32)
    return critics.Scene(wps, torch.full((len(points),), radius), costmap)


def test_weights_sum_to_one_and_concentrate_on_a_far_cheaper_sample():
    costs = torch.full((1000,), 50.0)
    costs[123] = 1.0
    w = importance_weights(costs, temperature=1.0)
    assert float(w.sum()) == pytest.approx(1.0, abs=1e-6)
    assert float(w[123]) > 0.999
    huge = importance_weights(torch.tensor([1e30, 1e30 + 1e24]), 1.0)  # no overflow
    assert torch.isfinite(huge).all() and float(huge.sum()) == pytest.approx(1.0)


def test_sampled_actions_stay_within_bounds_and_rate_limits():
    mppi = make(noise_sigma=(3.0, 3.0))
    actions, _ = mppi._sample()
    assert actions[..., 0].min() >= 0 and actions[..., 0].max() <= 1
    assert actions[..., 1].min() >= -1 and actions[..., 1].max() <= 1
    du = torch.diff(torch.cat([torch.zeros(actions.shape[0], 1, 2), actions], 1), dim=1).abs()
    assert (du <= torch.tensor(mppi.cfg.max_rate) + 1e-6).all()


def test_same_seed_same_command():
    obs = Observation(state_at(0, 0, 0), *EMPTY)
    a = make(seed=3).command(obs, scene([10.0, 5.0])).action
    b = make(seed=3).command(obs, scene([10.0, 5.0])).action
    c = make(seed=4).command(obs, scene([10.0, 5.0])).action
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_turns_towards_a_waypoint_on_the_left():
    mppi = make(iterations=3)
    obs = Observation(state_at(0, 0, 0), *EMPTY)
    for _ in range(3):
        plan = mppi.command(obs, scene([5.0, 8.0]))
    assert plan.validation is Validation.OK
    assert plan.samples is None and plan.sample_costs is None  # none kept unless asked
    assert plan.states[-1, 1] > 3.0  # the plan ends well to the left
    assert float(plan.actions[:5, 1].mean()) < 0  # steer < 0 turns left (steer_gain < 0)


def test_validation_verdicts_are_four_distinct_members():
    # the controller stops on any verdict but OK; members with equal values would be aliases
    # (a failed check read as another verdict, or as OK)
    assert [v.name for v in Validation] == ['OK', 'NON_FINITE', 'OUT_OF_BOUNDS', 'LETHAL']


def test_nan_model_gives_a_non_finite_verdict():
    mppi = MPPI(ToyModel(nan=True), cc.MPPIConfig(num_samples=64, horizon=10), cc.CostConfig())
    plan = mppi.command(Observation(state_at(0, 0, 0), *EMPTY), scene([10.0, 0.0]))
    assert plan.validation is Validation.NON_FINITE
    assert plan.effective_sample_size == 0.0


def test_waypoint_cost_rewards_progress_through_several_waypoints():
    s = scene([5.0, 0.0], [10.0, 0.0], [15.0, 0.0], radius=1.0)
    t = torch.linspace(0.1, 1.0, 10)
    states = torch.zeros(3, 10, 16)
    states[..., 3] = states[..., 6] = 1.0
    states[0, :, 0] = 4.0 * t  # stops short of the first waypoint (at x = 4)
    states[1, :, 0] = 12.0 * t  # passes the first two, ends at x = 12
    states[2, :, 0] = 12.0 * t
    states[2, :, 1] = 3.0  # same x but 3 m off the line: never inside a goal circle
    cost = critics.waypoint_cost(critics.Rollout(states, torch.zeros(3, 10, 2), torch.zeros(2)),
                                 s, cc.WaypointCost(running_weight=0.0))
    assert float(cost[0]) == pytest.approx(1.0 + 10.0)  # 1 m to wp 0, then 10 m of path
    assert float(cost[1]) == pytest.approx(3.0)  # pursuing wp 2 at x = 15
    assert float(cost[1]) < float(cost[0]) and float(cost[1]) < float(cost[2])


def test_costmap_lethal_is_a_constraint_and_fails_validation():
    cells = torch.zeros(40, 40)
    cells[18:22, 30:34] = 100.0  # a lethal block at x in [2.5, 3.5), y in [-0.5, 0.5)
    grid = critics.CostGrid(cells, torch.tensor([-5.0, -5.0]), 0.25)
    straight = torch.zeros(1, 20, 16)
    straight[..., 3] = straight[..., 6] = 1.0
    straight[0, :, 0] = torch.linspace(0.0, 4.0, 20)
    cfg = cc.CostmapCost()
    cost = critics.costmap_cost(critics.Rollout(straight, torch.zeros(1, 20, 2), torch.zeros(2)),
                                critics.Scene(torch.zeros(1, 2), torch.ones(1), grid), cfg)
    assert float(cost[0]) >= cfg.lethal_penalty
    mppi = make()
    verdict = mppi.validate(straight[0], torch.zeros(20, 2),
                            critics.Scene(torch.zeros(1, 2), torch.ones(1), grid))
    assert verdict is Validation.LETHAL


def test_footprint_cells_outside_the_grid_are_unknown():
    grid = critics.CostGrid(torch.full((4, 4), 50.0), torch.tensor([0.0, 0.0]), 1.0)
    states = torch.zeros(1, 1, 16)
    states[..., 3] = states[..., 6] = 1.0
    states[0, 0, 0] = 100.0
    cells = critics.footprint_cells(states, grid, cc.CostmapCost())
    assert (cells == -1).all()


def test_unknown_critic_name_is_rejected():
    with pytest.raises(ValueError, match='^unknown critic'):
        MPPI(ToyModel(), cc.MPPIConfig(), cc.CostConfig(critics=('waypoints', 'fly')))


@pytest.mark.parametrize('limits', [{'throttle_limits': (0.0, 5.0)},
                                    {'throttle_limits': (-0.5, 1.0)},
                                    {'throttle_limits': (0.6, 0.4)},
                                    {'steer_limits': (-2.0, 1.0)},
                                    {'steer_limits': (float('nan'), 1.0)}])
def test_action_limits_outside_what_cmd_carries_are_rejected(limits):
    """The node clamps /cmd to [0, 1] / [-1, 1]: a plan beyond it would not be what is sent."""
    with pytest.raises(ValueError, match='throttle_limits must be low < high'):
        cc.MPPIConfig(**limits)
    assert cc.MPPIConfig(throttle_limits=(0.0, 0.6), steer_limits=(-0.5, 0.5))  # inside


def test_mission_switches_inside_the_goal_radius():
    wps = Waypoints(np.array([[0.0, 0, 0], [10, 0, 0], [20, 0, 0]]), np.zeros(3), np.full(3, 4.0))
    mission = Mission(wps)
    assert mission.update(np.array([0.5, 0.0])) == 1
    assert mission.distance(np.array([0.5, 0.0])) == pytest.approx(9.5)
    assert mission.update(np.array([14.5, 0.0])) == 1
    assert mission.update(np.array([12.0, 0.0])) == 2
    positions, radius = mission.upcoming(4)
    assert positions.shape == (1, 2) and radius[0] == 4.0
    mission.update(np.array([20.0, 0.0]))
    assert mission.done and mission.upcoming(3)[0].shape == (1, 2)
    assert Mission(wps, goal_radius=1.0).radius.tolist() == [1.0] * 3


def test_warm_start_shifts_the_plan_by_one_step():
    mppi = make()
    plan = mppi.command(Observation(state_at(0, 0, 0), *EMPTY), scene([10.0, 3.0]))
    assert torch.equal(mppi.nominal[:-1], plan.actions[1:])
    assert torch.equal(mppi.nominal[-1], plan.actions[-1])
    assert torch.equal(mppi.prev_action, plan.action)


def test_ar1_filter_equals_the_recursion():
    from piaug_nav.core.control.mppi import ar1_filter
    a, n = 0.7, torch.randn(5, 12, 2, generator=torch.Generator().manual_seed(0))
    x = n.clone()
    for i in range(1, 12):
        x[:, i] = a * x[:, i - 1] + (1 - a * a) ** 0.5 * n[:, i]
    torch.testing.assert_close(torch.matmul(ar1_filter(12, a), n), x)


def test_vectorised_progress_equals_the_step_by_step_walk():
    g = torch.Generator().manual_seed(0)
    dist = torch.rand(300, 25, 4, generator=g) * 4.0
    radius = torch.tensor([1.0, 0.5, 1.5, 0.8])
    rows = torch.arange(300)
    pursued, running = torch.zeros(300, dtype=torch.long), torch.zeros(300)
    for t in range(25):  # the reference: one step at a time
        j = pursued.clamp(max=3)
        d = dist[rows, t, j]
        active = pursued < 4
        running += torch.where(active, d, torch.zeros_like(d))
        pursued += ((d < radius[j]) & active).long()
    by_waypoint = dist.permute(2, 1, 0)  # (M, T, K)
    got_pursued, got_running, _ = critics._progress(lambda m: by_waypoint[m], 4, radius)
    assert torch.equal(got_pursued, pursued) and set(pursued.tolist()) >= {1, 2, 3, 4}
    torch.testing.assert_close(got_running, running)


def test_footprint_filter_equals_max_pool_and_the_cache_follows_the_costmap():
    g = torch.Generator().manual_seed(2)
    cells = torch.randint(-1, 101, (37, 29), generator=g).float()
    cells[0, 0] = 99.5  # a value between two integers keeps its cost (0.995)

    def max_pool(x, r):
        return torch.nn.functional.max_pool2d(x[None, None], 2 * r + 1, 1, r)[0, 0]
    # r = 2, 4, 0, 1, 3, 5, 7, 8, 20 and 40 cells (a window wider than the grid)
    for radius, resolution in ((0.9, 0.5), (0.9, 0.25), (0.2, 0.5), (0.9, 0.9), (0.9, 0.3),
                               (0.9, 0.18), (0.9, 0.13), (0.9, 0.11), (2.0, 0.1), (4.0, 0.1)):
        cfg = cc.CostmapCost(footprint_radius=radius)
        r = int(round(radius / resolution))
        expected = max_pool(cells, r) if r > 0 else cells
        grid = critics.CostGrid(cells, torch.zeros(2), resolution)
        got = critics.footprint_grid(grid, cfg, cost=False)
        assert torch.equal(got[1:-1, 1:-1], expected) and (got[0] == -1).all()
        # the cost grid: made from the filtered cells grid (the defaults), or, for an
        # unknown cost above 0 (no longer the max of the cells), filtered from the costs
        for unknown in (0.0, -0.5, 0.3):
            costs = cc.CostmapCost(footprint_radius=radius, unknown_cost=unknown)
            per_cell = torch.where(cells >= 100, 1e4, torch.where(cells >= 0, cells / 100.0,
                                                                  unknown))
            want = max_pool(per_cell, r) if r > 0 else per_cell
            got = critics.footprint_grid(grid, costs, cost=True)
            assert torch.equal(got[1:-1, 1:-1], want), (r, unknown)
            assert (got[0] == unknown).all() and (got[:, -1] == unknown).all()
    grid = critics.CostGrid(torch.zeros(10, 10), torch.zeros(2), 0.5)
    before = critics.footprint_grid(grid, cc.CostmapCost(), cost=True).clone()
    grid.cells[5, 5] = 100.0  # in place: the cached grid must not be reused
    after = critics.footprint_grid(grid, cc.CostmapCost(), cost=True)
    assert before.max() == 0.0 and after.max() == cc.CostmapCost().lethal_penalty
    # unchanged: the same filtered grid again (the documented cache)
    assert critics.footprint_grid(grid, cc.CostmapCost(), cost=True) is after
    # two fresh costmaps (both at in-place version 0), the second with a lethal cell: the
    # second gets its own grid, not the first one's
    empty = critics.CostGrid(torch.zeros(10, 10), torch.zeros(2), 0.5)
    lethal = np.zeros((10, 10), dtype=np.float32)
    lethal[5, 5] = 100.0
    walled = critics.CostGrid(torch.from_numpy(lethal), torch.zeros(2), 0.5)
    assert empty.cells._version == walled.cells._version
    assert critics.footprint_grid(empty, cc.CostmapCost(), cost=True).max() == 0.0
    assert critics.footprint_grid(walled, cc.CostmapCost(), cost=True).max() == \
        cc.CostmapCost().lethal_penalty


def _dubins_oracle(ahead, left, r, n=400_001):
    """Shortest turn-then-straight length to a body-frame goal, by search over the turn.

    For a left and a right turn of radius ``r`` from the origin (facing +x): the first turn
    angle at which the goal lies dead ahead on the tangent, found on a grid of ``n`` angles
    and refined linearly (or the arc alone, for a goal on the circle); inf when it never is
    (the goal inside that turning circle).
    """
    if left == 0.0 and ahead >= 0.0:  # dead ahead: straight on
        return float(ahead)
    theta = np.linspace(0.0, 2 * np.pi, n)
    best = np.inf
    for d in (1.0, -1.0):
        px, py = r * np.sin(theta), d * r * (1.0 - np.cos(theta))
        hx, hy = np.cos(theta), d * np.sin(theta)
        vx, vy = ahead - px, left - py
        cross, dot = hx * vy - hy * vx, hx * vx + hy * vy
        on_arc = np.hypot(vx, vy)
        if on_arc.min() < 1e-4:  # the goal lies on this turning circle: reached on the arc
            best = min(best, r * float(theta[np.argmin(on_arc)]))
        flips = np.nonzero((np.sign(cross[:-1]) != np.sign(cross[1:])) & (dot[:-1] > 0))[0]
        if len(flips):
            i = flips[0]
            t = theta[i] + (theta[i + 1] - theta[i]) * cross[i] / (cross[i] - cross[i + 1])
            px, py = r * np.sin(t), d * r * (1.0 - np.cos(t))
            best = min(best, r * t + float(np.hypot(ahead - px, left - py)))
    return best


def _cc_oracle(ahead, left, r, n=400_001):
    """Shortest turn-then-opposite-turn length through a body-frame goal, by search.

    For a first turn (left or right) by a on a grid of ``n`` angles, the centre of the
    opposite turn from there; the first a where the goal lies on that circle (a sign change
    of its distance minus r, refined linearly), then the second arc to the goal.
    """
    a = np.linspace(0.0, 2 * np.pi, n)
    best = np.inf
    for d1 in (1.0, -1.0):
        d2 = -d1
        px, py, th = r * np.sin(a), d1 * r * (1.0 - np.cos(a)), d1 * a
        cx, cy = px - d2 * r * np.sin(th), py + d2 * r * np.cos(th)
        f = np.hypot(cx - ahead, cy - left) - r
        roots = np.nonzero(np.sign(f[:-1]) != np.sign(f[1:]))[0]
        if not len(roots):
            continue
        i = roots[0]
        t = a[i] + (a[i + 1] - a[i]) * f[i] / (f[i] - f[i + 1])
        px, py, th = r * np.sin(t), d1 * r * (1.0 - np.cos(t)), d1 * t
        cx, cy = px - d2 * r * np.sin(th), py + d2 * r * np.cos(th)
        turn = d2 * (np.arctan2(left - cy, ahead - cx) - np.arctan2(py - cy, px - cx))
        best = min(best, r * (t + np.remainder(turn, 2 * np.pi)))
    return best


def test_dubins_oracle_on_hand_cases():
    # a quarter turn to a goal on the left circle; dead ahead; the start itself
    assert _dubins_oracle(5.0, 5.0, 5.0) == pytest.approx(5.0 * np.pi / 2, abs=1e-4)
    assert _dubins_oracle(10.0, 0.0, 5.0) == pytest.approx(10.0, abs=1e-9)
    assert _dubins_oracle(0.0, 0.0, 1.0) == 0.0
    # behind at 2 m, radius 1: left turn to the tangent through (-2, 0), then 2 m straight
    assert _dubins_oracle(-2.0, 0.0, 1.0) == pytest.approx(
        np.remainder(np.arctan2(-1.0, -2.0) - np.arccos(1 / np.sqrt(5)) + np.pi / 2,
                     2 * np.pi) + 2.0, abs=1e-5)


def test_dubins_to_point_lengths():
    r = 5.0
    x = y = torch.zeros(6)
    c, s = torch.ones(6), torch.zeros(6)  # facing +x
    gx = torch.tensor([10.0, 5.0, 0.0, 0.0, -8.0, 0.0])
    gy = torch.tensor([0.0, 5.0, 10.0, -10.0, 0.0, 2.0])
    got = critics.dubins_to_point(x, y, c, s, gx, gy, r)
    quarter, half = r * np.pi / 2, r * np.pi
    torch.testing.assert_close(got[:4], torch.tensor([10.0, quarter, half, half]))
    # behind: the brute-force arc-then-straight length
    torch.testing.assert_close(got[4], torch.tensor(_dubins_oracle(-8.0, 0.0, r),
                                                    dtype=got.dtype))
    # inside the near (left) turning circle: right, then left through it (CC), shorter than
    # the arc-then-straight way round to the right, which it was until 2026-12-25
    assert float(got[5]) == pytest.approx(_cc_oracle(0.0, 2.0, r), abs=1e-3)
    assert float(got[5]) < _dubins_oracle(0.0, 2.0, r) - 2.0  # 30.29 m against 32.44 m
    # rotation and translation invariant; the straight distance is a lower bound
    yaw = 0.7
    rot = critics.dubins_to_point(x + 3.0, y - 1.0, c * np.cos(yaw), s + np.sin(yaw),
                                  3.0 + np.cos(yaw) * gx - np.sin(yaw) * gy,
                                  -1.0 + np.sin(yaw) * gx + np.cos(yaw) * gy, r)
    torch.testing.assert_close(rot, got, rtol=1e-4, atol=1e-4)
    assert (got >= torch.hypot(gx, gy) - 1e-4).all()
    # a turn of less than 1 rad to the tangent (about 0.3 rad here), then straight on
    small = critics.dubins_to_point(x[:1], y[:1], c[:1], s[:1], torch.tensor([10.0]),
                                    torch.tensor([3.0]), r)
    torch.testing.assert_close(small, torch.tensor([_dubins_oracle(10.0, 3.0, r)],
                                                   dtype=small.dtype))
    # dead ahead is the straight distance in either precision (rounding once made it a full
    # circle more: 3 m ahead at radius 0.5 gave 3 + pi in float64)
    for dtype in (torch.float32, torch.float64):
        ahead = torch.tensor([0.5, 3.0, 7.0, 10.0, 40.0], dtype=dtype)
        zero = torch.zeros_like(ahead)
        for radius in (0.5, 4.0, 5.0):
            torch.testing.assert_close(
                critics.dubins_to_point(zero, zero, zero + 1.0, zero, ahead, zero, radius), ahead)


def test_dubins_to_point_is_the_shortest_cs_or_cc_path_everywhere():
    # goals round the vehicle, inside and outside both turning circles, either side, ahead
    # and behind: the shorter of the two brute-force families (Bui et al. 1994: CS or CC)
    r = 4.0
    rng = np.random.default_rng(3)
    goals = np.concatenate([rng.uniform(-9.0, 9.0, (40, 2)),
                            [[0.0, 4.0], [0.0, -6.0], [-0.9, 6.0], [1.0, 3.9], [3.0, 0.5]]])
    zero = torch.zeros(len(goals), dtype=torch.float64)
    got = critics.dubins_to_point(zero, zero, zero + 1.0, zero, torch.from_numpy(goals[:, 0]),
                                  torch.from_numpy(goals[:, 1]), r)
    want = [min(_dubins_oracle(gx, gy, r), _cc_oracle(gx, gy, r)) for gx, gy in goals]
    np.testing.assert_allclose(got.numpy(), want, atol=2e-3)
    # (0, 4) is the left circle's centre: CC with cos(alpha) = 7/8 (|C' - goal| = r: 4 sin^2 a
    # + 4 (cos a - 1)^2 = 1), C' = r (2 sin a, 2 cos a - 1) = r (0.968, 0.75); the left arc from
    # the vehicle, at atan2(-0.875, -0.484) = -2.0759 rad from C', to the goal, at
    # atan2(0.25, -0.968) = 2.8889 rad: 4.9648 rad; r (0.5054 + 4.9648) = 21.881 m
    assert float(got[40]) == pytest.approx(21.881, abs=2e-3)
    assert float(got[40]) < _dubins_oracle(0.0, 4.0, r)


@pytest.mark.parametrize('primitives', [False, True])
def test_control_cost_exempts_the_coast_sample_and_the_primitives(primitives):
    """Nominal throttle 0.5 over 50 steps, last command 0 (no rate limit on the coast sample).

    The old term, taken over every sample but the primitives, gave the coast sample
    gamma * lambda * sum_t u_t Sigma^-1 eps_t = 0.1 * 0.3 * 50 * 0.5 * (-0.5) / 0.5^2 = -1.5
    (a bonus for coasting in a cost of metres); now it gets none, like the primitives, and
    the Gaussian samples keep exactly the old term.
    """
    mppi = make(horizon=50, primitives=primitives)
    mppi.nominal[:, 0] = 0.5
    _, eps = mppi._sample()
    flat = eps.permute(1, 2, 0).reshape(2 * 50, -1)
    old = 0.1 * 0.3 * torch.mv(flat.t(), (mppi.nominal / mppi.sigma ** 2).reshape(-1))
    assert float(old[1]) == pytest.approx(-1.5, abs=1e-5)  # the bias
    new = mppi.control_cost(flat)
    fixed = 2 + (4 + 12 if primitives else 0)  # 4 constant, 2 x 6 two-segment
    assert mppi.fixed_samples == fixed
    assert torch.equal(new[1:fixed], torch.zeros(fixed - 1))  # coast (and primitives): none
    assert torch.allclose(new[0], old[0]) and torch.allclose(new[fixed:], old[fixed:])
    assert float(new[fixed:].abs().max()) > 0  # Gaussian samples: still a term


def test_throttle_floor_bounds_every_sample_and_the_plan():
    mppi = make()
    mppi.set_throttle_floor(0.3)
    actions, _ = mppi._sample()
    assert float(actions[..., 0].min()) == pytest.approx(0.3)  # the coast sample too
    plan = mppi.command(Observation(state_at(0, 0, 0), *EMPTY), scene([10.0, 5.0]))
    assert plan.validation is Validation.OK and float(plan.actions[:, 0].min()) >= 0.3 - 1e-6
    mppi.set_throttle_floor(5.0)
    assert mppi.throttle_floor == 1.0  # never above the upper limit
    mppi.reset()
    assert mppi.throttle_floor == 0.0


def test_rate_limit_by_hand():
    # two samples: one from prev (0.3, 0), one from a prev above the throttle bound
    raw = torch.tensor([[[0.9, 0.9], [-0.9, -0.9]], [[0.1, 0.1], [0.8, 0.8]],
                        [[0.5, 0.5], [0.8, 0.8]]])  # (T = 3, 2, K = 2)
    prev = torch.tensor([0.3, 0.0])
    out = mppi_mod._rate_limit(raw, prev, torch.tensor([0.2, 0.5]), torch.tensor([0.0, -1.0]),
                               torch.tensor([1.0, 1.0]))
    # step 0 within the rate of prev (0.3 + 0.2, 0 - 0.5), then of the step before
    torch.testing.assert_close(out[:, :, 0], torch.tensor([[0.5, -0.5], [0.3, 0.0], [0.5, 0.5]]))
    high = mppi_mod._rate_limit(raw, torch.tensor([1.4, 0.0]), torch.tensor([0.2, 0.5]),
                                torch.tensor([0.0, -1.0]), torch.tensor([1.0, 1.0]))
    assert high[0, 0, 1] == pytest.approx(1.0)  # 1.4 - 0.2 clamped to the bound


def test_validation_checks_both_bounds_of_both_channels():
    mppi = make()
    plan = mppi.command(Observation(state_at(0, 0, 0), *EMPTY), scene([10.0, 5.0]))
    actions = plan.actions.clone()
    actions[:, 0] = 0.5  # inside
    assert mppi.validate(plan.states, actions, scene([10.0, 5.0])) is Validation.OK
    for channel, value in ((0, -0.01), (0, 1.01), (1, -1.01), (1, 1.01)):
        bad = actions.clone()
        bad[3, channel] = value
        assert mppi.validate(plan.states, bad, scene([10.0, 5.0])) is Validation.OUT_OF_BOUNDS


def test_throttle_floor_lifts_the_nominal_throttle_not_the_steer():
    mppi = make()
    mppi.nominal[:, 0], mppi.nominal[:, 1] = 0.1, -0.5
    mppi.set_throttle_floor(0.3)
    assert torch.equal(mppi.nominal[:, 0], torch.full((20,), 0.3))
    assert torch.equal(mppi.nominal[:, 1], torch.full((20,), -0.5))


def test_sample_0_is_the_nominal_and_the_primitives_are_constant_or_two_segment():
    mppi = make(primitives=True, primitive_throttle=0.4, max_rate=(1.0, 2.0))
    mppi.nominal[:, 0], mppi.nominal[:, 1] = 0.2, 0.1
    mppi.prev_action = torch.tensor([0.2, 0.1])
    actions, _ = mppi._sample()
    assert torch.equal(actions[0], mppi.nominal)  # no noise on sample 0
    assert torch.equal(actions[1, :, 0], torch.zeros(20))  # sample 1 coasts
    steers = mppi.cfg.primitive_steers
    for i, steer in enumerate(steers):
        assert torch.equal(actions[2 + i], torch.tensor([0.4, steer]).expand(20, 2))
    # then (-1 then 0), (-1 then 1), (0 then -1), ... switched after 0.2 x 20 = 4 steps, and
    # the same after 0.4 x 20 = 8 (the rate limit, 2 per step here, does not bind)
    pairs = [(a, b) for a in (-1.0, 0.0, 1.0) for b in (-1.0, 0.0, 1.0) if a != b]
    i = 2 + len(steers)
    for n in (4, 8):
        for a, b in pairs:
            assert torch.equal(actions[i, :, 0], torch.full((20,), 0.4))
            assert actions[i, :, 1].tolist() == [a] * n + [b] * (20 - n)
            i += 1
    assert mppi.fixed_samples == i
    first_gaussian = actions[i]
    assert not torch.equal(first_gaussian[:, 0], torch.full((20,), 0.4))


def test_primitive_table_switches_within_the_horizon_and_is_empty_when_off():
    table = cc.primitive_table(cc.MPPIConfig(horizon=50))
    assert len(table) == 4 + 12 and all(len(row) == 50 for row in table)
    assert table[4] == [-1.0] * 10 + [0.0] * 40 and table[-1] == [1.0] * 20 + [0.0] * 30
    short = cc.primitive_table(cc.MPPIConfig(horizon=2, num_samples=64))
    assert short[4] == [-1.0, 0.0]  # round(0.2 x 2) = 0 steps is raised to 1
    assert cc.primitive_table(cc.MPPIConfig(primitives=False)) == []
    assert len(cc.primitive_table(cc.MPPIConfig(switch_fractions=()))) == 4
    with pytest.raises(ValueError, match='switch_fractions'):
        cc.MPPIConfig(switch_fractions=(1.0,))
    with pytest.raises(ValueError, match='room for the primitive'):
        cc.MPPIConfig(num_samples=17)  # the nominal, the coast and 16 primitives are 18


def test_kept_samples_are_the_lowest_cost_ones_ascending():
    mppi = make()
    obs = Observation(state_at(0, 0, 0), *EMPTY)
    mppi.keep_samples = 1
    plan = mppi.command(obs, scene([10.0, 5.0]))
    assert plan.samples.shape == (1, 20, 16) and plan.sample_costs.shape == (1,)
    assert float(plan.sample_costs[0]) == pytest.approx(plan.min_cost)
    mppi.keep_samples = 5
    plan = mppi.command(obs, scene([10.0, 5.0]))
    assert plan.samples.shape == (5, 20, 16)
    assert torch.equal(plan.sample_costs, plan.sample_costs.sort().values)
    assert float(plan.sample_costs[0]) == pytest.approx(plan.min_cost)


def test_encode_and_solve_times_are_milliseconds_of_this_call():
    mppi = make()
    t0 = time.perf_counter()
    plan = mppi.command(Observation(state_at(0, 0, 0), *EMPTY), scene([10.0, 5.0]))
    wall_ms = 1e3 * (time.perf_counter() - t0)
    assert 0.0 <= plan.encode_ms <= plan.solve_ms <= wall_ms


def test_an_iteration_without_a_finite_cost_ends_the_solve():
    class NaNOnce(ToyModel):  # the first rollout (iteration 1's samples) is all NaN
        calls = 0

        def rollout(self, context, state, actions):
            NaNOnce.calls += 1
            self.nan = NaNOnce.calls == 1
            return super().rollout(context, state, actions)
    mppi = MPPI(NaNOnce(), cc.MPPIConfig(num_samples=64, horizon=10, iterations=3),
                cc.CostConfig())
    plan = mppi.command(Observation(state_at(0, 0, 0), *EMPTY), scene([10.0, 5.0]))
    assert NaNOnce.calls == 2  # the NaN samples, then the plan's validation rollout
    assert torch.equal(plan.actions, torch.zeros(10, 2))  # the nominal was not moved
