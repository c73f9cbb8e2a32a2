"""Sensor models against geometry the test computes by hand (piaug_nav.core.sim sensors)."""

import dataclasses
import math

import numpy as np
import pytest

from piaug_nav.core.geometry import quaternion_to_yaw
from piaug_nav.core.sim.config import CameraSimConfig, LidarSimConfig, OdomSimConfig, SimConfig
from piaug_nav.core.sim.config import WorldConfig
from piaug_nav.core.sim.messages import (CameraImage, ImuData, LidarScan, OdometryData,
                                         SteerPosition)
from piaug_nav.core.sim.sensors import talon_to_delta
from piaug_nav.core.sim.simulator import Simulator
from piaug_nav.core.sim.world import ROCK, TREE, World

FLAT = WorldConfig(size=120.0)


def _config(**overrides):
    return dataclasses.replace(SimConfig(world=FLAT, seed=4), **overrides)


def _collect(sim, steps, throttle=0.0, steer=0.0):
    out = []
    for _ in range(steps):
        out += sim.step(throttle, steer).messages
    return out


def _of(messages, kind):
    return [m for m in messages if isinstance(m.data, kind)]


def _lidar_world_points(config, message):
    """Lidar points in the world for a vehicle at rest at the origin, yaw 0, flat ground."""
    pts = message.data.points
    rig = config.lidar_rig
    return np.column_stack([pts['x'] + rig.x, pts['y'] + rig.y, pts['z'] + rig.z])


def test_flat_ground_at_a_known_height_gives_lidar_points_at_that_height():
    config = _config(camera=CameraSimConfig(enabled=False))
    sim = Simulator(config, World.flat(FLAT, height=3.7))
    scan = _of(_collect(sim, 2), LidarScan)[0]
    world = _lidar_world_points(config, scan) + [0.0, 0.0, 3.7]
    assert len(world) > 0.9 * 0.98 * 18 * config.lidar.azimuth_steps  # ~18 beams reach 100 m
    assert np.abs(world[:, 2] - 3.7).max() < 0.05  # range noise 2 cm along the beam
    assert set(np.unique(scan.data.points['ring'])) <= set(range(32))
    t = scan.data.points['time']
    assert t.min() >= 0.0 and t.max() < 0.1 and np.all(np.diff(t) >= 0)


def test_a_tree_appears_in_the_lidar_cloud_where_it_stands_and_shadows_the_ground():
    config = _config(camera=CameraSimConfig(enabled=False),
                     lidar=LidarSimConfig(dropout=0.0))
    centre = np.array([12.0, 3.0])
    world = World.flat(FLAT).with_obstacles([TREE], [centre], [0.4], [6.0], [2.0])
    scan = _of(_collect(Simulator(config, world), 2), LidarScan)[0]
    p = _lidar_world_points(config, scan)
    on_trunk = (np.abs(np.hypot(*(p[:, :2] - centre).T) - 0.4) < 0.06) & (p[:, 2] > 0.2) \
        & (p[:, 2] < 5.0)
    assert on_trunk.sum() >= 20
    origin = np.array([config.lidar_rig.x, config.lidar_rig.y])
    rel = p[:, :2] - origin
    bearing = math.atan2(*(centre - origin)[::-1])
    dist = np.hypot(*(centre - origin))
    behind = (np.abs(np.arctan2(rel[:, 1], rel[:, 0]) - bearing) < 0.5 * 0.4 / dist) \
        & (np.hypot(rel[:, 0], rel[:, 1]) > dist + 0.5)
    assert not (behind & (p[:, 2] < 0.05)).any()  # no ground seen through the trunk
    assert ((~behind) & (p[:, 2] < 0.05)).sum() > 1000


def _render(world, config):
    sim = Simulator(config, world)
    return _of(_collect(sim, 2), CameraImage)[0].data


def _project(config, point):
    """Pixel (u, v) of a vehicle-frame point (the vehicle is at the origin, yaw 0)."""
    rig = config.camera_rig
    optical = rig.rotation_vehicle_from_optical().T @ (np.asarray(point) - rig.position())
    uvw = rig.intrinsics() @ optical
    return uvw[:2] / uvw[2]


def test_an_obstacle_appears_in_the_camera_image_where_geometry_says():
    config = _config(lidar=LidarSimConfig(enabled=False),
                     camera=CameraSimConfig(pixel_noise=0.0))
    flat = World.flat(FLAT)
    centre = [15.0, -2.0]
    tree = flat.with_obstacles([TREE], [centre], [0.5], [6.0], [2.0])
    bare, seen = _render(flat, config), _render(tree, config)
    assert seen.image.shape == (136, 256, 3) and seen.image.dtype == np.uint8
    changed = np.abs(seen.image.astype(int) - bare.image.astype(int)).sum(-1) > 40
    u, v = _project(config, [centre[0], centre[1], 1.0])
    rows, cols = np.nonzero(changed)
    band = np.abs(rows - v) < 3
    assert band.sum() > 3 and abs(np.median(cols[band]) - u) < 2.0
    left, _ = _project(config, [centre[0], centre[1] + 0.5, 1.0])
    right, _ = _project(config, [centre[0], centre[1] - 0.5, 1.0])
    assert np.all((cols[band] > left - 2) & (cols[band] < right + 2))


def test_camera_draws_the_nearer_obstacle_in_front():
    """A trunk at 8 m hides a big rock at 20 m behind it: the pixel shows bark, not stone."""
    config = _config(lidar=LidarSimConfig(enabled=False),
                     camera=CameraSimConfig(pixel_noise=0.0))
    flat = World.flat(FLAT)
    rock_only = flat.with_obstacles([ROCK], [[20.0, 0.0]], [2.0], [1.4], [0.0])
    scene = flat.with_obstacles([TREE, ROCK], [[8.0, 0.0], [20.0, 0.0]], [0.3, 2.0],
                                [6.0, 1.4], [2.0, 0.0])
    u, v = (int(round(c)) for c in _project(config, [7.7, 0.0, 1.5]))
    behind = _render(rock_only, config).image[v, u].astype(float)
    front = _render(scene, config).image[v, u].astype(float)
    assert behind[0] / behind[2] < 1.15  # grey stone when alone
    assert front[0] / front[2] > 1.3  # brown bark in front of it


def test_steering_feedback_converts_back_to_the_true_wheel_angle():
    config = _config(lidar=LidarSimConfig(enabled=False), camera=CameraSimConfig(enabled=False))
    sim = Simulator(config, World.flat(FLAT))
    messages = []
    for k in range(60):
        messages += sim.step(0.3, math.sin(0.2 * k)).messages
    truth = sim.truth()
    feedback = _of(messages, SteerPosition)
    assert len(feedback) == 60  # 20 Hz for 3 s
    stamps = (np.array([m.stamp_ns for m in feedback]) - sim.start_ns) * 1e-9
    true = np.interp(stamps, truth['t'], truth['delta'])
    measured = talon_to_delta(np.array([m.data.position for m in feedback]))
    noise = config.steer_feedback.noise * abs(talon_to_delta(1.0))
    assert np.abs(measured - true).max() < 5 * noise
    assert np.ptp(true) > 0.3  # the wheels did move


def test_imu_at_rest_feels_gravity_up_and_no_rotation():
    config = _config(lidar=LidarSimConfig(enabled=False), camera=CameraSimConfig(enabled=False))
    sim = Simulator(config, World.flat(FLAT))
    imu = _of(_collect(sim, 20), ImuData)
    assert len(imu) == 200
    stamps = np.array([m.stamp_ns for m in imu])
    assert np.all(np.diff(stamps) == 5_000_000)
    accel = np.mean([m.data.linear_acceleration for m in imu], axis=0)
    gyro = np.mean([m.data.angular_velocity for m in imu], axis=0)
    assert accel == pytest.approx([0.0, 0.0, 9.81], abs=0.25)
    assert np.abs(gyro).max() < 0.01


def test_odometry_heading_offset_follows_the_tartandrive_convention():
    base = _config(lidar=LidarSimConfig(enabled=False), camera=CameraSimConfig(enabled=False))
    shifted = dataclasses.replace(base, odom=OdomSimConfig(heading_offset=math.pi / 2))
    last = {}
    for name, config in (('plain', base), ('td', shifted)):
        sim = Simulator(config, World.flat(FLAT), start=(0.0, 0.0, 0.3))
        odom = _of(_collect(sim, 60, throttle=0.5), OdometryData)
        assert len(odom) == 150
        last[name] = odom[-1].data
    plain, td = last['plain'], last['td']
    assert plain.child_frame_id == 'vehicle' and plain.frame_id == 'odom'
    assert quaternion_to_yaw(plain.quaternion) == pytest.approx(0.3, abs=0.02)
    assert quaternion_to_yaw(td.quaternion) == pytest.approx(0.3 - math.pi / 2, abs=0.02)
    assert plain.linear[0] > 1.0 and abs(plain.linear[1]) < 0.2
    assert td.linear[1] == pytest.approx(plain.linear[0], abs=0.2) and abs(td.linear[0]) < 0.2
