"""The simulated world and its ground-truth queries (piaug_nav.core.sim.world)."""

import dataclasses

import numpy as np
import pytest

from piaug_nav.core.sim.config import SimConfig, WorldConfig
from piaug_nav.core.sim.metadata import params_yaml
from piaug_nav.core.sim.world import GridSpec, ROCK, TREE, World

SMALL = WorldConfig(size=120.0, trees_per_hectare=40.0, rocks_per_hectare=20.0,
                    clear_radius=10.0, flat_radius=15.0)


@pytest.fixture(scope='module')
def world():
    return World.generate(SMALL, seed=5)


def test_same_seed_same_world_other_seed_other_world(world):
    again = World.generate(SMALL, seed=5)
    other = World.generate(SMALL, seed=6)
    assert np.array_equal(world.heights, again.heights)
    assert np.array_equal(world.surface, again.surface)
    assert all(np.array_equal(a, b) for a, b in zip(world.obstacles, again.obstacles))
    assert not np.array_equal(world.heights, other.heights)


def test_slopes_are_bounded_and_the_origin_is_flat(world):
    # Slopes over 2 m (about a wheelbase): the hills, not the few-cm bumps.
    coarse = world.heights[::8, ::8]
    slope = np.arctan(np.hypot(*np.gradient(coarse, 8 * SMALL.resolution)))
    assert np.percentile(slope, 99) < 0.35 and slope.max() < 0.45
    assert slope.max() > 0.15  # there are hills
    axis = np.arange(coarse.shape[0]) * 8 * SMALL.resolution + world.origin[0]
    near = np.hypot(*np.meshgrid(axis, axis)) < 8.0
    assert slope[near].max() < 0.05 and world.height_at(np.zeros(2)) == pytest.approx(0.0)


def test_height_at_interpolates_the_nodes(world):
    i, j = 37, 81
    node = world.origin + np.array([j, i]) * SMALL.resolution
    assert world.height_at(node) == pytest.approx(float(world.heights[i, j]), abs=1e-5)
    mid = node + 0.5 * SMALL.resolution
    expected = world.heights[i:i + 2, j:j + 2].mean()
    assert world.height_at(mid) == pytest.approx(float(expected), abs=1e-5)
    z, gx, gy = world.height_and_gradient(np.array([mid[0]]), np.array([mid[1]]))
    step = 1e-4
    assert gx[0] == pytest.approx(float((world.height_at(mid + [step, 0]) - world.height_at(
        mid - [step, 0])) / (2 * step)), abs=1e-3)


def test_every_surface_is_present_with_its_friction(world):
    shares = np.bincount(world.surface.ravel(), minlength=4) / world.surface.size
    assert np.all(shares > 0.03)
    xy = np.array([[10.0, -20.0], [-33.0, 41.0]])
    assert np.array_equal(world.friction_at(xy),
                          np.asarray(SMALL.friction)[world.surface_at(xy)])


def test_obstacles_respect_the_clear_zone_and_spacing(world):
    ob = world.obstacles
    assert (ob.kind == TREE).sum() > 10 and (ob.kind == ROCK).sum() > 5
    assert np.hypot(ob.x, ob.y).min() >= SMALL.clear_radius
    d = np.hypot(ob.x[:, None] - ob.x, ob.y[:, None] - ob.y) + np.eye(len(ob)) * 1e9
    assert d.min() >= SMALL.min_spacing
    assert np.allclose(ob.z, world.height_at(np.column_stack([ob.x, ob.y])))


def test_obstacle_mask_marks_footprints_only(world):
    ob = world.obstacles
    spec = GridSpec(-60.0, -60.0, 0.2, 600, 600)
    mask = world.obstacle_mask(spec)
    col = ((ob.x - spec.origin_x) / spec.resolution).astype(int)
    row = ((ob.y - spec.origin_y) / spec.resolution).astype(int)
    assert mask[row, col].all()  # every obstacle centre cell (row <-> y, column <-> x)
    area = mask.sum() * spec.resolution ** 2
    assert area == pytest.approx(float((np.pi * ob.footprint ** 2).sum()), rel=0.15)
    assert world.obstacle_mask(spec, inflate=1.0).sum() > mask.sum()
    tops = world.height_grid(spec, include_obstacles=True)
    assert np.all(tops[mask] > world.height_grid(spec)[mask])


def test_world_is_rebuilt_from_run_metadata(tmp_path):
    config = dataclasses.replace(SimConfig(world=SMALL), seed=9)
    path = tmp_path / 'run.yaml'
    path.write_text(params_yaml(config, {'profile': 'low'}))
    rebuilt = World.from_metadata(path)
    original = World.from_config(config)
    assert rebuilt.seed == 9 and rebuilt.config == SMALL
    assert np.array_equal(rebuilt.heights, original.heights)
    assert np.array_equal(rebuilt.obstacles.x, original.obstacles.x)


def test_flat_world_with_an_obstacle():
    flat = World.flat(WorldConfig(size=40.0), height=1.5, surface=2)
    assert np.all(flat.height_at(np.array([[3.0, 4.0], [-19.0, 19.0]])) == 1.5)
    assert np.all(flat.friction_at(np.zeros((1, 2))) == SMALL.friction[2])
    tree = flat.with_obstacles([TREE], [[5.0, 0.0]], [0.3], [6.0], [2.0])
    assert tree.obstacle_distance(np.array([5.0, 0.0])) == pytest.approx(-0.3)
    assert tree.obstacle_distance(np.array([[5.0, 2.3]]))[0] == pytest.approx(2.0)
