"""The data-collection driver and the figure-8 course (piaug_nav.core.sim.driver, course)."""

import dataclasses

import numpy as np
import pytest

from piaug_nav.core.sim.config import DriverConfig, SimConfig, WorldConfig
from piaug_nav.core.sim.course import (figure8_course, figure8_path, random_start,
                                       START_CLEARANCE, START_MARGIN)
from piaug_nav.core.sim.driver import Driver, OrnsteinUhlenbeck
from piaug_nav.core.sim.metadata import read_run
from piaug_nav.core.sim.record import record, start_pose
from piaug_nav.core.sim.simulator import Simulator
from piaug_nav.core.sim.world import World
from piaug_nav.core.waypoints import load_waypoints, save_waypoints

WORLD = WorldConfig(size=160.0, clear_radius=10.0, flat_radius=20.0)


def test_figure8_course_has_13_waypoints_10_m_apart_left_lobe_first(tmp_path):
    course = figure8_course()
    xy = course.positions[:, :2]
    assert len(course) == 13  # Start, Goal 1..11, Finish (paper Fig. 6)
    assert np.allclose(np.hypot(*np.diff(xy, axis=0).T), 10.0)
    assert np.allclose(xy[0], 0.0) and np.allclose(xy[6], 0.0) and np.allclose(xy[12], 0.0)
    assert np.all(xy[1:6, 1] > 0) and np.all(xy[7:12, 1] < 0)
    assert course.yaw[0] == pytest.approx(0.0) and np.all(course.radius == 4.0)
    path = tmp_path / 'figure8.yaml'
    save_waypoints(path, course)
    again = load_waypoints(path)
    assert np.allclose(again.positions, course.positions) and np.allclose(again.yaw, course.yaw)


def test_figure8_course_can_be_placed_and_rotated():
    course = figure8_course(centre=(5.0, -2.0), heading=np.pi / 2, goal_radius=1.0)
    assert np.allclose(course.positions[0, :2], [5.0, -2.0])
    assert course.positions[1, 0] < 5.0  # heading north, the left lobe lies west
    assert course.yaw[0] == pytest.approx(np.pi / 2) and np.all(course.radius == 1.0)


def test_ou_noise_has_the_stationary_std():
    ou = OrnsteinUhlenbeck(0.1, 1.0, np.random.default_rng(0))
    x = np.array([ou.sample(0.05) for _ in range(40000)])
    assert x.std() == pytest.approx(0.1, rel=0.15)
    assert np.corrcoef(x[:-1], x[1:])[0, 1] > 0.9  # correlated, not white


def _drive(profile, seconds, seed=1):
    config = dataclasses.replace(SimConfig(world=WORLD, seed=seed),
                                 driver=DriverConfig(profile=profile))
    world = World.from_config(config)
    sim = Simulator(config, world, sensors=False)
    driver = Driver(config.driver, world, config.vehicle, np.random.default_rng(seed),
                    1.0 / config.control_rate_hz)
    for _ in range(int(seconds * config.control_rate_hz)):
        sim.step(*driver.act(sim.snapshot()))
    return sim.truth()


@pytest.fixture(scope='module')
def low():
    return _drive('low', 120.0)


@pytest.fixture(scope='module')
def balanced():
    return _drive('balanced', 120.0)


def test_low_profile_stays_in_the_training_domain(low):
    speed = np.abs(low['vx'])
    assert speed.mean() <= 3.0 and np.percentile(speed, 99) < 3.8 and speed.mean() > 0.5
    assert low['collision'].sum() == 0


def test_balanced_profile_covers_high_speed_and_hard_turns(balanced):
    speed = np.abs(balanced['vx'])
    assert speed.max() > 5.0 and speed.max() < 8.0
    assert np.abs(balanced['wz']).max() > 0.3
    assert balanced['collision'].sum() == 0


def test_figure8_driver_follows_the_course_near_5_m_per_s():
    truth = _drive('figure8', 40.0)
    course = figure8_path(10.0, 5.0, laps=1).points
    gap = np.hypot(truth['x'][:, None] - course[:, 0], truth['y'][:, None] - course[:, 1])
    assert gap.min(axis=1).max() < 3.0
    cruising = truth['t'] > 10.0
    assert np.abs(truth['vx'][cruising]).mean() == pytest.approx(5.0, abs=0.6)


def _primitives(profile, n=150, seed=3):
    from piaug_nav.core.sim.course import RouteGenerator
    world = World.generate(WORLD, seed=seed)
    routes = RouteGenerator(world, profile, np.random.default_rng(seed), 3.0)
    out, end = [], (0.0, 0.0, 0.0)
    for _ in range(n):
        p = routes.extend(end)
        end = tuple(float(c) for c in p.points[-1])
        out.append(p)
    return out, routes


def test_low_primitives_creep_at_the_engagement_threshold_stop_and_turn_tightly():
    from piaug_nav.core.sim import course
    prims, routes = _primitives('low')
    held = [p for p in prims if p.pedal > 0]
    assert 0.08 < len(held) / len(prims) < 0.35  # LOW_CREEP = 0.2
    assert all(course.LOW_CREEP_PEDAL[0] <= p.pedal <= course.LOW_CREEP_PEDAL[1] for p in held)
    assert any(p.pedal < 0.1 for p in held) and any(p.pedal > 0.1 for p in held)
    stops = [p.stop for p in prims if p.stop > 0]
    assert 0.15 < len(stops) / len(prims) < 0.45 and max(stops) <= course.LOW_STOP[2]
    assert max(p.speed for p in prims) <= course.LOW_SPEED[1]
    heading = [abs(p.points[-1, 2] - p.points[0, 2]) for p in prims]
    radius = [np.sum(np.hypot(*np.diff(p.points[:, :2], axis=0).T)) / max(h, 1e-9)
              for p, h in zip(prims, heading)]
    assert sum(r < 8.5 and h > 1.0 for r, h in zip(radius, heading)) >= 10  # tight turns
    assert np.all(routes.driven[:4] > 0)  # every surface of the world met


def test_balanced_primitives_never_hold_the_pedal():
    prims, _ = _primitives('balanced', n=60)
    assert all(p.pedal == 0.0 for p in prims)


def test_held_pedal_is_applied_and_the_driver_brakes_when_rolling_back():
    config = SimConfig(world=WORLD)
    world = World.flat()
    driver = Driver(DriverConfig(profile='low'), world, config.vehicle,
                    np.random.default_rng(0), 0.05)
    assert driver._pedals(0.8, 0.3, held=0.07) == (0.07, 0.0)
    assert driver._pedals(0.8, -0.6, held=0.07) == (0.0, 0.4)  # rolls back downhill
    assert driver._pedals(0.0, 0.1, held=0.07) == (0.0, 0.6)  # a stop still holds


def test_a_random_start_is_clear_and_outside_the_flat_disc_and_seeded():
    world = World.generate(WORLD, seed=3)
    starts = [random_start(world, np.random.default_rng(s), WORLD.flat_radius)
              for s in range(6)]
    assert random_start(world, np.random.default_rng(0), WORLD.flat_radius) == starts[0]
    assert len(set(starts)) == 6
    ext = world.extent
    for x, y, yaw in starts:
        assert np.hypot(x, y) >= WORLD.flat_radius + START_MARGIN
        assert ext[0] + 25 <= x <= ext[2] - 25 and ext[1] + 25 <= y <= ext[3] - 25
        assert world.obstacle_distance(np.array([[x, y]]))[0] >= START_CLEARANCE
        assert -np.pi <= yaw <= np.pi


def test_a_world_with_no_room_outside_the_flat_disc_starts_at_the_origin():
    world = World.flat(WorldConfig(size=100.0))  # the margin leaves |x|, |y| <= 25 m
    assert random_start(world, np.random.default_rng(0), 40.0) == (0.0, 0.0, 0.0)


def test_a_low_drive_from_a_random_start_leaves_the_flat_disc(tmp_path):
    config = dataclasses.replace(SimConfig(world=WORLD, seed=2),
                                 driver=DriverConfig(profile='low', start='random'))
    files = record(config, 3.0, tmp_path, stem='run')
    truth = np.load(files.truth)
    start = start_pose(config, World.from_config(config))
    assert np.hypot(*start[:2]) >= WORLD.flat_radius + START_MARGIN
    np.testing.assert_allclose([truth['x'][0], truth['y'][0]], start[:2], atol=0.05)
    assert read_run(files.metadata)['start_pose'] == list(start)
    origin = dataclasses.replace(config, driver=DriverConfig(profile='low'))
    assert start_pose(origin, World.from_config(origin)) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match='driver start'):
        DriverConfig(start='anywhere')
