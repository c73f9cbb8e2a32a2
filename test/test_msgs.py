"""Message <-> numpy conversions on in-memory messages (no DDS)."""

from geometry_msgs.msg import Pose
from helpers import samples
from nav_msgs.msg import OccupancyGrid
import numpy as np
from piaug_msgs.msg import LocalMaps
import pytest
from sensor_msgs.msg import PointCloud2, PointField

from piaug_nav.ros import msgs


def test_stamp_round_trip():
    stamp = msgs.sec_to_stamp(1700000000.123456789)
    assert stamp.sec == 1700000000 and abs(stamp.nanosec - 123456789) < 300  # float64 ulp
    assert msgs.stamp_to_sec(msgs.sec_to_stamp(12.5)) == 12.5


def test_local_maps_round_trip_and_views_share_memory():
    data = samples.local_maps(seed=3, height=8, width=5)
    msg = msgs.numpy_to_local_maps(data)
    assert (msg.width, msg.height) == (5, 8)
    back = msgs.local_maps_to_numpy(msg)
    np.testing.assert_array_equal(back.rgb, data.rgb)
    np.testing.assert_array_equal(back.heights, data.heights)
    np.testing.assert_array_equal(back.valid, data.valid)
    assert back.heights.shape == (4, 8, 5) and back.rgb.shape == (8, 5, 3)
    assert back.heights[LocalMaps.LAYER_STD, 2, 1] == data.heights[3, 2, 1]
    assert np.shares_memory(back.heights, np.frombuffer(msg.heights, np.float32))
    assert back.frame_id == 'vehicle' and back.stamp == pytest.approx(data.stamp, abs=1e-6)


def test_local_maps_size_mismatch_is_a_clear_error():
    msg = msgs.numpy_to_local_maps(samples.local_maps(seed=0, height=4, width=4))
    msg.width = 5
    with pytest.raises(ValueError, match='do not match'):
        msgs.local_maps_to_numpy(msg)


@pytest.mark.parametrize('encoding,channels', [('rgb8', 3), ('bgra8', 4), ('mono8', 1)])
def test_image_round_trip(encoding, channels):
    img = np.arange(6 * 4 * channels, dtype=np.uint8).reshape(6, 4, channels)
    msg = msgs.numpy_to_image(img, encoding)
    assert msg.step == 4 * channels
    np.testing.assert_array_equal(msgs.image_to_numpy(msg), img)


def test_image_with_row_padding():
    img = np.arange(3 * 2 * 3, dtype=np.uint8).reshape(3, 2, 3)
    msg = msgs.numpy_to_image(img, 'rgb8')
    padded = np.zeros((3, 8), np.uint8)
    padded[:, :6] = img.reshape(3, 6)
    msg.step, msg.data = 8, padded.tobytes()
    np.testing.assert_array_equal(msgs.image_to_numpy(msg), img)


def test_image_float_depth_and_errors():
    depth = np.array([[1.5, 2.0], [np.inf, 0.25]], np.float32)
    np.testing.assert_array_equal(msgs.image_to_numpy(msgs.numpy_to_image(depth, '32FC1'))[..., 0],
                                  depth)
    msg = msgs.numpy_to_image(depth, '32FC1')
    msg.encoding = 'yuv422'
    with pytest.raises(ValueError, match='unsupported'):
        msgs.image_to_numpy(msg)
    msg = msgs.numpy_to_image(depth, '32FC1')
    msg.height = 10
    with pytest.raises(ValueError, match='too small'):
        msgs.image_to_numpy(msg)


def test_pointcloud2_velodyne_layout_round_trip():
    n = 5
    cols = {'x': np.arange(n, dtype=np.float32), 'y': -np.arange(n, dtype=np.float32),
            'z': np.full(n, 0.5, np.float32), 'ring': np.arange(n, dtype=np.uint16),
            'time': np.linspace(0, 0.1, n).astype(np.float32)}
    msg = msgs.arrays_to_pointcloud2(cols, msgs.make_header(3.0, 'velodyne'))
    assert [f.name for f in msg.fields] == ['x', 'y', 'z', 'intensity', 'ring', 'time']
    assert msg.point_step == 22 and msg.width == n
    back = msgs.pointcloud2_to_arrays(msg, ('x', 'y', 'z', 'intensity', 'ring', 'time'))
    for name, values in cols.items():
        np.testing.assert_array_equal(back[name], values)
    np.testing.assert_array_equal(back['intensity'], np.zeros(n))


def test_pointcloud2_foreign_layout_with_padding():
    # x y z at 0 4 8, padding, intensity at 16, point_step 32 (the PCL layout)
    dtype = np.dtype({'names': ['x', 'y', 'z', 'intensity'], 'formats': ['<f4'] * 4,
                      'offsets': [0, 4, 8, 16], 'itemsize': 32})
    pts = np.zeros(3, dtype)
    pts['x'], pts['intensity'] = [1, 2, 3], [7, 8, 9]
    msg = PointCloud2(height=1, width=3, point_step=32, row_step=96)
    msg.fields = [PointField(name=n, offset=o, datatype=PointField.FLOAT32, count=1)
                  for n, o in zip(dtype.names, [0, 4, 8, 16])]
    msg.data = pts.tobytes()
    back = msgs.pointcloud2_to_arrays(msg, ('x', 'intensity'))
    np.testing.assert_array_equal(back['x'], [1, 2, 3])
    np.testing.assert_array_equal(back['intensity'], [7, 8, 9])


def _organised_padded_cloud(height=4, width=25, pad=16):
    """Return an organised cloud whose rows carry ``pad`` bytes after their points."""
    step = 16
    rows = []
    for r in range(height):
        pts = np.zeros(width, np.dtype({'names': ['x', 'y', 'z', 'time'], 'formats': ['<f4'] * 4,
                                        'offsets': [0, 4, 8, 12], 'itemsize': step}))
        pts['x'], pts['y'], pts['z'] = r, np.arange(width), 1.0
        pts['time'] = 0.001 * (r * width + np.arange(width))
        rows.append(pts.tobytes() + b'\xff' * pad)  # padding that is no point
    msg = PointCloud2(height=height, width=width, point_step=step, row_step=width * step + pad)
    msg.fields = [PointField(name=n, offset=o, datatype=PointField.FLOAT32, count=1)
                  for n, o in zip(['x', 'y', 'z', 'time'], [0, 4, 8, 12])]
    msg.data = b''.join(rows)
    return msg


def test_an_organised_cloud_with_padded_rows_is_read_row_by_row():
    """row_step > width x point_step: every row starts row_step bytes after the last.

    Read as back-to-back points (row_step ignored), 75 of these 100 points came back wrong
    (outside audit, 2026-12-24), in the nodes' reader and in extract's.
    """
    from piaug_nav.core.data import bagread
    msg = _organised_padded_cloud()
    want_x = np.repeat(np.arange(4.0), 25)
    want_y = np.tile(np.arange(25.0), 4)
    back = msgs.pointcloud2_to_arrays(msg, ('x', 'y', 'z', 'time'))
    np.testing.assert_array_equal(back['x'], want_x)
    np.testing.assert_array_equal(back['y'], want_y)
    np.testing.assert_array_equal(back['z'], np.ones(100))
    xyz, times = bagread.cloud(msg)
    np.testing.assert_array_equal(xyz, np.stack([want_x, want_y, np.ones(100)], axis=1))
    np.testing.assert_allclose(times, 0.001 * np.arange(100), rtol=1e-6)
    overlapping = _organised_padded_cloud()
    overlapping.row_step = 25 * 16 - 4  # rows overlap: not a cloud
    with pytest.raises(ValueError, match='row_step'):
        msgs.pointcloud2_to_arrays(overlapping)
    with pytest.raises(ValueError, match='row_step'):
        bagread.cloud(overlapping)


def test_an_unorganised_cloud_with_a_wrong_row_step_is_read_by_both_readers():
    """Height 1: the points are width back-to-back points, row_step is not used.

    The nodes' reader dropped such a cloud (an empty one with row_step 1, or one whose
    row_step is larger than its data) as 'data too small' while extract's read it; the one
    decoder (core/pointcloud.py) reads it in both, and still refuses data shorter than
    width x point_step.
    """
    from piaug_nav.core.data import bagread
    for n, row_step in ((0, 1), (3, 1000), (3, 0)):
        msg = msgs.arrays_to_pointcloud2({'x': np.arange(n, dtype=float), 'y': np.zeros(n),
                                          'z': np.ones(n)})
        msg.row_step = row_step
        np.testing.assert_array_equal(msgs.pointcloud2_to_arrays(msg)['x'], np.arange(n))
        xyz, _ = bagread.cloud(msg)
        np.testing.assert_array_equal(xyz[:, 2], np.ones(n))
    short = msgs.arrays_to_pointcloud2({'x': np.zeros(3), 'y': np.zeros(3), 'z': np.zeros(3)})
    short.data = short.data[:-1]
    for read in (msgs.pointcloud2_to_arrays, bagread.cloud):
        with pytest.raises(ValueError, match='data bytes'):
            read(short)


def test_pointcloud2_malformed_clouds_are_clear_errors():
    msg = msgs.arrays_to_pointcloud2({'x': np.zeros(4), 'y': np.zeros(4), 'z': np.zeros(4)})
    with pytest.raises(ValueError, match="no field 'rgb'"):
        msgs.pointcloud2_to_arrays(msg, ('x', 'rgb'))
    short = msgs.arrays_to_pointcloud2({'x': np.zeros(4), 'y': np.zeros(4), 'z': np.zeros(4)})
    short.point_step = 4  # wrong point step: z at offset 8 does not fit
    short.row_step = 16
    with pytest.raises(ValueError, match='does not fit point_step'):
        msgs.pointcloud2_to_arrays(short)
    truncated = msgs.arrays_to_pointcloud2({'x': np.zeros(4), 'y': np.zeros(4), 'z': np.zeros(4)})
    truncated.data = truncated.data[:30]
    with pytest.raises(ValueError, match='data bytes'):
        msgs.pointcloud2_to_arrays(truncated)
    empty = msgs.arrays_to_pointcloud2({'x': np.zeros(0), 'y': np.zeros(0), 'z': np.zeros(0)})
    assert msgs.pointcloud2_to_arrays(empty)['x'].shape == (0,)


def _xyz_cloud():
    return msgs.arrays_to_pointcloud2({'x': np.ones(4), 'y': np.ones(4), 'z': np.ones(4)},
                                      layout=msgs.VELODYNE_FIELDS[:3])


@pytest.mark.parametrize('damage,match', [
    # outside audit 2026-12-25: each of these was decoded into the costmap without a word
    ('duplicate', r"field given twice.*\['x'\]"),
    ('same_offset', "fields 'x' and 'y' share bytes"),
    ('int8_x', "field 'x' has datatype int8"),
    ('float64_x', "fields 'x' and 'y' share bytes"),
])
def test_a_cloud_whose_fields_do_not_describe_its_points_is_refused(damage, match):
    msg = _xyz_cloud()
    x, y, z = msg.fields
    if damage == 'duplicate':  # a second x at z's offset
        msg.fields = [x, y, z, PointField(name='x', offset=z.offset, datatype=z.datatype,
                                          count=1)]
    elif damage == 'same_offset':
        y.offset = z.offset = x.offset
    elif damage == 'int8_x':
        x.datatype = PointField.INT8
    else:
        x.datatype = PointField.FLOAT64
    with pytest.raises(ValueError, match=match):
        msgs.pointcloud2_to_arrays(msg)
    assert msgs.pointcloud2_to_arrays(_xyz_cloud())['x'].tolist() == [1.0] * 4


def test_odometry_round_trip_and_rejects_nan():
    data = msgs.OdometryData(stamp=5.5, position=np.array([1.0, 2.0, 3.0]),
                             quaternion=np.array([0.0, 0.0, np.sin(0.3), np.cos(0.3)]),
                             linear=np.array([4.0, 0.1, 0.0]), angular=np.array([0, 0, 0.2]),
                             frame_id='odom', child_frame_id='vehicle')
    msg = msgs.numpy_to_odometry(data)
    back = msgs.odometry_to_numpy(msg)
    for a, b in zip(back[:5], data[:5]):
        np.testing.assert_allclose(a, b)
    assert back.child_frame_id == 'vehicle'
    msg.twist.twist.linear.x = float('nan')
    with pytest.raises(ValueError, match='non-finite'):
        msgs.odometry_to_numpy(msg)
    msg = msgs.numpy_to_odometry(data)
    msg.pose.pose = Pose()
    msg.pose.pose.orientation.w = 0.0
    with pytest.raises(ValueError, match='unit quaternion'):
        msgs.odometry_to_numpy(msg)


def test_occupancy_grid_round_trip():
    cells = np.array([[-1, 0, 100], [50, 100, -1]], np.int8)
    grid = msgs.GridData(cells, 0.25, np.array([-10.0, -5.0, 0.0]), np.array([0, 0, 0, 1.0]),
                         'odom', 2.0)
    msg = msgs.numpy_to_occupancy_grid(grid)
    assert (msg.info.width, msg.info.height) == (3, 2)
    back = msgs.occupancy_grid_to_numpy(msg)
    np.testing.assert_array_equal(back.cells, cells)
    assert back.resolution == 0.25 and back.origin_position[0] == -10.0
    with pytest.raises(ValueError, match='cells'):
        msgs.occupancy_grid_to_numpy(OccupancyGrid(data=[0, 0, 0]))
    with pytest.raises(ValueError):
        msgs.numpy_to_occupancy_grid(grid._replace(cells=np.array([[101]])))


@pytest.mark.parametrize('value', [-128, -2, 101, 127])
def test_an_occupancy_grid_with_a_cell_outside_its_values_is_refused(value):
    """-1 and 0..100 only: -2 was read as unknown (free to drive through), 127 as lethal."""
    cells = np.zeros((4, 5), np.int8)
    msg = msgs.numpy_to_occupancy_grid(msgs.GridData(
        cells, 0.5, np.zeros(3), np.array([0, 0, 0, 1.0]), 'odom', 2.0))
    cells[2, 3] = value
    msg.data = msgs._buffer(cells, 'b')
    with pytest.raises(ValueError, match=f'costmap cells out of range.*e.g. {value}'):
        msgs.occupancy_grid_to_numpy(msg)


def test_path_round_trip():
    positions = np.array([[0.0, 0.0], [10.0, 5.0]])
    msg = msgs.numpy_to_path(positions, header=msgs.make_header(0.0, 'odom'))
    got, quats = msgs.path_to_numpy(msg)
    np.testing.assert_array_equal(got[:, :2], positions)
    np.testing.assert_array_equal(quats[:, 3], [1.0, 1.0])
    assert msg.poses[1].header.frame_id == 'odom'


def test_a_stamp_with_nanoseconds_of_a_second_or_more_is_malformed():
    """A stamp of sec = now - 4 with nanosec 4.2e9 must not read as a fresh stamp."""
    from builtin_interfaces.msg import Time
    assert msgs.stamp_to_sec(Time(sec=100, nanosec=999_999_999)) == 100.999999999
    with pytest.raises(ValueError, match='stamp malformed: nanosec 4200000000 >= 1e9'):
        msgs.stamp_to_sec(Time(sec=96, nanosec=4_200_000_000))
