"""Lidar odometry wrapper: frames, deskew switch and stamps, bad sweeps skipped with a reason."""

from helpers import mapping_scenes as ms
import numpy as np
import pytest

from piaug_nav.core.mapping import transforms as tf
from piaug_nav.core.mapping.odometry import LidarOdometry, OdometryConfig, Registered, Skipped

MOUNT = tf.make_pose(translation=(1.2, 0.0, 2.0))
SCENE = ms.Scene(boxes=ms.ring_of_boxes(30, 8.0, top=3.0) + ms.ring_of_boxes(40, 16.0, seed=2))


def _odometry(deskew=True, **kw):
    return LidarOdometry(OdometryConfig(max_range=60.0, voxel_size=0.5, deskew=deskew, **kw),
                         MOUNT)


def _sweep(vehicle=np.eye(4), azimuths=900):
    return ms.static_scan(SCENE, vehicle @ MOUNT, azimuths=azimuths)


def test_static_sweeps_give_the_mount_and_world_points():
    odo = _odometry()
    points, times = _sweep()
    for k in range(3):
        out = odo.register(points, times, stamp=10.0 + 0.1 * k)
        assert isinstance(out, Registered), out
    np.testing.assert_allclose(out.vehicle_pose, np.eye(4), atol=2e-3)
    np.testing.assert_allclose(out.sensor_pose, MOUNT, atol=2e-3)
    # Registered points are in the odom frame = the vehicle frame at the first sweep = world.
    world = ms.sensor_to_world(points.astype(float), MOUNT)
    far = np.linalg.norm(points, axis=1) >= 2.5
    assert len(out.points) == far.sum() and out.dropped == len(points) - far.sum()
    np.testing.assert_allclose(out.points, world[far], atol=0.02)


def test_initial_pose_places_the_odom_frame():
    start = ms.pose(10.0, 5.0, 1.0, np.pi / 2)
    odo = LidarOdometry(OdometryConfig(max_range=60.0, voxel_size=0.5), MOUNT, start)
    points, times = _sweep()
    out = odo.register(points, times)
    np.testing.assert_allclose(out.vehicle_pose, start, atol=1e-9)
    far = np.linalg.norm(points, axis=1) >= 2.5
    expected = tf.transform_points(start @ MOUNT, points[far])  # lidar x -> odom +y
    np.testing.assert_allclose(out.points, expected, atol=1e-6)


def test_deskew_uses_times_only_when_usable():
    points, times = _sweep()
    out = _odometry().register(points, times, stamp=5.0)
    assert out.deskewed and out.stamp == pytest.approx(5.0 + times.max())
    out = _odometry().register(points, None, stamp=5.0)
    assert not out.deskewed and out.stamp == 5.0
    out = _odometry(deskew=False).register(points, times, stamp=5.0)  # the sweep's middle
    assert not out.deskewed and out.stamp == pytest.approx(5.0 + times.max() / 2)
    out = _odometry().register(points, np.zeros(len(points)), stamp=5.0)  # no spread
    assert not out.deskewed
    bad = times.copy()
    bad[3] = np.nan
    assert not _odometry().register(points, bad, stamp=5.0).deskewed
    assert not _odometry(deskew=False).register(points, times, stamp=5.0).deskewed


@pytest.mark.parametrize('points, kind, reason', [
    (np.zeros((0, 3)), 'empty', 'only 0 of 0 points'),
    (np.full((5000, 3), np.nan), 'non-finite', 'only 0 of 5000 points'),
    (np.tile([5.0, 0.0, 0.0], (50, 1)), 'too few', 'only 50 of 50 points'),
    (np.tile([0.5, 0.0, 0.0], (500, 1)), 'too few', 'only 0 of 500 points'),  # < min_range
    (np.zeros((10, 2)), 'shape', 'points must be (N, 3)'),
])
def test_bad_sweeps_are_skipped_with_a_reason(points, kind, reason):
    out = _odometry().register(points, None, stamp=3.0)
    assert isinstance(out, Skipped) and out.stamp == 3.0 and out.kind == kind, out
    assert reason in out.reason


def test_nan_laden_sweep_registers_without_its_nans():
    odo = _odometry()
    points, times = _sweep()
    odo.register(points, times)
    noisy = points.copy()
    rng = np.random.default_rng(0)
    nan_rows = rng.choice(len(points), len(points) // 3, replace=False)
    noisy[nan_rows, rng.integers(0, 3, len(nan_rows))] = np.nan
    out = odo.register(noisy, times)
    assert isinstance(out, Registered) and np.isfinite(out.points).all()
    assert out.dropped >= len(nan_rows)
    np.testing.assert_allclose(out.vehicle_pose, np.eye(4), atol=0.02)


def test_body_twist_of_a_known_motion():
    a, b = ms.pose(1.0, 2.0, 0.0, 0.3), ms.pose(1.0, 2.0, 0.0, 0.3) @ ms.pose(0.5, 0.0, 0.0, 0.1)
    linear, angular = tf.body_twist(a, b, 0.1)
    np.testing.assert_allclose(angular, [0.0, 0.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(linear), 5.0, atol=1e-9)
    q = tf.matrix_to_quaternion(b[:3, :3])
    np.testing.assert_allclose(tf.quaternion_to_matrix(q), b[:3, :3], atol=1e-12)
