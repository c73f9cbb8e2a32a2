"""Waypoint files in the lab's YAML format."""

import numpy as np
import pytest

from piaug_nav.core.errors import UserError
from piaug_nav.core.waypoints import load_waypoints, save_waypoints, Waypoints


def test_load_lab_format(tmp_path):
    path = tmp_path / 'forward.yaml'
    path.write_text('- frame_id: sensor_init\n  pose: {x: 1.0, y: 2.0, z: 0.5, yaw: 0.1}\n'
                    '  radius: 4.0\n- pose: {x: 3, y: 4}\n')
    wp = load_waypoints(path, default_radius=2.0)
    np.testing.assert_array_equal(wp.positions, [[1, 2, 0.5], [3, 4, 0]])
    np.testing.assert_array_equal(wp.yaw, [0.1, 0.0])
    np.testing.assert_array_equal(wp.radius, [4.0, 2.0])
    assert wp.frame_id == 'sensor_init' and len(wp) == 2


def test_save_load_round_trip(tmp_path):
    wp = Waypoints(np.array([[0.0, 1.0, 2.0]]), np.array([0.5]), np.array([1.0]), 'odom')
    save_waypoints(tmp_path / 'w.yaml', wp)
    back = load_waypoints(tmp_path / 'w.yaml')
    np.testing.assert_array_equal(back.positions, wp.positions)
    assert back.frame_id == 'odom'


@pytest.mark.parametrize('text,match', [
    ('[]', 'non-empty list'),
    ('- {x: 1}', 'must be a mapping with a "pose"'),
    ('- pose: {x: 1}', 'needs pose.x and pose.y'),
    ('- pose: {x: a, y: 1}', r"pose.x must be a number, got str 'a'"),
    # outside audit 2026-12-25: each of these was read without a word
    ('- pose: {x: yes, y: no}', 'waypoint 0 pose.x must be a number, got bool True'),
    ("- pose: {x: '1_0_0', y: 1}", r"pose.x must be a number, got str '1_0_0'"),
    ('- pose: {x: 1, y: 1}\n  radius: null', 'radius must be a number, got NoneType'),
    ('- {frame_id: null, pose: {x: 1, y: 1}}', 'frame_id must be a string, got NoneType'),
    ('- {frame_id: [odom, map], pose: {x: 1, y: 1}}', 'frame_id must be a string, got list'),
    ('- pose: {x: 1, x: 2, y: 1}', "not valid YAML at line 1, column 16: key 'x' given twice"),
    ('- pose: {x: 200000.0, y: 1}', 'waypoint 0 lies beyond 100000 m of the origin'),
    ('- pose: {x: 2.0e5, y: 1}', 'waypoint 0 lies beyond 100000 m'),  # YAML 1.2 float
    ('- pose: {x: 1, y: 1, z: 1.0e+300}', 'lies beyond 100000 m'),
    ('- pose: {x: 1, y: 1}\n  radius: 1.0e+308', 'lies beyond 100000 m'),
    ('- pose: {x: .nan, y: 1}', 'finite'),
    ('- pose: {x: 1, y: 1}\n  radius: 0', 'positive radius'),
    ('- {frame_id: a, pose: {x: 1, y: 1}}\n- {frame_id: b, pose: {x: 1, y: 1}}', 'several'),
    ('[1, 2', 'not valid YAML'),
])
def test_malformed_files_are_clear_errors(tmp_path, text, match):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(UserError, match=match):
        load_waypoints(path)


def test_missing_file(tmp_path):
    with pytest.raises(UserError, match='cannot read'):
        load_waypoints(tmp_path / 'nope.yaml')


def test_same_course_is_waypoints_radii_and_frame_not_progress():
    from piaug_nav.core.control.mission import Mission
    wps = Waypoints(np.array([[0.0, 0, 0], [10, 0, 0]]), np.zeros(2), np.full(2, 4.0), 'odom')
    a, b = Mission(wps), Mission(wps)
    a.update(np.array([0.0, 0.0]))  # progress differs: still the same course
    assert a.index == 1 and b.index == 0 and a.same_course(b)
    moved = Waypoints(wps.positions + [[0, 0, 0], [0, 0.5, 0]], wps.yaw, wps.radius, 'odom')
    assert not a.same_course(Mission(moved))
    assert not a.same_course(Mission(wps, goal_radius=1.0))  # other radii
    assert not a.same_course(Mission(Waypoints(wps.positions, wps.yaw, wps.radius, 'map')))
    assert not a.same_course(Mission(Waypoints(wps.positions[:1], wps.yaw[:1], wps.radius[:1])))


def test_the_position_limit_is_the_callers(tmp_path):
    path = tmp_path / 'far.yaml'
    path.write_text('- pose: {x: 150.0, y: 1}\n')
    assert load_waypoints(path).positions[0, 0] == 150.0
    with pytest.raises(UserError, match='beyond 100 m'):
        load_waypoints(path, max_position=100.0)


def test_yaml_12_floats_are_numbers(tmp_path):
    """YAML 1.1 (PyYAML) leaves 1e-3 and 2.0e5 strings (YAML 1.1); they are numbers to a user."""
    path = tmp_path / 'sci.yaml'
    path.write_text('- pose: {x: 2.0e2, y: -1e-3, z: +3.5E1}\n  radius: 1e0\n')
    wp = load_waypoints(path)
    np.testing.assert_array_equal(wp.positions, [[200.0, -0.001, 35.0]])
    assert wp.radius[0] == 1.0
