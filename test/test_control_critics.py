"""The critics on hand-computed cases: speed, smoothness, waypoints, costmap, their sum."""

import dataclasses
import math

import pytest
import torch

from piaug_nav.core.control import config as cc, critics
from piaug_nav.core.control.critics import CostGrid, Rollout, Scene

F64 = torch.float64


def _states(xy, v=None):
    """(K, T, 16) states at positions ``xy`` (K, T, 2), heading +x, forward speed ``v``."""
    xy = torch.tensor(xy, dtype=F64)
    s = torch.zeros(xy.shape[:2] + (16,), dtype=F64)
    s[..., 0:2] = xy
    s[..., 3], s[..., 6], s[..., 8] = 1.0, 1.0, 1.0  # r00, r11, r21 of the identity
    if v is not None:
        s[..., 9] = torch.tensor(v, dtype=F64)
    return s


def _rollout(states, actions=None, prev=(0.0, 0.0)):
    k, t = states.shape[:2]
    actions = torch.zeros(k, t, 2, dtype=F64) if actions is None else torch.tensor(
        actions, dtype=F64)
    return Rollout(states, actions, torch.tensor(prev, dtype=F64))


NO_SCENE = Scene(torch.zeros(1, 2, dtype=F64), torch.ones(1, dtype=F64), None)


def test_speed_cost_is_the_target_term_plus_the_limit_term_averaged_over_t():
    cfg = cc.SpeedCost(target=5.0, target_weight=0.01, limit=5.0, limit_weight=10.0)
    r = _rollout(_states([[[0, 0]] * 2] * 3, v=[[5.0, 5.0], [7.0, 3.0], [-7.0, -7.0]]))
    cost = critics.speed_cost(r, NO_SCENE, cfg)
    # 7: 0.01 * 2^2 + 10 * 2^2 = 40.04; 3: 0.04; -7: 0.01 * 12^2 + 10 * 2^2 = 41.44
    torch.testing.assert_close(cost, torch.tensor([0.0, 20.04, 41.44], dtype=F64))


def test_the_scenes_speed_limit_caps_the_critics_target_and_limit():
    cfg = cc.SpeedCost(target=5.0, target_weight=0.01, limit=5.0, limit_weight=10.0)
    r = _rollout(_states([[[0, 0]] * 2] * 2, v=[[3.0, 3.0], [2.0, 2.0]]))
    capped = critics.speed_cost(r, NO_SCENE._replace(speed_limit=2.0), cfg)
    # target and limit 2: 3 m/s costs 0.01 * 1 + 10 * 1 = 10.01, 2 m/s nothing
    torch.testing.assert_close(capped, torch.tensor([10.01, 0.0], dtype=F64))
    assert critics.speed_targets(cfg, math.inf) == (5.0, 5.0)  # inf: the configured ones
    assert critics.speed_targets(cfg, 7.0) == (5.0, 5.0)  # a cap above them changes nothing
    assert critics.speed_targets(cc.SpeedCost(target=1.0, limit=5.0), 3.0) == (1.0, 3.0)


def test_smoothness_cost_counts_the_step_from_the_last_command():
    cfg = cc.SmoothnessCost(throttle=2.0, steer=3.0)
    actions = [[[0.2, 0.0], [0.5, -0.4], [0.5, 0.2]]]
    r = _rollout(_states([[[0, 0]] * 3]), actions, prev=(0.1, 0.1))
    # throttle: 0.1^2 + 0.3^2 + 0 = 0.10; steer: 0.1^2 + 0.4^2 + 0.6^2 = 0.53
    cost = critics.smoothness_cost(r, NO_SCENE, cfg)
    torch.testing.assert_close(cost, torch.tensor([2.0 * 0.10 + 3.0 * 0.53], dtype=F64))


def test_waypoint_cost_to_go_plus_running_distance_over_two_waypoints():
    cfg = cc.WaypointCost(lookahead=4, running_weight=0.1, turning_radius=0.0)
    wps = torch.tensor([[10.0, 0.0], [10.0, 10.0]], dtype=F64)
    scene = Scene(wps, torch.ones(2, dtype=F64), None)
    r = _rollout(_states([[[1, 0], [2, 0]], [[5, 0], [9.5, 0]]]))
    cost = critics.waypoint_cost(r, scene, cfg)
    # sample 0 reaches nothing: final distance 8 + the 10 m leg after waypoint 0, running
    # 9 + 8 = 17; sample 1 enters waypoint 0 at step 1 (0.5 m): final distance to waypoint 1
    # from (9.5, 0) with no leg after it, running 5 + 0.5 over waypoint 0's steps
    want = [8.0 + 10.0 + 0.1 * 17.0 / 2, math.hypot(0.5, 10.0) + 0.1 * 5.5 / 2]
    torch.testing.assert_close(cost, torch.tensor(want, dtype=F64))
    # every waypoint reached: no cost-to-go, only the running distance
    one = Scene(wps[:1], torch.ones(1, dtype=F64), None)
    torch.testing.assert_close(critics.waypoint_cost(r, one, cfg)[1],
                               torch.tensor(0.1 * 5.5 / 2, dtype=F64))


def test_waypoint_cost_to_go_is_from_the_last_step_to_an_off_axis_waypoint():
    # one sample driving +y for 3 steps towards (0, 5): 5, 4, 3 m away, never inside 1 m
    r = _rollout(_states([[[0, 0], [0, 1], [0, 2]]]))
    scene = Scene(torch.tensor([[0.0, 5.0]], dtype=F64), torch.ones(1, dtype=F64), None)
    straight = cc.WaypointCost(lookahead=4, running_weight=0.1, turning_radius=0.0)
    # the straight distance from the last step (not the second: 4; not to (0, -5): 7)
    # plus the running distance 0.1 (5 + 4 + 3) / 3
    torch.testing.assert_close(critics.waypoint_cost(r, scene, straight),
                               torch.tensor([3.0 + 0.4], dtype=F64))
    # any turning radius > 0, also under 1 m, is the arc-and-tangent length from the last
    # pose (heading +x): a left turn of radius 0.5 about (0, 2.5), then the tangent to (0, 5):
    # 0.5 (pi - acos(0.2)) + sqrt(2.5^2 - 0.5^2) = 3.3356
    turning = dataclasses.replace(straight, turning_radius=0.5)
    arc = 0.5 * (math.pi - math.acos(0.2)) + math.sqrt(6.0)
    torch.testing.assert_close(critics.waypoint_cost(r, scene, turning),
                               torch.tensor([arc + 0.4], dtype=F64))


def test_dubins_cost_to_go_starts_from_the_heading_of_the_last_step():
    # the same three positions, but the vehicle has turned to face +y at the last step: from
    # (0, 2) facing the goal (0, 5) the turning path is the straight 3 m (facing +x: 3.3356)
    states = _states([[[0, 0], [0, 1], [0, 2]]])
    states[0, 2, 3], states[0, 2, 5] = 0.0, 1.0  # r00, r10: body x axis along +y
    scene = Scene(torch.tensor([[0.0, 5.0]], dtype=F64), torch.ones(1, dtype=F64), None)
    cfg = cc.WaypointCost(lookahead=4, running_weight=0.0, turning_radius=0.5)
    torch.testing.assert_close(critics.waypoint_cost(_rollout(states), scene, cfg),
                               torch.tensor([3.0], dtype=F64))


def _grid():
    cells = torch.zeros(4, 4)
    cells[1, 2], cells[3, 3], cells[0, 0] = 50.0, 100.0, -1.0  # row = y, col = x
    return CostGrid(cells, torch.zeros(2), 1.0)


def test_costmap_cost_of_a_point_footprint_on_a_hand_made_grid():
    cfg = dataclasses.replace(cc.CostmapCost(), footprint_x=(0.0,), footprint_radius=0.0,
                              unknown_cost=0.25, lethal_penalty=1e4, lethal_threshold=100)
    scene = Scene(torch.zeros(1, 2), torch.ones(1), _grid())
    # cell (1, 2) = 50 -> 0.5; (3, 3) lethal -> 1e4; (0, 0) unknown and outside -> 0.25 each
    states = _states([[[2.5, 1.5], [3.5, 3.5], [0.5, 0.5], [10.0, 10.0]],
                      [[2.5, 1.5], [1.5, 0.5], [math.nan, 0.5], [0.5, 2.5]]]).float()
    cost = critics.costmap_cost(_rollout(states), scene, cfg)
    torch.testing.assert_close(cost, torch.tensor([0.5 + 1e4 + 0.25 + 0.25, 0.5 + 0.25]))
    cells = critics.footprint_cells(states, scene.costmap, cfg)
    assert cells.shape == (2, 4, 1)
    assert cells[0, :, 0].tolist() == [50.0, 100.0, -1.0, -1.0]


def test_costmap_cells_honour_the_origin_per_axis_and_nan_positions_read_the_border():
    cfg = dataclasses.replace(cc.CostmapCost(), footprint_x=(0.0,), footprint_radius=0.0,
                              unknown_cost=0.25, lethal_penalty=1e4, lethal_threshold=100)
    grid = _grid()
    shifted = Scene(torch.zeros(1, 2), torch.ones(1),
                    CostGrid(grid.cells, torch.tensor([1.0, 0.0]), 1.0))
    # origin (1, 0): (3.5, 1.5) is cell row 1, column 2 (50 -> 0.5), not column 3 (0)
    states = _states([[[3.5, 1.5]]]).float()
    torch.testing.assert_close(critics.costmap_cost(_rollout(states), shifted, cfg),
                               torch.tensor([0.5]))
    # a NaN x or y reads the border (unknown, 0.25), not row or column 0 of the grid, whose
    # cells here are known and free: (NaN, 1.5) and (1.5, NaN)
    plain = Scene(torch.zeros(1, 2), torch.ones(1), grid)
    states = _states([[[math.nan, 1.5]], [[1.5, math.nan]]]).float()
    torch.testing.assert_close(critics.costmap_cost(_rollout(states), plain, cfg),
                               torch.tensor([0.25, 0.25]))


def test_footprint_circle_offsets_are_metres_scaled_by_the_resolution():
    # 0.5 m cells; one circle 1 m ahead of the body origin: 2 cells ahead, not 0.5
    cfg = dataclasses.replace(cc.CostmapCost(), footprint_x=(1.0,), footprint_radius=0.0,
                              unknown_cost=0.25, lethal_penalty=1e4, lethal_threshold=100)
    cells = torch.zeros(4, 4)
    cells[0, 2], cells[2, 0] = 50.0, 80.0  # row = y, col = x
    scene = Scene(torch.zeros(1, 2), torch.ones(1), CostGrid(cells, torch.zeros(2), 0.5))
    facing_x = _states([[[0.25, 0.25]]]).float()  # the circle at (1.25, 0.25): cell (0, 2)
    facing_y = facing_x.clone()
    facing_y[..., 3], facing_y[..., 5] = 0.0, 1.0  # heading +y: the circle at (0.25, 1.25)
    cost = critics.costmap_cost(_rollout(torch.cat([facing_x, facing_y])), scene, cfg)
    torch.testing.assert_close(cost, torch.tensor([0.5, 0.8]))


def test_costmap_footprint_circles_sit_on_the_body_axis_and_are_max_filtered():
    scene = Scene(torch.zeros(1, 2), torch.ones(1), _grid())
    # two circles 1 m behind and ahead of the pose at (1.5, 1.5): cells (1, 0) and (1, 2)
    axis = dataclasses.replace(cc.CostmapCost(), footprint_x=(-1.0, 1.0), footprint_radius=0.0)
    states = _states([[[1.5, 1.5]]]).float()
    assert critics.footprint_cells(states, scene.costmap, axis)[0, 0].tolist() == [0.0, 50.0]
    # a 1 m circle at 1 m cells: the 3 x 3 cells around; (2.5, 2.5) touches lethal (3, 3)
    wide = dataclasses.replace(axis, footprint_x=(0.0,), footprint_radius=1.0)
    states = _states([[[1.5, 0.5]], [[2.5, 2.5]], [[0.5, 3.5]]]).float()
    assert critics.footprint_cells(states, scene.costmap, wide)[:, 0, 0].tolist() == [
        50.0, 100.0, 0.0]


def test_evaluate_sums_weight_times_cost_to_the_power_and_fills_the_breakdown():
    costs = cc.CostConfig(critics=('speed', 'smoothness'),
                          speed=cc.SpeedCost(weight=2.0, power=2.0),
                          smoothness=cc.SmoothnessCost(weight=0.5, power=1.0))
    r = _rollout(_states([[[0, 0]] * 2], v=[[7.0, 3.0]]), [[[0.2, 0.0], [0.5, -0.4]]])
    speed = critics.speed_cost(r, NO_SCENE, costs.speed)
    smooth = critics.smoothness_cost(r, NO_SCENE, costs.smoothness)
    breakdown = {}
    total = critics.evaluate(r, NO_SCENE, costs, breakdown)
    torch.testing.assert_close(total, (2.0 * speed) ** 2 + 0.5 * smooth)
    assert sorted(breakdown) == ['smoothness', 'speed']
    torch.testing.assert_close(breakdown['speed'], (2.0 * speed) ** 2)


def test_unit_heading_of_a_pitched_body_axis():
    c, s = critics._unit(torch.tensor([1.2, 0.0]), torch.tensor([1.6, 0.0]))
    assert c.tolist() == pytest.approx([0.6, 0.0]) and s.tolist() == pytest.approx([0.8, 0.0])
