"""Local maps: projection into the FPV image, window geometry, cell statistics, fill policy."""

import dataclasses

from helpers import mapping_scenes as ms
import numpy as np
import pytest

from piaug_nav.core.dynamics.observations import maps_to_tensor
from piaug_nav.core.mapping import transforms as tf
from piaug_nav.core.mapping.local_maps import colour_points, LocalMapConfig, LocalMapper
from piaug_nav.core.rig import CameraConfig

CAMERA = CameraConfig()  # 1024 x 544 intrinsics, used at scale 0.25 -> 256 x 136


def _index_image(w=256, h=136):
    """Return an image whose pixel (v, u) holds (u % 256, v, 7)."""
    v, u = np.mgrid[0:h, 0:w]
    return np.stack([u % 256, v, np.full_like(u, 7)], axis=-1).astype(np.uint8)


def _vehicle_point(optical):
    """Vehicle-frame position of a point given in the camera's optical frame."""
    return CAMERA.position() + CAMERA.rotation_vehicle_from_optical() @ np.asarray(optical)


def test_a_known_point_lands_on_a_known_pixel():
    # At 256 px wide: fx = 477.605 / 4 = 119.40, cx = (499.5 + 0.5) / 4 - 0.5 = 124.5,
    # cy = (252 + 0.5) / 4 - 0.5 = 62.625. Optical (1, 0.5, 10): u = 11.94 + 124.5 -> 136,
    # v = 5.97 + 62.625 -> 69. On the optical axis: (124.5, 62.625) -> (125, 63).
    pts = np.array([_vehicle_point([1.0, 0.5, 10.0]), _vehicle_point([0.0, 0.0, 7.0]),
                    _vehicle_point([0.0, 0.0, -5.0]),  # behind the camera
                    _vehicle_point([30.0, 0.0, 1.0])])  # far right, outside the image
    colours = colour_points(pts, _index_image(), CAMERA)
    np.testing.assert_array_equal(colours[0], [136, 69, 7])
    np.testing.assert_array_equal(colours[1], [125, 63, 7])
    assert np.isnan(colours[2:]).all()


def test_intrinsics_follow_the_image_size():
    full = _index_image(1024, 544)
    colours = colour_points(np.array([_vehicle_point([1.0, 0.5, 10.0])]), full, CAMERA)
    # fx = 477.605, cx = 499.5: u = 47.76 + 499.5 -> 547 (% 256 = 35); v = 23.88 + 252 -> 276.
    np.testing.assert_array_equal(colours[0], [547 % 256, 276 % 256, 7])


def _mapper(**kw):
    return LocalMapper(LocalMapConfig(**kw), CAMERA)


def _cell_centre(row, col, c=LocalMapConfig()):
    return c.x_min + (col + 0.5) * c.resolution, c.y_min + (row + 0.5) * c.resolution


def test_window_geometry_statistics_and_fill_policy():
    vehicle = tf.make_pose(tf.rot_z(np.pi / 2), (20.0, -3.0, 5.0))  # facing +y, z = 5
    x, y = _cell_centre(0, 11)  # row 0 <-> y = -6, column 11 <-> x = -2 + 11.5 * 0.1875
    local = np.array([[x, y, 5.3 - 5.0], [x + 0.02, y - 0.02, 5.7 - 5.0]])  # z 5.3 and 5.7
    other = np.array([[*_cell_centre(63, 63), 1.0]])
    mapper = _mapper(overhang_height=0.0)
    odom = tf.transform_points(vehicle, np.concatenate([local, other]) + [0.0, 0.0, 5.0 - 5.0])
    mapper.update(odom, vehicle)
    maps = mapper.extract(vehicle, stamp=2.5)
    assert maps.heights.shape == (4, 64, 64) and maps.rgb.shape == (64, 64, 3)
    assert maps.valid.sum() == 2 and maps.valid[0, 11] == 1 and maps.valid[63, 63] == 1
    np.testing.assert_allclose(maps.heights[:, 0, 11], [0.3, 0.7, 0.5, 0.2], atol=1e-6)
    np.testing.assert_allclose(maps.heights[:, 63, 63], [1.0, 1.0, 1.0, 0.0], atol=1e-6)
    empty = maps.valid == 0
    assert (maps.heights[:, empty] == 0).all() and (maps.rgb[empty] == 0).all()
    assert (maps.rgb[0, 11] == 0).all()  # observed but never coloured
    # Corner of cell (0, 0): vehicle + R(yaw) (x_min, y_min) = (20 + 6, -3 - 2).
    np.testing.assert_allclose(maps.origin_pose[:3, 3], [26.0, -5.0, 5.0], atol=1e-12)
    assert tf.yaw_of(maps.origin_pose) == pytest.approx(np.pi / 2)
    assert maps.resolution == pytest.approx(0.1875) and maps.stamp == 2.5


def test_points_outside_the_window_are_not_in_it():
    mapper = _mapper(overhang_height=0.0)
    pts = np.array([[-2.1, 0.0, 0.0], [10.1, 0.0, 0.0], [5.0, 6.1, 0.0], [5.0, -6.1, 0.0]])
    mapper.update(pts, np.eye(4))
    assert mapper.extract(np.eye(4)).valid.sum() == 0


def test_colours_come_from_the_image_and_network_tensor_layout():
    mapper = _mapper()
    image = np.zeros((136, 256, 3), np.uint8)
    image[:, :128] = (200, 0, 0)  # left half of the image: red
    image[:, 128:] = (0, 0, 100)  # right half: blue
    scene = ms.Scene()
    points, _ = ms.static_scan(scene, tf.make_pose(translation=(1.2, 0.0, 2.0)))
    odom = ms.sensor_to_world(points.astype(float), tf.make_pose(translation=(1.2, 0.0, 2.0)))
    mapper.update(odom, np.eye(4), image)
    maps = mapper.extract(np.eye(4))
    # Ground ahead (x 5..9 m) within 2 m either side of the centre line is in the image:
    # left of it (y > 0.5 m) red, right (y < -0.5 m) blue.
    rows, cols = np.mgrid[0:64, 0:64]
    ahead = (maps.valid == 1) & (cols >= 38) & (cols < 59)
    left = ahead & (rows >= 35) & (rows < 43)
    right = ahead & (rows >= 21) & (rows < 29)
    assert left.sum() > 20 and right.sum() > 20
    assert (maps.rgb[left] == [200, 0, 0]).all() and (maps.rgb[right] == [0, 0, 100]).all()
    row_left, col = np.argwhere(left)[0]
    assert np.abs(maps.heights[2][maps.valid == 1]).max() < 1e-9  # flat ground at the origin
    net = maps_to_tensor(maps.rgb, maps.heights, maps.valid).numpy()  # the dynamics' converter
    assert net.shape == (7, 64, 64) and net.dtype == np.float32
    np.testing.assert_allclose(net[0, row_left, col], 200 / 255)
    np.testing.assert_array_equal(net[3:], maps.heights)


@pytest.mark.parametrize('bad', [{'x_max': -3.0}, {'width': 0}, {'fine_size': 10.0}])
def test_local_map_config_rejects_nonsense(bad):
    with pytest.raises(ValueError):
        dataclasses.replace(LocalMapConfig(), **bad)
