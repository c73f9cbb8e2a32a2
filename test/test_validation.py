"""The ROS-free input checks (piaug_nav.core.validation) and the conversions that use them."""

import math

from helpers import hostile
from hypothesis import given, settings
import numpy as np
import pytest

from piaug_nav.core import validation
from piaug_nav.core.validation import InputLimits, InvalidInput, ReasonLog
from piaug_nav.ros import msgs
from piaug_nav.ros.common import contained

LIMITS = InputLimits()
NOW = 1.7e9


def test_hand_computed_cases():
    q = validation.unit_quaternion('odometry', [0, 0, 0, 1.02], 0.05)
    np.testing.assert_allclose(q, [0, 0, 0, 1.0])  # 2 % off: normalised
    with pytest.raises(InvalidInput, match='not a unit quaternion'):
        validation.unit_quaternion('odometry', [0, 0, 0, 1.4], 0.05)
    assert validation.steering(450.0) == 450.0
    with pytest.raises(InvalidInput, match='Talon range'):
        validation.steering(450.5)
    assert validation.resolution('costmap', 0.02, LIMITS) == 0.02
    with pytest.raises(InvalidInput, match='resolution out of range'):
        validation.resolution('costmap', 1e-4, LIMITS)
    with pytest.raises(InvalidInput, match='stamp in the future'):
        validation.stamp('odometry', NOW + 0.6, NOW)
    assert validation.stamp('odometry', NOW + 0.4, NOW) == NOW + 0.4
    with pytest.raises(InvalidInput, match='too large'):
        validation.grid_size('costmap', 2001, 2000, LIMITS)  # 4.002e6 > 4e6 cells


@pytest.mark.parametrize('field, value, reason', [
    ('position', [0.0, 1e6, 0.0], 'odometry position implausible'),  # y, not only x
    ('position', [0.0, 0.0, -1e6], 'odometry position implausible'),
    ('position', [math.nan, 0.0, 0.0], 'odometry position non-finite'),
    ('linear', [0.0, 41.0, 0.0], 'odometry speed implausible'),  # 41 > 40 m/s, sideways
    ('linear', [0.0, 0.0, math.inf], 'odometry twist non-finite'),
    ('angular', [0.0, 0.0, -10.5], 'odometry angular rate implausible'),
    ('quaternion', [0.0, 0.0, 0.0, 0.9], 'not a unit quaternion'),  # 10 % short
])
def test_each_odometry_reason_by_hand(field, value, reason):
    sample = {'position': [1.0, 2.0, 0.0], 'quaternion': [0.0, 0.0, 0.0, 1.0],
              'linear': [3.0, 0.0, 0.0], 'angular': [0.0, 0.0, 0.2]}
    validation.odometry(**sample)  # the valid sample passes
    with pytest.raises(InvalidInput, match=reason):
        validation.odometry(**{**sample, field: value})
    assert validation.odometry(**{**sample, 'linear': [0.0, 39.9, 0.0]}) is not None


def test_steering_stamps_and_planar_origins_by_hand():
    assert validation.steering(-450.0) == -450.0
    with pytest.raises(InvalidInput, match='Talon range'):
        validation.steering(-451.0)  # the magnitude, both signs
    with pytest.raises(InvalidInput, match='steering non-finite'):
        validation.steering(math.nan)
    with pytest.raises(InvalidInput, match='odometry stamp non-finite'):
        validation.stamp('odometry', math.nan, NOW)
    assert validation.stamp('odometry', NOW - 1e6, NOW) == NOW - 1e6  # old: the watchdog's
    s = math.sin(0.02 / 2)  # a 0.02 rad tilt about x, or about y: either is not planar
    for tilted in ([s, 0.0, 0.0, math.cos(0.01)], [0.0, s, 0.0, math.cos(0.01)]):
        with pytest.raises(InvalidInput, match='orientation not planar'):
            validation.planar_quaternion('costmap', tilted, LIMITS)
    yaw = validation.planar_quaternion('costmap', [0.0, 0.0, math.sin(0.5), math.cos(0.5)],
                                       LIMITS)
    np.testing.assert_allclose(yaw, [0.0, 0.0, math.sin(0.5), math.cos(0.5)])


def test_jump_check_measures_the_time_either_way():
    jumps = validation.JumpCheck(LIMITS)  # 5 m + 40 m/s * |dt|
    jumps(1.0, [0, 0, 0])
    jumps(0.9, [8.9, 0, 0])  # a stamp 0.1 s earlier (reordered): |dt| = 0.1 s allows 9 m
    with pytest.raises(InvalidInput, match='position jump'):
        jumps(0.9, [18.0, 0, 0])  # 9.1 m from 8.9 at dt 0


def test_jump_check_allows_what_max_speed_allows():
    jumps = validation.JumpCheck(LIMITS)  # 5 m + 40 m/s * dt
    jumps(0.0, [0, 0, 0])
    jumps(0.1, [8.9, 0, 0])  # 8.9 <= 5 + 4
    with pytest.raises(InvalidInput, match='jump'):
        jumps(0.2, [18.0, 0, 0])  # 9.1 > 9
    jumps(10.0, [300.0, 0, 0])  # after a 9.9 s gap, 291 m <= 401 m
    assert jumps.last[0] == 10.0


def test_jump_check_takes_a_relocation_that_holds_for_a_second():
    """A stray first sample 9e4 m away used to lock the odometry out for 2250 s."""
    jumps = validation.JumpCheck(LIMITS)
    assert jumps(0.0, [9e4, 0, 0]) is None  # the stray one became the reference
    for i in range(1, 51):  # the true track at the origin, 50 Hz: rejected for 1 s
        with pytest.raises(InvalidInput, match='jump'):
            jumps(0.02 * i, [0.01 * i, 0, 0])
    assert jumps(1.02, [0.51, 0, 0]) is True  # 1 s of it, consistent: the new reference
    assert jumps.last[0] == 1.02 and jumps(1.04, [0.52, 0, 0]) is None
    # a track that is not self-consistent never relocates: every sample starts it anew
    flicker = validation.JumpCheck(LIMITS)
    flicker(0.0, [0, 0, 0])
    for i in range(1, 100):
        with pytest.raises(InvalidInput, match='jump'):
            flicker(0.02 * i, [1e4 * (1 + i % 2), 0, 0])
    flicker.reset()
    assert flicker(2.0, [5e4, 0, 0]) is None and flicker.last[0] == 2.0


def test_grid_checks_take_float32_fields_and_reject_absurd_origins():
    res = float(np.float32(0.02))  # the message field: 0.0199999996
    assert validation.resolution('costmap', res, LIMITS) == res
    with pytest.raises(InvalidInput, match='resolution out of range'):
        validation.resolution('costmap', 0.0199, LIMITS)
    q = [0.0, 0.0, 0.0, 1.0]
    validation.costmap(10, 10, 100, 0.2, [-50.0, 20.0, 0.0], q)
    for origin in ([1e6, 1e6, 0.0], [-3e38, 0.0, 0.0]):
        with pytest.raises(InvalidInput, match='costmap origin implausible'):
            validation.costmap(10, 10, 100, 0.2, origin, q)
        with pytest.raises(InvalidInput, match='local maps origin implausible'):
            validation.local_maps(10, 10, (300, 400, 100), 0.2, origin, q)


def test_reason_log_counts_every_reason_and_throttles_each_alone():
    clock = [0.0]
    log = ReasonLog(5.0, clock=lambda: clock[0])
    assert log('costmap resolution out of range') and log('odometry speed implausible')
    assert not log('costmap resolution out of range')  # same reason within 5 s
    clock[0] = 5.1
    assert log('costmap resolution out of range')
    assert log('image 12 bytes') and not log('image 7 bytes')  # digits masked: one reason
    assert log.counts() == {'costmap resolution out of range': 3,
                            'odometry speed implausible': 1, 'image # bytes': 2}
    assert log.total() == 6


class _Logger:
    def __init__(self):
        self.lines = []

    def error(self, text):
        self.lines.append(text)


class _Node:
    """Just what ``contained`` needs: reasons, a logger and the error hook."""

    def __init__(self):
        self.reasons, self.logger, self.errors = ReasonLog(), _Logger(), []

    def get_logger(self):
        return self.logger

    def on_callback_error(self, kind, exc):
        self.errors.append((kind, type(exc).__name__))

    @contained('odometry')
    def on_odom(self, value):
        return 1.0 / value


def test_contained_callback_logs_counts_and_returns():
    node = _Node()
    assert node.on_odom(2.0) == 0.5
    assert node.on_odom(0.0) is None and node.on_odom(0.0) is None
    assert node.errors == [('odometry', 'ZeroDivisionError')] * 2
    assert len(node.logger.lines) == 1 and 'contained' in node.logger.lines[0]
    assert node.reasons.counts() == {'odometry callback raised ZeroDivisionError': 2}


@settings(max_examples=30, deadline=None, derandomize=True)
@given(hostile.hostile_costmap(NOW, 1.0))
def test_every_hostile_costmap_is_rejected_or_stale(msg):
    try:
        grid = msgs.occupancy_grid_to_numpy(msg)
    except InvalidInput:
        return
    # accepted by the conversion: only its stamp, frame or yaw are wrong (the node's checks)
    old_or_future = not -1.0 <= msgs.stamp_to_sec(msg.header.stamp) - NOW <= 0.5
    assert old_or_future or grid.frame_id != 'odom' or abs(grid.origin_quaternion[2]) > 1e-3


@settings(max_examples=30, deadline=None, derandomize=True)
@given(hostile.hostile_odometry(NOW, 0.5))
def test_every_hostile_odometry_is_rejected_or_for_the_node_to_reject(msg):
    try:
        odom = msgs.odometry_to_numpy(msg)
    except InvalidInput:
        return
    assert abs(np.linalg.norm(odom.quaternion) - 1) < 1e-9
    stamp_bad = not -0.5 <= odom.stamp - NOW <= 0.5  # older than the 0.5 s timeout
    assert stamp_bad or odom.frame_id != 'odom' or abs(odom.position[0]) > 100  # jump


@settings(max_examples=30, deadline=None, derandomize=True)
@given(hostile.hostile_image(NOW, 1.0))
def test_every_hostile_image_is_rejected_or_stale(msg):
    try:
        msgs.image_to_rgb(msg)
    except InvalidInput:
        return
    assert not -1.0 <= msgs.stamp_to_sec(msg.header.stamp) - NOW <= 0.5


@settings(max_examples=30, deadline=None, derandomize=True)
@given(hostile.valid_image(NOW))
def test_any_listed_image_converts_to_rgb(msg):
    rgb = msgs.image_to_rgb(msg)
    assert rgb.shape == (msg.height, msg.width, 3) and rgb.dtype == np.uint8


@settings(max_examples=30, deadline=None, derandomize=True)
@given(hostile.hostile_local_maps(NOW, 1.0))
def test_every_hostile_local_maps_is_rejected_or_stale(msg):
    try:
        maps = msgs.local_maps_to_numpy(msg)
    except InvalidInput:
        return
    # converted: then stale, or in a frame the node rejects (not the odometry's 'odom')
    assert maps.frame_id != 'odom' or not -1.0 <= msgs.stamp_to_sec(msg.header.stamp) - NOW <= 0.5


@settings(max_examples=30, deadline=None, derandomize=True)
@given(hostile.hostile_cloud(1000))
def test_hostile_clouds_raise_invalid_input_or_convert(msg):
    try:
        columns = msgs.pointcloud2_to_arrays(msg, ('x', 'y', 'z'), InputLimits(max_points=1000))
    except InvalidInput:
        return
    assert len(columns['x']) == msg.width * msg.height <= 1000


def test_wide_camera_images_colour_points():
    """A 2048 px image (wider than the rig's 1024) gives intrinsics, not an error."""
    from piaug_nav.core.mapping.local_maps import colour_points
    image = np.full((1088, 2048, 3), 7, np.uint8)
    colours = colour_points(np.array([[10.0, 0.0, 0.0]]), image)
    assert colours.shape == (1, 3) and (colours[0] == 7).all()
    assert math.isfinite(colours[0, 0])
