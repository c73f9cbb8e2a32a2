"""Height grid statistics, rolling, ground estimate and the lethal-height costmap."""

import numpy as np
import pytest

from piaug_nav.core.mapping import costmap as cm
from piaug_nav.core.mapping.gridmap import GridConfig, HeightGrid


def _grid(size=2.0, resolution=0.5, **kw):
    grid = HeightGrid(GridConfig(size=size, resolution=resolution, **kw))
    grid.recentre(size / 2, size / 2)  # corner at (0, 0)
    return grid


def test_cell_statistics_by_hand():
    grid = _grid()  # 4 x 4 cells of 0.5 m, corner (0, 0)
    assert np.allclose(grid.origin, [0.0, 0.0])
    pts = np.array([[0.1, 0.1, 1.0], [0.4, 0.2, 3.0],  # cell row 0, col 0
                    [1.6, 0.7, 5.0]])  # x -> col 3, y -> row 1
    assert grid.update(pts) == 3
    s = grid.stats()
    assert s.count[0, 0] == 2 and s.count[1, 3] == 1 and s.count.sum() == 3
    assert (s.low[0, 0], s.high[0, 0], s.mean[0, 0], s.std[0, 0]) == (1.0, 3.0, 2.0, 1.0)
    assert (s.low[1, 3], s.high[1, 3], s.mean[1, 3], s.std[1, 3]) == (5.0, 5.0, 5.0, 0.0)
    empty = s.count == 0
    assert empty.sum() == 14 and np.isnan(s.mean[empty]).all() and np.isnan(s.high[empty]).all()


def test_points_outside_are_ignored_and_updates_accumulate():
    grid = _grid()
    assert grid.update(np.array([[-0.1, 0.5, 9.0], [2.0, 0.5, 9.0], [0.5, 5.0, 9.0]])) == 0
    grid.update(np.array([[0.1, 0.1, 1.0]]))
    grid.update(np.array([[0.2, 0.2, 3.0]]))
    s = grid.stats()
    assert s.count[0, 0] == 2 and s.mean[0, 0] == 2.0 and s.std[0, 0] == 1.0


def test_non_finite_and_huge_points_are_outside_on_every_platform():
    """Cast to int64 a NaN is 0 on ARM (a cell) and 1e30 is INT64_MIN on x86, with a warning."""
    import warnings
    grid = _grid()
    pts = np.array([[np.nan, 0.1, 1.0], [0.1, np.inf, 1.0], [1e30, 0.1, 1.0],
                    [-1e30, -1e30, 1.0], [0.1, 0.1, 2.0]])
    with warnings.catch_warnings():
        warnings.simplefilter('error')  # no "invalid value encountered in cast"
        _, inside = grid.cell_index(pts[:, :2])
        assert inside.tolist() == [False, False, False, False, True]
        assert grid.update(pts) == 1
    assert grid.stats().count[0, 0] == 1 and grid.stats().count.sum() == 1


def test_rolling_keeps_cells_at_their_world_position():
    grid = _grid(size=4.0, resolution=1.0, recentre_distance=0.5)
    grid.update(np.array([[0.5, 0.5, 1.0], [3.5, 2.5, 2.0]]))
    assert grid.recentre(3.0, 2.0)  # 1 m (one cell) in x and in y from the centre (2, 2)...
    assert np.allclose(grid.origin, [1.0, 0.0])
    s = grid.stats()
    # ...so the cell at x = 0.5 left the grid and the one at (3.5, 2.5) is now col 2, row 2.
    assert s.count.sum() == 1 and s.high[2, 2] == 2.0
    assert not grid.recentre(3.2, 2.3)  # within the recentre distance: no move


def test_opening_keeps_a_slope_and_removes_a_narrow_bump():
    y, x = np.mgrid[0:20, 0:20].astype(float)
    slope = 0.1 * x + 0.05 * y
    bump = np.full_like(slope, 0.7)
    bump[8:10, 8:10] += 2.0  # 2 x 2 cells, narrower than a 5-cell window
    wide = np.full_like(slope, 0.7)
    wide[5:11, 5:11] += 2.0  # 6 x 6 cells: wider than the window, stays
    inner = np.s_[2:-2, 2:-2]  # half a window from the edge of the data
    np.testing.assert_allclose(cm.estimate_ground(slope, 5)[inner], slope[inner], atol=1e-12)
    np.testing.assert_allclose(cm.estimate_ground(bump, 5), 0.7, atol=1e-12)
    np.testing.assert_allclose(cm.estimate_ground(wide, 5), wide, atol=1e-12)
    # Up-slope towards the edge of the data the ground is cut to the last full window.
    edge = cm.estimate_ground(slope, 5)[5, -1]
    assert edge == pytest.approx(slope[5, -3]) and edge < slope[5, -1]
    holes = slope.copy()
    holes[3, 4] = np.nan
    ground = cm.estimate_ground(holes, 5)
    assert np.isnan(ground[3, 4]) and np.isfinite(ground[~np.isnan(holes)]).all()


def test_costs_lethal_threshold_traversable_and_unknown():
    config = cm.CostmapConfig(lethal_height=0.5, traversable_cost=20)
    heights = np.array([[0.0, 0.25, 0.49], [0.5, 2.0, np.nan]])
    np.testing.assert_array_equal(cm.costs_from_heights(heights, config),
                                  [[0, 10, 20], [100, 100, -1]])


def test_costmap_of_flat_ground_with_one_post():
    grid = _grid(size=10.0, resolution=0.5)
    xs = np.arange(0.25, 10.0, 0.5)
    gx, gy = np.meshgrid(xs, xs)
    ground = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    ground = ground[~((gx.ravel() > 7.0) & (gy.ravel() > 7.0))]  # a corner never observed
    post = np.array([[5.2, 5.2, z] for z in (0.0, 0.4, 0.8)])  # 0.8 m tall in cell (10, 10)
    low = np.array([[2.2, 2.2, 0.3]])  # a 0.3 m stone in cell (4, 4): traversable
    grid.update(np.concatenate([ground, post, low]))
    cells = cm.compute_costmap(grid.stats(), cm.CostmapConfig(lethal_height=0.5,
                                                              traversable_cost=20))
    assert cells[10, 10] == cm.LETHAL and (cells == cm.LETHAL).sum() == 1
    assert cells[4, 4] == 12  # round(20 * 0.3 / 0.5)
    assert (cells[14:, 14:] == cm.UNKNOWN).all() and (cells == cm.UNKNOWN).sum() == 36
    assert (cells[:10, :10][cells[:10, :10] != 12] == 0).all()


def test_overhang_points_are_left_out():
    grid = _grid(size=10.0, resolution=0.5)
    xs = np.arange(0.25, 10.0, 0.5)
    gx, gy = np.meshgrid(xs, xs)
    ground = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    canopy = np.array([[5.2, 5.2, 3.0], [5.7, 5.2, 3.5]])  # above a 2.5 m overhang
    trunk = np.array([[2.2, 2.2, 1.5]])
    points = np.concatenate([ground, canopy, trunk])
    keep = cm.below_overhang(grid, points, window=3.0, overhang=2.5)
    assert keep.sum() == len(points) - 2 and not keep[len(ground):len(ground) + 2].any()
    assert cm.below_overhang(grid, points, 3.0, 0.0).all()


@pytest.mark.parametrize('bad', [{'lethal_height': 0.0}, {'traversable_cost': 100},
                                 {'overhang_height': 0.3}, {'min_points': 0}])
def test_costmap_config_rejects_nonsense(bad):
    with pytest.raises(ValueError):
        cm.CostmapConfig(**bad)
