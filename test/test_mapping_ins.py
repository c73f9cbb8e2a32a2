"""INS track (frames, interpolation, smoothing, reasons), INS deskew and the INS pose sources."""

from helpers import mapping_scenes as ms
import numpy as np
import pytest

from piaug_nav.core.mapping import transforms as tf
from piaug_nav.core.mapping.ins import (deskew, InsConfig, InsSample, InsTrack, rotation_exp,
                                        vehicle_sample)
from piaug_nav.core.mapping.odometry import (InsOdometry, LidarOdometry, OdometryConfig,
                                             Registered, Skipped)
from piaug_nav.core.mapping.pipeline import CostmapNodeConfig, CostmapPipeline

MOUNT = tf.make_pose(translation=(1.2, 0.0, 2.0))
SCENE = ms.Scene(boxes=ms.ring_of_boxes(30, 8.0, top=3.0) + ms.ring_of_boxes(40, 16.0, seed=2))
V, W = 5.0, 0.5  # m/s forward, rad/s left: a circle of radius 10 m
START = ms.pose(3.0, -2.0, 0.5, 0.4)


def arc(t: float) -> np.ndarray:
    """Return the vehicle pose after ``t`` s of the constant body twist (V, 0, 0), (0, 0, W)."""
    return START @ ms.pose(V / W * np.sin(W * t), V / W * (1 - np.cos(W * t)), 0.0, W * t)


def track(t0=9.7, t1=10.3, rate=50.0, config=InsConfig(), pose=arc, stamp0=10.0):
    out = InsTrack(config)
    for t in np.arange(t0, t1 + 1e-9, 1.0 / rate):
        assert out.add(InsSample(t, pose(t - stamp0), np.array([V, 0.0, 0.0]),
                                 np.array([0.0, 0.0, W]))) == ''
    return out


def _sweep(stamp0=10.0):
    """Return a skewed sweep of the moving lidar (points, times after 10 s) and its truth."""
    points, times = ms.scan(SCENE, lambda t: arc(t) @ MOUNT, azimuths=900)
    world = np.concatenate([tf.transform_points(arc(t) @ MOUNT, points[times == t])
                            for t in np.unique(times)])
    order = np.concatenate([np.flatnonzero(times == t) for t in np.unique(times)])
    truth = np.empty_like(world)
    truth[order] = world
    return points, times, truth


def test_vehicle_sample_rotates_the_child_frame():
    q = tf.matrix_to_quaternion(tf.rot_z(0.3))
    s = vehicle_sample(1.0, [1.0, 2.0, 3.0], q, [0.0, 2.0, 0.0], [0.0, 0.0, 0.1],
                       heading_offset=np.pi / 2)
    np.testing.assert_allclose(s.pose[:3, :3], tf.rot_z(0.3 + np.pi / 2), atol=1e-12)
    np.testing.assert_allclose(s.pose[:3, 3], [1.0, 2.0, 3.0])
    # v_b = Rz(h)^T v_c: moving along the child's y is moving forward
    np.testing.assert_allclose(s.linear, [2.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.angular, [0.0, 0.0, 0.1], atol=1e-12)


def test_rotation_exp_matches_rot_z_and_is_batched():
    rot = rotation_exp(np.array([[0.0, 0.0, 0.7], [0.0, 0.0, 0.0], [0.0, 0.0, 1e-12]]))
    np.testing.assert_allclose(rot[0], tf.rot_z(0.7), atol=1e-12)
    np.testing.assert_allclose(rot[1], np.eye(3))
    np.testing.assert_allclose(rot[2], np.eye(3), atol=1e-11)


def test_poses_between_samples_and_just_past_the_newest():
    ins = track(config=InsConfig(smoothing=0.0))
    for t in (10.0, 10.01, 10.137, 10.3):  # on, between and at the last sample
        # linear between samples: the arc's sagitta over 20 ms is V^2 dt^2 / (8 R) = 0.13 mm
        np.testing.assert_allclose(ins.pose_at(t).value, arc(t - 10.0), atol=2e-4)
    ahead = ins.pose_at(10.33).value  # 30 ms past: the newest twist, held
    np.testing.assert_allclose(ahead, arc(0.33), atol=1e-3)
    motion = ins.motion(10.0, 10.1).value
    np.testing.assert_allclose(motion, tf.invert(arc(0.0)) @ arc(0.1), atol=1e-4)


@pytest.mark.parametrize('t, words', [
    (9.0, 'no INS odometry before 9.000 s'),
    (10.4, 'the newest INS odometry is 0.100 s older than the sweep'),
])
def test_out_of_range_times_give_a_reason(t, words):
    found = track().pose_at(t)
    assert found.value is None and words in found.reason


def test_gap_and_bad_samples_are_reported():
    ins = InsTrack(InsConfig(max_gap=0.1))
    assert 'no INS odometry received yet' in ins.pose_at(0.0).reason
    twist = np.zeros(3)
    assert ins.add(InsSample(1.0, np.eye(4), twist, twist)) == ''
    assert ins.add(InsSample(1.5, np.eye(4), twist, twist)) == ''
    assert '0.500 s gap' in ins.pose_at(1.2).reason
    assert 'not newer' in ins.add(InsSample(1.5, np.eye(4), twist, twist))
    bad = np.eye(4)
    bad[0, 3] = np.nan
    assert ins.add(InsSample(2.0, bad, twist, twist)) == 'non-finite INS odometry'
    assert 'invalid orientation' in ins.add(InsSample(2.0, 2 * np.eye(4), twist, twist))
    assert len(ins.samples) == 2
    assert ins.add(InsSample(-5.0, np.eye(4), twist, twist)) == ''  # the clock jumped back
    assert [s.stamp for s in ins.samples] == [-5.0]


def test_history_is_bounded():
    ins = track(t0=0.0, t1=10.0, config=InsConfig(history=1.0))
    assert ins.samples[0].stamp >= 9.0 - 1e-9 and len(ins.samples) <= 51


def test_a_waiting_sweep_goes_when_it_can_be_interpolated():
    """A sweep ending after the newest sample waits for the next (``interpolate``, default).

    Even where extrapolation would be allowed; without ``interpolate`` the window goes.
    """
    ins = track(t0=9.7, t1=10.0)  # newest n ~ 10 s; max_extrapolation 0.05, sweep_wait 0.25
    n = ins.newest
    assert ins.ready(n) and not ins.ready(n + 0.01) and ins.worth_waiting(n + 0.01)
    assert ins.worth_waiting(n + 0.29) and not ins.worth_waiting(n + 0.31)
    assert not ins.worth_waiting(n)
    old = track(t0=9.7, t1=10.0, config=InsConfig(interpolate=False))
    assert old.ready(n + 0.04) and not old.ready(n + 0.06)
    assert not old.worth_waiting(n + 0.04) and old.worth_waiting(n + 0.06)
    assert old.worth_waiting(n + 0.29) and not old.worth_waiting(n + 0.31)


def test_smoothing_keeps_consistent_motion_and_removes_white_noise():
    exact = track(t0=0.0, t1=4.0, config=InsConfig(smoothing=0.2))
    for t in (1.0, 2.5, 3.99):
        np.testing.assert_allclose(exact.pose_at(t).value, arc(t - 10.0), atol=2e-3)
    rng = np.random.default_rng(0)

    def noisy(t):
        rot = rotation_exp(rng.normal(0.0, 0.003, 3))
        return tf.make_pose(rot, rng.normal(0.0, 0.02, 3)) @ arc(t)

    raw, smooth = [track(t0=0.0, t1=4.0, config=InsConfig(smoothing=s), pose=noisy)
                   for s in (0.0, 0.2)]
    errors = {}
    for name, ins in (('raw', raw), ('smooth', smooth)):
        t = np.arange(1.0, 4.0, 0.02)
        true = np.stack([arc(x - 10.0)[:3, 3] for x in t])
        errors[name] = np.linalg.norm(ins.poses_at(t).value[:, :3, 3] - true, axis=1)
    assert errors['smooth'].std() < 0.5 * errors['raw'].std()


def test_deskew_moves_every_point_to_the_reference_time():
    points, times, truth = _sweep()
    ins = track(config=InsConfig(smoothing=0.0))
    end = 10.0 + float(times.max())
    moved = deskew(ins, points.astype(float), 10.0 + times, MOUNT, end).value
    np.testing.assert_allclose(tf.transform_points(arc(end - 10.0) @ MOUNT, moved), truth,
                               atol=2e-3)
    assert 'no INS odometry before' in deskew(ins, points, 9.0 + times, MOUNT, end).reason


def test_ins_odometry_places_a_skewed_sweep():
    points, times, truth = _sweep()
    odo = InsOdometry(OdometryConfig(max_range=60.0), MOUNT, track())
    out = odo.register(points, times, 10.0)
    assert isinstance(out, Registered) and out.deskewed and out.note == ''
    assert out.stamp == pytest.approx(10.0 + times.max())
    np.testing.assert_allclose(out.vehicle_pose, arc(times.max()), atol=2e-3)
    far = np.linalg.norm(points, axis=1) >= 2.5
    np.testing.assert_allclose(out.points, truth[far], atol=0.01)
    rigid = InsOdometry(OdometryConfig(max_range=60.0), MOUNT,
                        track(config=InsConfig(deskew=False))).register(points, times, 10.0)
    assert not rigid.deskewed and rigid.stamp == pytest.approx(10.0 + times.max() / 2)
    assert np.abs(rigid.points - truth[far]).max() > 0.2  # 0.5 m of travel in the sweep
    late = InsOdometry(OdometryConfig(max_range=60.0), MOUNT, track()).register(
        points, times, 20.0)
    assert isinstance(late, Skipped) and late.kind == 'no ins'
    assert 'no INS pose for the sweep' in late.reason


def _static_sweep(vehicle):
    return ms.static_scan(SCENE, vehicle @ MOUNT, azimuths=900)


def test_kiss_ins_prior_anchors_at_the_first_ins_pose():
    here = ms.pose(50.0, -20.0, 3.0, 1.0)
    ins = track(t0=9.5, t1=10.5, config=InsConfig(smoothing=0.0), pose=lambda t: here)
    odo = LidarOdometry(OdometryConfig(max_range=60.0, voxel_size=0.5), MOUNT,
                        ms.pose(1.0, 2.0), ins)
    points, times = _static_sweep(np.eye(4))  # the scene, seen from the vehicle
    for k in range(2):
        out = odo.register(points, times, 10.0 + 0.1 * k)
        assert isinstance(out, Registered) and out.note == '', out
    np.testing.assert_allclose(out.vehicle_pose, here, atol=2e-3)
    np.testing.assert_allclose(out.points, tf.transform_points(
        here @ MOUNT, points[np.linalg.norm(points, axis=1) >= 2.5]), atol=0.02)


def test_kiss_ins_prior_waits_then_falls_back():
    ins = InsTrack(InsConfig(wait=0.25))
    odo = LidarOdometry(OdometryConfig(max_range=60.0, voxel_size=0.5), MOUNT, ms.pose(1.0, 2.0),
                        ins)
    points, times = _static_sweep(np.eye(4))
    waiting = [odo.register(points, times, 10.0 + 0.1 * k) for k in range(3)]
    assert all(isinstance(w, Skipped) and w.kind == 'no ins' for w in waiting)
    assert 'waiting for the INS odometry' in waiting[0].reason
    started = odo.register(points, times, 10.3)
    assert isinstance(started, Registered) and 'started at initial_pose' in started.note
    np.testing.assert_allclose(started.vehicle_pose, ms.pose(1.0, 2.0), atol=1e-9)
    later = odo.register(points, times, 10.4)
    assert 'constant-velocity model' in later.note


def test_ins_prior_carries_a_jump_the_constant_velocity_model_misses():
    """A 6 m, 0.6 rad jump between two sweeps: KISS-ICP alone stays put, the prior follows."""
    jump = ms.pose(6.0, 1.0, 0.0, 0.6)
    cfg = OdometryConfig(max_range=60.0, voxel_size=0.5, initial_threshold=0.5)
    alone = LidarOdometry(cfg, MOUNT)
    ins = InsTrack(InsConfig(smoothing=0.0, max_gap=1.0))
    twist = np.zeros(3)
    for t, pose in ((9.9, np.eye(4)), (10.05, np.eye(4)), (10.15, np.eye(4)), (10.6, jump),
                    (10.7, jump)):
        ins.add(InsSample(t, pose, twist, twist))
    prior = LidarOdometry(cfg, MOUNT, None, ins)
    results = {}
    for name, odo in (('alone', alone), ('prior', prior)):
        odo.register(*_static_sweep(np.eye(4)), stamp=10.0)
        results[name] = odo.register(*_static_sweep(jump), stamp=10.6)
    # ICP against a one-sweep map, seen from 6 m away, ends within decimetres of the prior
    off = tf.invert(jump) @ results['prior'].vehicle_pose
    assert np.linalg.norm(off[:3, 3]) < 0.2 and abs(tf.yaw_of(off)) < np.radians(1.0)
    assert np.linalg.norm(results['alone'].vehicle_pose[:3, 3] - jump[:3, 3]) > 3.0


def test_registrations_far_from_the_ins_prediction_are_rejected():
    """The INS claims a 1 m move the lidar does not see: the gate keeps the INS, no gate not."""
    moved, twist = ms.pose(1.0, 0.0, 0.0), np.zeros(3)
    points, times = _static_sweep(np.eye(4))
    for gate, expected in ((0.2, moved), (0.0, np.eye(4))):
        ins = InsTrack(InsConfig(smoothing=0.0, max_gap=1.0, max_correction=gate))
        for t, pose in ((9.9, np.eye(4)), (10.05, np.eye(4)), (10.15, np.eye(4)), (10.6, moved),
                        (10.7, moved)):
            ins.add(InsSample(t, pose, twist, twist))
        odo = LidarOdometry(OdometryConfig(max_range=60.0, voxel_size=0.5), MOUNT, None, ins)
        odo.register(points, times, 10.0)
        out = odo.register(points, times, 10.6)
        np.testing.assert_allclose(out.vehicle_pose, expected, atol=0.05)
        assert ('rejected, INS-predicted pose used' in out.note) == (gate > 0), out.note


def test_pipeline_feeds_the_ins_and_checks_the_pose_source():
    pipeline = CostmapPipeline(CostmapNodeConfig(pose_source='ins'))
    points, times = _static_sweep(np.eye(4))
    assert pipeline.process(points, times, 10.0).kind == 'no ins'
    twist = np.zeros(3)
    for t in np.arange(9.9, 10.2, 0.02):
        assert pipeline.add_ins(InsSample(t, np.eye(4), twist, twist)) == ''
    registered, costmap = pipeline.process(points, times, 10.0)
    np.testing.assert_allclose(registered.vehicle_pose, np.eye(4), atol=1e-9)
    assert (costmap.cells == 100).any()
    assert CostmapPipeline(CostmapNodeConfig()).add_ins(InsSample(1.0, np.eye(4), twist,
                                                                  twist)) == ''
    with pytest.raises(ValueError, match='pose_source must be one of'):
        CostmapNodeConfig(pose_source='gps')
