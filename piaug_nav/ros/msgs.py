"""Conversions between ROS messages and numpy, zero-copy where the layout allows.

Reading a message gives numpy views of its buffers (``np.frombuffer``), so a 1 MiB image or a
2 MB cloud is not copied element by element; writing fills the buffers with one bulk copy
(``array.array(typecode, ndarray.tobytes())``; a Python list would be slow). Malformed
messages raise ``piaug_nav.core.validation.InvalidInput`` (a ``ValueError``) with a short reason
key and a one-line message, which nodes count, log (throttled per reason) and skip: every field
a node uses is checked here, with the limits of ``validation.InputLimits``, before any array
is reshaped or resized.

This module imports message packages but never rclpy, so it is testable on in-memory
messages.
"""

import array
from typing import Dict, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, Vector3
from nav_msgs.msg import OccupancyGrid, Odometry, Path
import numpy as np
from piaug_msgs.msg import LocalMaps
from sensor_msgs.msg import Image, PointCloud2, PointField
from std_msgs.msg import Header

from piaug_nav.core import validation
from piaug_nav.core.msgtypes import GridData, LocalMapsData, OdometryData, VELODYNE_FIELDS
from piaug_nav.core.pointcloud import cloud_columns, POINT_DTYPES
from piaug_nav.core.validation import DEFAULT_LIMITS, InputLimits, InvalidInput

__all__ = [
    'LocalMapsData', 'GridData', 'OdometryData',
    'stamp_to_sec', 'sec_to_stamp', 'make_header',
    'local_maps_to_numpy', 'numpy_to_local_maps',
    'image_to_numpy', 'image_to_rgb', 'numpy_to_image', 'RGB_ENCODINGS',
    'pointcloud2_to_arrays', 'arrays_to_pointcloud2', 'VELODYNE_FIELDS',
    'odometry_to_numpy', 'numpy_to_odometry',
    'occupancy_grid_to_numpy', 'numpy_to_occupancy_grid',
    'path_to_numpy', 'numpy_to_path',
]


# ---------------------------------------------------------------- time and headers
def stamp_to_sec(stamp: Time) -> float:
    """Return a builtin_interfaces/Time as float seconds; InvalidInput if nanosec >= 1e9.

    Read as it stands, nanosec 4.2e9 on a stamp 4 s old made it look fresh (outside audit
    2026-12-25).
    """
    if stamp.nanosec >= 1_000_000_000:
        raise validation.InvalidInput('stamp malformed', f'nanosec {stamp.nanosec} >= 1e9')
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t: float) -> Time:
    """Return float seconds as a builtin_interfaces/Time (nanoseconds rounded)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def make_header(t: float, frame_id: str) -> Header:
    """Return a Header with stamp ``t`` seconds and the frame id."""
    return Header(stamp=sec_to_stamp(t), frame_id=frame_id)


def _pose(position: Sequence[float], quaternion_xyzw: Sequence[float]) -> Pose:
    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in quaternion_xyzw)
    return Pose(position=Point(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def _pose_arrays(pose: Pose) -> Tuple[np.ndarray, np.ndarray]:
    p, q = pose.position, pose.orientation
    return np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w])


def _buffer(values: np.ndarray, typecode: str) -> array.array:
    return array.array(typecode, np.ascontiguousarray(values).tobytes())


# ---------------------------------------------------------------- piaug_msgs/LocalMaps
def local_maps_to_numpy(msg: LocalMaps, limits: InputLimits = DEFAULT_LIMITS) -> LocalMapsData:
    """Return views of a LocalMaps message's layers; raise InvalidInput if a field is bad.

    Sizes (non-empty, under the cell limit, layers matching width x height), resolution and
    origin (finite, within ``max_position``, unit planar quaternion, normalised) are checked
    before anything is read; then the finite heights against ``max_height``.
    """
    h, w = msg.height, msg.width
    position, quaternion = _pose_arrays(msg.origin)
    quaternion = validation.local_maps(w, h, (len(msg.rgb), len(msg.heights), len(msg.valid)),
                                       float(msg.resolution), position, quaternion, limits)
    heights = np.frombuffer(msg.heights, np.float32).reshape(4, h, w)
    validation.local_map_heights(heights, limits)
    return LocalMapsData(
        rgb=np.frombuffer(msg.rgb, np.uint8).reshape(h, w, 3),
        heights=heights,
        valid=np.frombuffer(msg.valid, np.uint8).reshape(h, w),
        resolution=float(msg.resolution),
        origin_position=position, origin_quaternion=quaternion,
        frame_id=msg.header.frame_id, stamp=stamp_to_sec(msg.header.stamp))


def numpy_to_local_maps(data: LocalMapsData) -> LocalMaps:
    """Return a LocalMaps message holding ``data`` (one bulk copy per layer)."""
    h, w = data.valid.shape
    if data.rgb.shape != (h, w, 3) or data.heights.shape != (4, h, w):
        raise ValueError(f'rgb {data.rgb.shape} and heights {data.heights.shape} '
                         f'do not match valid {data.valid.shape}')
    msg = LocalMaps()
    msg.header = make_header(data.stamp, data.frame_id)
    msg.resolution = float(data.resolution)
    msg.origin = _pose(data.origin_position, data.origin_quaternion)
    msg.width, msg.height = w, h
    msg.rgb = _buffer(data.rgb.astype(np.uint8, copy=False), 'B')
    msg.heights = _buffer(data.heights.astype(np.float32, copy=False), 'f')
    msg.valid = _buffer(data.valid.astype(np.uint8, copy=False), 'B')
    return msg


# ---------------------------------------------------------------- sensor_msgs/Image
_ENCODINGS = {  # encoding -> (dtype, channels)
    'rgb8': (np.uint8, 3), 'bgr8': (np.uint8, 3), 'rgba8': (np.uint8, 4),
    'bgra8': (np.uint8, 4), 'mono8': (np.uint8, 1), 'mono16': (np.uint16, 1),
    '8UC1': (np.uint8, 1), '8UC3': (np.uint8, 3), '16UC1': (np.uint16, 1),
    '32FC1': (np.float32, 1),
}


RGB_ENCODINGS = ('rgb8', 'bgr8', 'rgba8', 'bgra8', 'mono8', '8UC1', '8UC3')


def image_to_numpy(msg: Image, limits: InputLimits = DEFAULT_LIMITS) -> np.ndarray:
    """Return an (H, W, C) view of an Image (C = 1 is kept); row padding is skipped.

    Any size is read; a 0-sized image or one over ``limits.max_cells`` pixels is rejected.
    """
    if msg.encoding not in _ENCODINGS:
        raise InvalidInput('image encoding unsupported', repr(msg.encoding))
    validation.image(msg.width, msg.height, limits)
    dtype, channels = _ENCODINGS[msg.encoding]
    dtype = np.dtype(dtype).newbyteorder('>' if msg.is_bigendian else '<')
    row = msg.width * channels * dtype.itemsize
    if msg.step < row or len(msg.data) < msg.step * msg.height:
        raise InvalidInput('image data too small',
                           f'{msg.width}x{msg.height} {msg.encoding}: step {msg.step} and '
                           f'{len(msg.data)} bytes are too small')
    rows = np.frombuffer(msg.data, np.uint8, count=msg.step * msg.height)
    rows = rows.reshape(msg.height, msg.step)[:, :row]
    return rows.view(dtype).reshape(msg.height, msg.width, channels)


def image_to_rgb(msg: Image, limits: InputLimits = DEFAULT_LIMITS) -> np.ndarray:
    """Return an Image of any size in an 8-bit colour or mono encoding as (H, W, 3) RGB uint8.

    Encodings: ``RGB_ENCODINGS`` (README: rgb8, bgr8, rgba8, bgra8, mono8; 8UC1/8UC3 are
    mono8/rgb8); anything else raises InvalidInput.
    """
    if msg.encoding not in RGB_ENCODINGS:
        raise InvalidInput('image encoding unsupported',
                           f'{msg.encoding!r} is not one of {", ".join(RGB_ENCODINGS)}')
    img = image_to_numpy(msg, limits)
    if msg.encoding in ('bgr8', 'bgra8'):
        return np.ascontiguousarray(img[:, :, 2::-1])
    if img.shape[2] == 1:
        return np.repeat(img, 3, axis=2)
    return np.ascontiguousarray(img[:, :, :3])


def numpy_to_image(img: np.ndarray, encoding: str, header: Optional[Header] = None) -> Image:
    """Return an Image of an (H, W[, C]) array in ``encoding`` (no padding)."""
    if encoding not in _ENCODINGS:
        raise ValueError(f'unsupported image encoding {encoding!r}')
    dtype, channels = _ENCODINGS[encoding]
    img = np.ascontiguousarray(img, dtype=dtype)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.ndim != 3 or img.shape[2] != channels:
        raise ValueError(f'array of shape {img.shape} does not fit encoding {encoding!r}')
    msg = Image(header=header or Header(), height=img.shape[0], width=img.shape[1],
                encoding=encoding, is_bigendian=0,
                step=img.shape[1] * channels * img.dtype.itemsize)
    msg.data = _buffer(img, 'B')
    return msg


# ---------------------------------------------------------------- sensor_msgs/PointCloud2
_DTYPE_FIELDS = {np.dtype(v): k for k, v in POINT_DTYPES.items()}


def pointcloud2_to_arrays(msg: PointCloud2, fields: Sequence[str] = ('x', 'y', 'z'),
                          limits: InputLimits = DEFAULT_LIMITS) -> Dict[str, np.ndarray]:
    """Return {field: (N,) strided view} for the named fields of a PointCloud2.

    The core's decoder (:func:`piaug_nav.core.pointcloud.cloud_columns`, which extract's
    bag reader uses too) with the node's ``limits.max_points``: InvalidInput for too many
    points (before anything is read), a missing field, an unknown datatype, a point step too
    small for the fields, or a data buffer shorter than the points need.
    """
    return cloud_columns(msg, fields, limits=limits)


def arrays_to_pointcloud2(columns: Dict[str, np.ndarray], header: Optional[Header] = None,
                          layout: Sequence[Tuple[str, type]] = VELODYNE_FIELDS) -> PointCloud2:
    """Return an unorganised PointCloud2 (height 1) with the given field layout.

    ``columns`` maps field names to (N,) arrays; fields of ``layout`` that are absent are
    filled with zeros.
    """
    n = len(columns['x'])
    dtype = np.dtype([(name, tp) for name, tp in layout])
    points = np.zeros(n, dtype)
    for name, values in columns.items():
        if name not in dtype.names:
            raise ValueError(f'field {name!r} is not in the layout {dtype.names}')
        if len(values) != n:
            raise ValueError(f'field {name!r} has {len(values)} values, x has {n}')
        points[name] = values
    msg = PointCloud2(header=header or Header(), height=1, width=n, is_bigendian=False,
                      point_step=dtype.itemsize, row_step=dtype.itemsize * n, is_dense=True)
    msg.fields = [PointField(name=name, offset=dtype.fields[name][1],
                             datatype=_DTYPE_FIELDS[dtype.fields[name][0]], count=1)
                  for name in dtype.names]
    msg.data = _buffer(points, 'B')
    return msg


# ---------------------------------------------------------------- nav_msgs/Odometry
def odometry_to_numpy(msg: Odometry, limits: InputLimits = DEFAULT_LIMITS) -> OdometryData:
    """Return an Odometry message as arrays; raise InvalidInput for values not to be used.

    Position and twist must be finite and plausible (``limits``: max position, speed and
    angular rate); the quaternion is normalised when its norm is within the tolerance of 1
    and rejected otherwise.
    """
    position, quaternion = _pose_arrays(msg.pose.pose)
    t = msg.twist.twist
    linear = np.array([t.linear.x, t.linear.y, t.linear.z])
    angular = np.array([t.angular.x, t.angular.y, t.angular.z])
    quaternion = validation.odometry(position, quaternion, linear, angular, limits)
    return OdometryData(stamp_to_sec(msg.header.stamp), position, quaternion, linear, angular,
                        msg.header.frame_id, msg.child_frame_id)


def numpy_to_odometry(data: OdometryData) -> Odometry:
    """Return an Odometry message of ``data`` (covariances zero)."""
    msg = Odometry(header=make_header(data.stamp, data.frame_id),
                   child_frame_id=data.child_frame_id)
    msg.pose.pose = _pose(data.position, data.quaternion)
    msg.twist.twist.linear = Vector3(x=float(data.linear[0]), y=float(data.linear[1]),
                                     z=float(data.linear[2]))
    msg.twist.twist.angular = Vector3(x=float(data.angular[0]), y=float(data.angular[1]),
                                      z=float(data.angular[2]))
    return msg


# ---------------------------------------------------------------- nav_msgs/OccupancyGrid
def occupancy_grid_to_numpy(msg: OccupancyGrid,
                            limits: InputLimits = DEFAULT_LIMITS) -> GridData:
    """Return an (H, W) int8 view of an OccupancyGrid; raise InvalidInput if a field is bad.

    Size (non-empty, width x height = data length, under the cell limit), resolution (finite,
    within the limits), origin (finite, unit planar quaternion, normalised) and cell values
    (-1 or 0..100) are checked.
    """
    h, w = msg.info.height, msg.info.width
    position, quaternion = _pose_arrays(msg.info.origin)
    quaternion = validation.costmap(w, h, len(msg.data), float(msg.info.resolution), position,
                                    quaternion, limits)
    cells = np.frombuffer(msg.data, np.int8).reshape(h, w)
    validation.costmap_cells(cells)
    return GridData(cells, float(msg.info.resolution),
                    position, quaternion, msg.header.frame_id, stamp_to_sec(msg.header.stamp))


def numpy_to_occupancy_grid(grid: GridData) -> OccupancyGrid:
    """Return an OccupancyGrid of ``grid``."""
    cells = np.asarray(grid.cells)
    if cells.ndim != 2 or cells.min(initial=0) < -1 or cells.max(initial=0) > 100:
        raise ValueError('occupancy cells must be a 2-D array of -1 or 0..100')
    msg = OccupancyGrid(header=make_header(grid.stamp, grid.frame_id))
    msg.info.resolution = float(grid.resolution)
    msg.info.height, msg.info.width = cells.shape
    msg.info.origin = _pose(grid.origin_position, grid.origin_quaternion)
    msg.info.map_load_time = msg.header.stamp
    msg.data = _buffer(cells.astype(np.int8), 'b')
    return msg


# ---------------------------------------------------------------- nav_msgs/Path
MAX_PATH_POSES = 10_000


def path_to_numpy(msg: Path, limits: InputLimits = DEFAULT_LIMITS
                  ) -> Tuple[np.ndarray, np.ndarray]:
    """Return a Path's positions (N, 3) and quaternions (N, 4) x, y, z, w.

    Raises InvalidInput for more than ``MAX_PATH_POSES`` poses, non-finite poses or positions
    beyond ``limits.max_position``.
    """
    if len(msg.poses) > MAX_PATH_POSES:
        raise InvalidInput('path too long', f'{len(msg.poses)} poses > {MAX_PATH_POSES}')
    positions = np.zeros((len(msg.poses), 3))
    quaternions = np.zeros((len(msg.poses), 4))
    for i, pose in enumerate(msg.poses):
        positions[i], quaternions[i] = _pose_arrays(pose.pose)
    if not (np.isfinite(positions).all() and np.isfinite(quaternions).all()):
        raise InvalidInput('path non-finite', 'Path holds non-finite poses')
    if len(positions) and np.abs(positions).max() > limits.max_position:
        raise InvalidInput('path position implausible',
                           f'beyond {limits.max_position:g} m of the origin')
    return positions, quaternions


def numpy_to_path(positions: np.ndarray, quaternions: Optional[np.ndarray] = None,
                  header: Optional[Header] = None) -> Path:
    """Return a Path through ``positions`` (N, 2 or 3); identity orientations by default."""
    positions = np.asarray(positions, dtype=float)
    if positions.shape[1] == 2:
        positions = np.hstack([positions, np.zeros((len(positions), 1))])
    if quaternions is None:
        quaternions = np.tile([0.0, 0.0, 0.0, 1.0], (len(positions), 1))
    header = header or Header()
    return Path(header=header, poses=[PoseStamped(header=header, pose=_pose(p, q))
                                      for p, q in zip(positions, quaternions)])
