"""The conventions detectors (data/conventions.py): hand-computable drives and properties."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from piaug_nav.core.config import build, load_config
from piaug_nav.core.data import conventions as conv
from piaug_nav.core.data.config import ExtractConfig
from piaug_nav.core.errors import ConfigError


def _quat(yaw):
    yaw = np.asarray(yaw, float)
    return np.stack([0 * yaw, 0 * yaw, np.sin(yaw / 2), np.cos(yaw / 2)], axis=-1)


def circle(offset, frame, speed=3.0, radius=10.0, duration=8.0, rate=50.0, yaw0=0.3):
    """Return a drive on a circle: heading = travel direction, odometry yaw = heading - offset."""
    t = np.arange(0, duration, 1 / rate)
    heading = yaw0 + speed / radius * t
    centre = np.array([-radius * math.sin(yaw0), radius * math.cos(yaw0)])
    p = np.stack([centre[0] + radius * np.sin(heading), centre[1] - radius * np.cos(heading),
                  np.zeros_like(t)], axis=1)
    v_world = speed * np.stack([np.cos(heading), np.sin(heading), 0 * t], axis=1)
    yaw_c = heading - offset
    if frame == 'world':
        twist = v_world
    else:  # v_c = Rz(yaw_c)^T v_w
        c, s = np.cos(yaw_c), np.sin(yaw_c)
        twist = np.stack([c * v_world[:, 0] + s * v_world[:, 1],
                          -s * v_world[:, 0] + c * v_world[:, 1], 0 * t], axis=1)
    return t, p, _quat(yaw_c), twist


@pytest.mark.parametrize('offset', [0.0, math.pi / 2, -math.pi / 2, math.pi])
@pytest.mark.parametrize('frame', ['child', 'world'])
def test_both_conventions_are_found_on_a_circle(offset, frame):
    d = conv.detect(*circle(offset, frame))
    assert d.twist.frame == frame, d.twist.describe()
    right = d.twist.residual_child if frame == 'child' else d.twist.residual_world
    wrong = d.twist.residual_world if frame == 'child' else d.twist.residual_child
    assert right < 0.01 and wrong > 1.0  # chord vs tangent: 3 * (1 - sinc) ~ 1e-4 m/s
    assert d.heading.offset == pytest.approx(offset if offset != math.pi else math.pi)
    # the central difference over 0.2 s points along the tangent: no bias, no spread
    assert d.heading.residual < 1e-6 and d.heading.spread < 1e-6


def test_the_world_residual_of_a_child_twist_is_hand_computable():
    # straight line along world x, odometry yaw 0.5 (offset -0.5): the child twist is
    # Rz(0.5)^T (2, 0, 0); against the world velocity (2, 0, 0) it misses by 2 |2 sin(0.25)|
    t = np.arange(0, 4, 0.02)
    p = np.stack([2 * t, 0 * t, 0 * t], axis=1)
    q = _quat(np.full_like(t, 0.5))
    twist = np.tile([2 * math.cos(0.5), -2 * math.sin(0.5), 0.0], (len(t), 1))
    r = conv.detect_twist_frame(t, p, q, twist)
    assert r.frame == 'child' and r.residual_child == pytest.approx(0, abs=1e-9)
    assert r.residual_world == pytest.approx(4 * math.sin(0.25), rel=1e-9)
    h = conv.detect_heading_offset(t, p, q)
    assert h.offset is None and h.mean == pytest.approx(-0.5)  # not within 0.2 of a target
    assert 'not within 0.2 rad' in h.reason


def test_standing_still_or_heading_along_world_x_is_undecidable():
    t = np.arange(0, 5, 0.02)
    still = conv.detect(t, np.zeros((len(t), 3)), _quat(0 * t + 1.0), np.zeros((len(t), 3)))
    assert still.twist.frame is None and still.heading.offset is None
    assert 'only 0 odometry samples while moving' in still.twist.reason
    # yaw 0 all along: child and world are the same frame
    p = np.stack([3 * t, 0 * t, 0 * t], axis=1)
    same = conv.detect_twist_frame(t, p, _quat(0 * t), np.tile([3.0, 0, 0], (len(t), 1)))
    assert same.frame is None and 'about equally well' in same.reason
    assert conv.detect_heading_offset(t, p, _quat(0 * t)).offset == 0.0


def test_a_gap_is_not_differenced_across():
    t = np.concatenate([np.arange(0, 1, 0.02), np.arange(3, 4, 0.02)])
    p = np.stack([2 * t, 0 * t, 0 * t], axis=1)
    idx, v = conv.travel_velocities(t, p)
    assert len(idx) and np.allclose(v[:, 0], 2.0)  # no (6 - 2) / 2 jump across the gap
    assert not ((t[idx] > 0.9) & (t[idx] < 3.1)).any()


def test_reversing_for_a_minority_of_the_time_keeps_the_offset():
    t, p, q, twist = circle(math.pi / 2, 'world', duration=10)
    n = len(t) // 4  # the first quarter driven backwards along the same path: yaw + pi
    q[:n] = _quat(np.arctan2(q[:n, 2], q[:n, 3]) * 2 + math.pi)
    h = conv.detect_heading_offset(t, p, q)
    assert h.offset == pytest.approx(math.pi / 2) and h.spread > 0.5


@settings(max_examples=30, deadline=None)
@given(offset=st.sampled_from(conv.SNAP_TARGETS), frame=st.sampled_from(['child', 'world']),
       bias=st.floats(-0.15, 0.15), speed=st.floats(1.5, 8.0), yaw0=st.floats(-3.0, 3.0),
       noise=st.integers(0, 2 ** 31))
def test_detection_survives_a_small_bias_and_position_noise(offset, frame, bias, speed, yaw0,
                                                            noise):
    t, p, q, twist = circle(offset, frame, speed=speed, yaw0=yaw0)
    q = _quat(np.arctan2(q[:, 2], q[:, 3]) * 2 - bias)  # yaw off by a small mounting bias
    if frame == 'child':  # the twist is in the (biased) child frame
        _, _, _, twist = circle(offset + bias, frame, speed=speed, yaw0=yaw0)
    p = p + np.random.default_rng(noise).normal(0, 0.005, p.shape)
    d = conv.detect(t, p, q, twist)
    assert d.heading.offset == pytest.approx(offset)
    assert abs(float(conv.wrap(d.heading.mean - offset - bias))) < 0.02
    assert d.twist.frame == frame or (d.twist.frame is None and 'equally' in d.twist.reason)


def test_the_opposite_share_counts_the_reversed_samples_and_warns():
    t, p, q, twist = circle(math.pi / 2, 'world', duration=10)
    assert conv.detect_heading_offset(t, p, q).opposite == 0.0
    assert conv.detect_heading_offset(t, p, q).reverse_warning() == ''
    n = len(t) // 4  # the first quarter driven backwards along the same path: yaw + pi
    q[:n] = _quat(np.arctan2(q[:n, 2], q[:n, 3]) * 2 + math.pi)
    h = conv.detect_heading_offset(t, p, q)
    moving = conv._moving(t, p)[0]  # the samples the detector used
    assert h.opposite == pytest.approx(np.mean(moving < n), abs=1e-9)
    assert 'off by pi' in h.reverse_warning() and f'{h.opposite:.0%}' in h.reverse_warning()
    assert 'travelling the opposite way' in h.describe()
    # half and half: refused, and the reason says reversing
    q[:len(t) // 2] = _quat(np.arctan2(q[:len(t) // 2, 2], q[:len(t) // 2, 3]) * 2
                            + math.pi * (np.arange(len(t) // 2) >= n))
    half = conv.detect_heading_offset(t, p, q)
    assert half.offset is None and 'partly in reverse' in half.reason, half.reason


def test_a_zero_twist_matches_neither_frame_and_a_given_frame_is_contradicted():
    t, p, q, twist = circle(math.pi / 2, 'world')
    d = conv.detect(t, p, q, np.zeros_like(twist))
    assert d.twist.frame is None and 'neither frame matches' in d.twist.reason
    # both residuals are the speed itself (3 m/s): "equally well" would be the wrong reason
    assert d.twist.residual_child == pytest.approx(3.0, rel=1e-3) == d.twist.residual_world
    given = conv.Resolved('world', math.pi / 2, 'params')
    line = conv.contradiction(given, d)
    assert 'the twist read in frame world does not match the motion' in line, line
    assert 'heading offset' not in line  # the offset in force is the one the poses show


def test_a_quarter_turn_contradiction_does_not_blame_reversing():
    d = conv.detect(*circle(math.pi / 2, 'world'))
    quarter = conv.contradiction(conv.Resolved('world', 0.0, 'params'), d)
    assert 'heading offset +1.5708 rad (in force: +0.0000)' in quarter
    assert 'reverse' not in quarter
    half = conv.contradiction(conv.Resolved('world', -math.pi / 2, 'params'), d)
    assert 'in reverse' in half


def test_undecidable_lines_without_moving_samples_carry_no_nan():
    t = np.arange(0, 5, 0.02)
    still = conv.detect(t, np.zeros((len(t), 3)), _quat(0 * t + 1.0), np.zeros((len(t), 3)))
    for line in (still.twist.describe(), still.heading.describe()):
        assert 'nan' not in line and 'only 0 odometry samples' in line
    p = np.stack([3 * t, 0 * t, 0 * t], axis=1)
    straight = conv.detect_heading_offset(t, p, _quat(0 * t))
    assert straight.spread == 0.0 and '-0.000' not in straight.describe()


def test_online_detector_names_a_contradiction_on_the_window_that_decides():
    t, p, q, twist = circle(math.pi / 2, 'world')
    det = conv.OnlineDetector(conv.ConventionsConfig(heading_offset='0.0'))  # twist auto
    for i in range(len(t)):
        if det.add(t[i], p[i], q[i], twist[i]):
            break
    assert det.ready and det.resolved.twist_frame == 'world'
    assert 'heading offset +1.5708 rad (in force: +0.0000)' in det.contradiction


def test_a_world_twist_is_rotated_into_the_child_frame_in_3d():
    """Pitch 0.2 and yaw 0.7: v_c = R^T v_w and w_c = R^T w_w for both parts of the twist."""
    cp, sp, cy, sy = math.cos(0.1), math.sin(0.1), math.cos(0.35), math.sin(0.35)
    # q = Rz(0.7) * Ry(0.2) as x, y, z, w
    q = np.array([[-sy * sp, cy * sp, sy * cp, cy * cp]])
    r = conv.quaternion_matrices(q)[0]
    v_w, w_w = np.array([[1.0, 2.0, 0.5]]), np.array([[0.3, -0.2, 0.9]])
    v_c, w_c = conv.twist_to_child(q, v_w, w_w, 'world')
    np.testing.assert_allclose(v_c[0], r.T @ v_w[0], atol=1e-12)
    np.testing.assert_allclose(w_c[0], r.T @ w_w[0], atol=1e-12)
    assert abs(w_c[0, 0] - w_w[0, 0]) > 0.05  # pitch mixes the axes: not the identity
    # a quaternion 30 % too long is normalised before it rotates anything
    np.testing.assert_allclose(conv.quaternion_matrices(1.3 * q)[0], r, atol=1e-12)


def test_one_moving_sample_short_of_min_samples_is_undecidable():
    t, p, q, twist = circle(math.pi / 2, 'world', rate=50.0, duration=2.0)
    n = conv.MIN_SAMPLES
    # the longest prefix whose central differences give n - 1 moving samples, and one more
    k = max(k for k in range(3, len(t)) if len(conv._moving(t[:k], p[:k])[0]) == n - 1)
    assert len(conv._moving(t[:k + 1], p[:k + 1])[0]) == n
    d = conv.detect(t[:k], p[:k], q[:k], twist[:k])
    assert d.twist.frame is None and d.heading.offset is None
    assert f'only {n - 1} odometry samples' in d.twist.reason
    enough = conv.detect(t[:k + 1], p[:k + 1], q[:k + 1], twist[:k + 1])
    assert enough.twist.frame == 'world' and enough.heading.offset == pytest.approx(math.pi / 2)


def test_online_detector_starts_over_when_the_clock_jumps_back():
    t, p, q, twist = circle(math.pi / 2, 'world', duration=4.0)
    det = conv.OnlineDetector(conv.ConventionsConfig(), every=1_000_000)  # never decides
    for i in range(len(t)):
        det.add(1000.0 + t[i], p[i], q[i], twist[i])
    assert len(det._t) == len(t)
    det.add(10.0, p[0], q[0], twist[0])  # a replay restarted: 990 s back
    assert det._t == [10.0], 'the old window is dropped'
    det.add(9.5, p[0], q[0], twist[0])  # half a second back: out of order, skipped
    assert det._t == [10.0]


def test_online_detector_waits_then_decides_once():
    t, p, q, twist = circle(math.pi / 2, 'world')
    det = conv.OnlineDetector(conv.ConventionsConfig())
    assert not det.ready and 'waiting for moving odometry' in det.reason
    decided_at = [i for i in range(len(t)) if det.add(t[i], p[i], q[i], twist[i])]
    assert len(decided_at) == 1 and det.ready
    assert det.resolved == conv.Resolved('world', math.pi / 2, 'detected')
    assert 'residual child' in conv.log_line(det.resolved, det.detection)
    # given conventions need no data at all
    fixed = conv.OnlineDetector(conv.ConventionsConfig(twist_frame='child',
                                                       heading_offset='0.0'))
    assert fixed.ready and fixed.resolved == conv.Resolved('child', 0.0, 'params')


def _standstill_then(drive, seconds=12.0, rate=50.0):
    """Return ``drive`` (t, p, q, twist) preceded by ``seconds`` standing at its start."""
    t, p, q, twist = drive
    n = int(seconds * rate)
    return (np.concatenate([np.arange(n) / rate, t + seconds]),
            np.concatenate([np.repeat(p[:1], n, 0), p]),
            np.concatenate([np.repeat(q[:1], n, 0), q]),
            np.concatenate([np.zeros((n, 3)), twist]))


def test_online_detector_decides_after_a_standstill_longer_than_its_window():
    """A vehicle at rest for more than WINDOW s is still decided once it moves.

    Regular stamps keep a full window's sample count fixed; the detectors ran only when
    that count was a multiple of ``every``, so such a start was never decided.
    """
    t, p, q, twist = _standstill_then(circle(math.pi / 2, 'world'))
    det = conv.OnlineDetector(conv.ConventionsConfig())
    decided_at = [t[i] for i in range(len(t)) if det.add(t[i], p[i], q[i], twist[i])]
    assert det.resolved == conv.Resolved('world', math.pi / 2, 'detected')
    assert len(decided_at) == 1 and 12.0 < decided_at[0] < 14.0
    assert det.contradiction == ''  # the rest of the drive agrees


def _reversed(drive):
    """Return the same path driven backwards: the yaw turned by pi, the twist unchanged."""
    t, p, q, twist = drive
    yaw = np.arctan2(q[:, 2], q[:, 3]) * 2 + math.pi
    return t, p, _quat(yaw), twist  # world-frame twist: unchanged by the yaw


def test_online_detector_warns_when_later_driving_contradicts_what_it_fixed():
    """A drive begun in reverse fixes the offset + pi; later forward driving says so.

    Odometry alone cannot tell the two apart; ``contradiction`` names it, the value stays.
    """
    back = _reversed(circle(math.pi / 2, 'world', duration=12.0))
    ahead = circle(math.pi / 2, 'world', duration=12.0, yaw0=0.3 + 3.0 / 10.0 * 12.0)
    ahead = (ahead[0], ahead[1] + back[1][-1], *ahead[2:])  # on from where it stopped
    t = np.concatenate([back[0], ahead[0] + 12.0])
    p, q, twist = (np.concatenate([a, b]) for a, b in zip(back[1:], ahead[1:]))
    det = conv.OnlineDetector(conv.ConventionsConfig())
    seen = []
    for i in range(len(t)):
        det.add(t[i], p[i], q[i], twist[i])
        seen.append(det.contradiction)
    assert det.resolved == conv.Resolved('world', -math.pi / 2, 'detected')  # + pi: wrong
    assert seen[int(10 * 50)] == ''  # while reversing, the windows agree with it
    assert 'heading offset +1.5708 rad (in force: -1.5708' in seen[-1]
    assert 'in reverse' in seen[-1] and 'twist frame' not in seen[-1]
    # a given value the data contradict is named too (and kept)
    t, p, q, twist = circle(math.pi / 2, 'world', duration=12.0)
    given = conv.OnlineDetector(conv.ConventionsConfig(twist_frame='child',
                                                       heading_offset='1.5708'))
    for i in range(len(t)):
        given.add(t[i], p[i], q[i], twist[i])
    assert given.resolved == conv.Resolved('child', 1.5708, 'params')
    assert given.contradiction.startswith('conventions contradicted by the last 10 s')
    assert 'twist frame world (in force: child' in given.contradiction
    assert 'heading offset' not in given.contradiction


def test_a_reversing_stretch_after_a_right_lock_contradicts_only_while_it_lasts():
    """Forward, 12 s in reverse, forward again: the contradiction comes and goes."""
    parts, t0, yaw0, start = [], 0.0, 0.3, np.zeros(3)
    for backwards in (False, True, False):
        drive = circle(math.pi / 2, 'world', duration=12.0, yaw0=yaw0)
        drive = _reversed(drive) if backwards else drive
        parts.append((drive[0] + t0, drive[1] + start, drive[2], drive[3]))
        t0, yaw0, start = t0 + 12.0, yaw0 + 3.0 / 10.0 * 12.0, parts[-1][1][-1]
    t, p, q, twist = (np.concatenate(a) for a in zip(*parts))
    det = conv.OnlineDetector(conv.ConventionsConfig())
    seen = []
    for i in range(len(t)):
        det.add(t[i], p[i], q[i], twist[i])
        seen.append(bool(det.contradiction))
    assert det.resolved == conv.Resolved('world', math.pi / 2, 'detected')  # right
    during = seen[int(23.0 * 50)]  # late in the reversing stretch
    assert during and not seen[-1]  # contradicted while reversing, not after


def test_simulator_metadata_overrides_params_which_override_detection():
    d = conv.detect(*circle(math.pi / 2, 'world'))
    cfg = conv.ConventionsConfig(heading_offset='0.25')
    assert conv.resolve(cfg, d)[0] == conv.Resolved('world', 0.25, 'detected + params')
    sim = conv.resolve(cfg, d, {'twist_frame': 'child', 'heading_offset': 0.0})[0]
    assert sim == conv.Resolved('child', 0.0, 'simulator metadata')


def test_heading_offset_parameter_takes_auto_or_a_number(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('extract:\n  ros__parameters:\n    conventions: {heading_offset: 1.5}\n')
    assert load_config(f, 'extract', ExtractConfig).conventions.offset == 1.5
    assert build(ExtractConfig, {}).conventions.offset is None
    with pytest.raises(ConfigError, match='auto or a number'):
        build(ExtractConfig, {'conventions.heading_offset': 'left'})
    with pytest.raises(ConfigError, match='twist_frame must be one of'):
        build(ExtractConfig, {'conventions.twist_frame': 'body'})


def test_a_wildcard_section_applies_to_every_node(tmp_path):
    f = tmp_path / 'td.yaml'
    f.write_text('/**:\n  ros__parameters:\n    conventions: {twist_frame: world}\n'
                 '    topics: {odometry: x}\n'  # another node's names: ignored here
                 'extract:\n  ros__parameters:\n    odometry: {topic: /odom}\n')
    c = load_config(f, 'extract', ExtractConfig)
    assert c.conventions.twist_frame == 'world' and c.odometry.topic == '/odom'
