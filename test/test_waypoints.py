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
    ('- pose: {x: a, y: 1}', 'non-numeric'),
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
