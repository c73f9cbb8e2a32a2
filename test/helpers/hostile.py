"""Hypothesis strategies of hostile messages, one per subscribed topic of the nodes.

Every message a strategy here draws is invalid for the node it is meant for (so the node must
drop it, and an input fed only with such messages goes stale); ``valid_*`` strategies draw
messages that must be accepted. ``now`` is the stamp (s) a fresh message would carry.
"""

import math

from hypothesis import strategies as st
from nav_msgs.msg import OccupancyGrid, Odometry, Path
import numpy as np
from piaug_msgs.msg import LocalMaps
from sensor_msgs.msg import Image, PointCloud2, PointField
from std_msgs.msg import Float32

from piaug_nav.core.validation import InputLimits
from piaug_nav.ros import msgs

LIMITS = InputLimits()
NONFINITE = st.sampled_from([math.nan, math.inf, -math.inf])
HUGE = st.floats(1e6, 1e300)
SIGN = st.sampled_from([1.0, -1.0])


def stamp(t: float):
    """Return a builtin_interfaces/Time, clipped to the int32 seconds of the message."""
    t = min(max(t, 0.0), 2.0 ** 31 - 2)
    return msgs.sec_to_stamp(t)


@st.composite
def bad_stamp(draw, now: float, timeout: float) -> float:
    """Draw a stamp older than ``timeout`` (1970 included) or beyond the future tolerance."""
    # Every bound below is a constant: a bound that moved with the wall clock made hypothesis
    # replay a drawn case differently ("FlakyStrategyDefinition") and hid the first failure.
    old = draw(st.booleans())
    if old:
        which = draw(st.sampled_from(['1970', 'just stale', 'any age']))
        age = {'1970': now, 'just stale': timeout + 0.3}.get(which)
        if age is None:
            age = draw(st.floats(timeout + 0.3, 2.0e9))
        return max(0.0, now - age)
    return now + draw(st.floats(LIMITS.future_tolerance + 0.5, 1e9))


def odometry(t: float, position=(0.0, 0.0, 0.0), quaternion=(0.0, 0.0, 0.0, 1.0),
             linear=(1.0, 0.0, 0.0), angular=(0.0, 0.0, 0.0), frame='odom') -> Odometry:
    """Return an Odometry message (values are written as given, NaN included)."""
    msg = Odometry()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp(t), frame, 'vehicle'
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    q.x, q.y, q.z, q.w = (float(v) for v in quaternion)
    tw = msg.twist.twist
    tw.linear.x, tw.linear.y, tw.linear.z = (float(v) for v in linear)
    tw.angular.x, tw.angular.y, tw.angular.z = (float(v) for v in angular)
    return msg


@st.composite
def hostile_odometry(draw, now: float, timeout: float, xy=(0.0, 0.0)) -> Odometry:
    """Draw an odometry message that must be rejected (or be stale) for the mppi_node."""
    fields = {'position': [xy[0], xy[1], 0.0], 'quaternion': [0.0, 0.0, 0.0, 1.0],
              'linear': [1.0, 0.0, 0.0], 'angular': [0.0, 0.0, 0.0]}
    t, frame = now, 'odom'
    kind = draw(st.sampled_from(['nonfinite', 'quaternion', 'position', 'speed', 'angular',
                                 'stamp', 'jump', 'frame', 'nanosec']))
    if kind == 'nonfinite':
        name = draw(st.sampled_from(sorted(fields)))
        fields[name][draw(st.integers(0, len(fields[name]) - 1))] = draw(NONFINITE)
    elif kind == 'quaternion':
        q = np.array(draw(st.lists(st.floats(-1, 1), min_size=4, max_size=4)))
        q = q / np.linalg.norm(q) if np.linalg.norm(q) > 1e-3 else np.array([0, 0, 0, 1.0])
        scale = draw(st.one_of(st.floats(0.0, 0.9), st.floats(1.1, 1e6)))
        fields['quaternion'] = list(q * scale)
    elif kind == 'position':
        fields['position'][draw(st.integers(0, 2))] = draw(SIGN) * draw(HUGE)
    elif kind == 'speed':
        fields['linear'][draw(st.integers(0, 2))] = draw(SIGN) * draw(st.floats(41.0, 1e30))
    elif kind == 'angular':
        fields['angular'][draw(st.integers(0, 2))] = draw(SIGN) * draw(st.floats(11.0, 1e30))
    elif kind == 'stamp':
        t = draw(bad_stamp(now, timeout))
    elif kind == 'jump':
        fields['position'][0] += draw(SIGN) * draw(st.floats(2e3, 5e4))  # > 5 m + 40 m/s * 30 s
    elif kind == 'frame':
        frame = draw(st.text(min_size=1, max_size=12).filter(lambda s: s != 'odom'))  # '' = odom
    msg = odometry(t, frame=frame, **fields)
    if kind == 'nanosec':  # malformed: read as seconds, an old stamp would look fresh
        msg.header.stamp.sec = int(max(0.0, now - timeout - 4.0))
        msg.header.stamp.nanosec = draw(st.integers(1_000_000_000, 2 ** 32 - 1))
    return msg


@st.composite
def hostile_steering(draw) -> Float32:
    """Draw a steering feedback value that is not finite or beyond the Talon range."""
    value = draw(st.one_of(NONFINITE, st.floats(LIMITS.talon_limit * 1.01, 3e38)))
    return Float32(data=float(value * draw(SIGN)))


def costmap(t: float, cells=None, resolution=0.5, origin=(-50.0, -50.0, 0.0),
            quaternion=(0.0, 0.0, 0.0, 1.0), frame='odom', width=None, height=None):
    """Return an OccupancyGrid (free 200 x 200 by default) with fields written as given."""
    cells = np.zeros((200, 200), np.int8) if cells is None else cells
    msg = OccupancyGrid()
    msg.header.stamp, msg.header.frame_id = stamp(t), frame
    msg.info.resolution = float(resolution)
    msg.info.height, msg.info.width = cells.shape
    if width is not None:
        msg.info.width, msg.info.height = width, height
    o, q = msg.info.origin.position, msg.info.origin.orientation
    o.x, o.y, o.z = (float(v) for v in origin)
    q.x, q.y, q.z, q.w = (float(v) for v in quaternion)
    msg.data = msgs._buffer(cells.astype(np.int8), 'b')
    return msg


@st.composite
def hostile_costmap(draw, now: float, timeout: float) -> OccupancyGrid:
    """Draw a costmap that must be rejected (or be stale) for the mppi_node."""
    kind = draw(st.sampled_from(['resolution', 'origin', 'orientation', 'size', 'empty',
                                 'frame', 'stamp', 'cells']))
    args = {}
    t = now
    if kind == 'resolution':
        args['resolution'] = draw(st.one_of(
            NONFINITE, st.floats(-1e30, LIMITS.costmap_resolution_min * 0.99),
            st.floats(LIMITS.costmap_resolution_max * 1.01, 1e30)))
    elif kind == 'origin':
        origin = [-50.0, -50.0, 0.0]
        origin[draw(st.integers(0, 2))] = draw(st.one_of(NONFINITE, st.floats(1.01e5, 1e38)))
        args['origin'] = origin
    elif kind == 'orientation':
        args['quaternion'] = draw(st.sampled_from([
            (0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.4),
            (0.3827, 0.0, 0.0, 0.9239),  # a 45 deg roll: not planar
            (0.0, 0.0, 0.3827, 0.9239)]))  # a 45 deg yaw: the critic needs world axes
    elif kind == 'size':
        w, h = draw(st.integers(1, 300)), draw(st.integers(1, 300))
        assume_cells = draw(st.integers(0, 300 * 300).filter(lambda n: n != w * h))
        args.update(cells=np.zeros((1, assume_cells), np.int8), width=w, height=h)
    elif kind == 'empty':
        args.update(cells=np.zeros((0, 0), np.int8))
    elif kind == 'frame':
        args['frame'] = draw(st.text(max_size=12).filter(lambda s: s != 'odom'))
    elif kind == 'cells':  # OccupancyGrid holds -1 (unknown) and 0..100 only
        cells = np.zeros((200, 200), np.int8)
        cells[draw(st.integers(0, 199)), draw(st.integers(0, 199))] = draw(
            st.one_of(st.integers(-128, -2), st.integers(101, 127)))
        args['cells'] = cells
    else:
        t = draw(bad_stamp(now, timeout))
    return costmap(t, **args)


@st.composite
def hostile_path(draw) -> Path:
    """Draw a waypoint path that must be dropped (the mission stays as it was)."""
    n = draw(st.integers(1, 5))
    positions = np.array(draw(st.lists(st.lists(st.floats(-100, 100), min_size=3, max_size=3),
                                       min_size=n, max_size=n)))
    kind = draw(st.sampled_from(['nonfinite', 'huge', 'empty']))
    if kind == 'empty':
        return Path(header=msgs.make_header(0.0, 'odom'))
    i, j = draw(st.integers(0, n - 1)), draw(st.integers(0, 2))
    positions[i, j] = draw(NONFINITE) if kind == 'nonfinite' else draw(SIGN) * draw(HUGE)
    path = msgs.numpy_to_path(np.zeros((n, 3)), header=msgs.make_header(0.0, 'odom'))
    for pose, p in zip(path.poses, positions):
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in p)
    return path


ENCODINGS = ['rgb8', 'bgr8', 'rgba8', 'bgra8', 'mono8']
CHANNELS = {'rgb8': 3, 'bgr8': 3, 'rgba8': 4, 'bgra8': 4, 'mono8': 1}


def image(t: float, width: int, height: int, encoding: str = 'rgb8', fill: int = 90,
          frame: str = 'camera') -> Image:
    """Return a well-formed Image of the size and encoding."""
    c = CHANNELS[encoding]
    msg = Image(height=height, width=width, encoding=encoding, step=width * c)
    msg.header.stamp, msg.header.frame_id = stamp(t), frame
    msg.data = bytes([fill]) * (width * height * c)
    return msg


@st.composite
def valid_image(draw, now: float) -> Image:
    """Draw a well-formed camera image of any size (up to 2048 x 1088) in a listed encoding."""
    return image(now, draw(st.integers(1, 2048)), draw(st.integers(1, 1088)),
                 draw(st.sampled_from(ENCODINGS)), draw(st.integers(0, 255)))


@st.composite
def hostile_image(draw, now: float, timeout: float) -> Image:
    """Draw an image that must be rejected (or be stale): empty, short, odd encoding, stamp."""
    kind = draw(st.sampled_from(['empty', 'short', 'encoding', 'step', 'stamp']))
    encoding = draw(st.sampled_from(ENCODINGS))
    if kind == 'empty':
        w, h = draw(st.sampled_from([(0, 0), (0, 10), (10, 0)]))
        return image(now, w, h, encoding)
    if kind == 'stamp':
        return image(draw(bad_stamp(now, timeout)), 16, 8, encoding)
    msg = image(now, draw(st.integers(1, 64)), draw(st.integers(1, 64)), encoding)
    if kind == 'short':
        msg.width = msg.width + draw(st.integers(1, 1 << 20))  # declares more than it holds
        msg.step = msg.width * CHANNELS[encoding]
    elif kind == 'step':
        msg.step = draw(st.integers(0, max(0, msg.step - 1)))
    else:
        msg.encoding = draw(st.text(max_size=10).filter(lambda s: s not in ENCODINGS))
    return msg


def local_maps(t: float, size: int = 64, resolution: float = 0.25,
               origin=(-2.0, -8.0, 0.0), quaternion=(0.0, 0.0, 0.0, 1.0)) -> LocalMaps:
    """Return well-formed LocalMaps of flat, observed ground."""
    data = msgs.LocalMapsData(np.full((size, size, 3), 80, np.uint8),
                              np.zeros((4, size, size), np.float32),
                              np.ones((size, size), np.uint8), resolution,
                              np.array(origin, float), np.array(quaternion, float), 'odom', t)
    return msgs.numpy_to_local_maps(data)


@st.composite
def hostile_local_maps(draw, now: float, timeout: float) -> LocalMaps:
    """Draw LocalMaps that must be rejected (or be stale)."""
    kind = draw(st.sampled_from(['empty', 'size', 'resolution', 'origin', 'orientation',
                                 'stamp', 'frame', 'heights']))
    if kind == 'stamp':
        return local_maps(draw(bad_stamp(now, timeout)))
    msg = local_maps(now, size=draw(st.integers(1, 16)))
    if kind == 'frame':  # not the odometry's frame
        msg.header.frame_id = draw(st.sampled_from(['map', 'vehicle', '']))
        return msg
    if kind == 'heights':  # finite but absurd (beyond limits.max_height)
        heights = np.zeros((4, msg.height, msg.width), np.float32)
        heights[draw(st.integers(0, 3))] = draw(st.sampled_from([1e30, -3e4, 1e4]))
        msg.heights = heights.ravel().tolist()
        return msg
    if kind == 'empty':
        msg.width, msg.height = draw(st.sampled_from([(0, 0), (0, 4), (4, 0)]))
        msg.rgb, msg.heights, msg.valid = [], [], []
    elif kind == 'size':
        msg.width = msg.width + draw(st.integers(1, 1000))
    elif kind == 'resolution':
        msg.resolution = float(draw(st.one_of(NONFINITE, st.floats(-1e30, 0.0199),
                                              st.floats(5.01, 1e30))))
    elif kind == 'origin':
        msg.origin.position.x = float(draw(st.one_of(NONFINITE, st.floats(1.01e5, 1e38))))
    else:
        msg.origin.orientation.w = float(draw(st.sampled_from([0.0, 1.5, math.nan])))
    return msg


@st.composite
def hostile_cloud(draw, max_points: int) -> PointCloud2:
    """Draw a malformed or over-large PointCloud2 (sizes, fields, datatypes, values)."""
    kind = draw(st.sampled_from(['fields', 'datatype', 'step', 'short', 'large', 'values',
                                 'garbage']))
    n = draw(st.integers(1, 200))
    xyz = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1))).uniform(
        -50, 50, (n, 3)).astype(np.float32)
    msg = msgs.arrays_to_pointcloud2({'x': xyz[:, 0], 'y': xyz[:, 1], 'z': xyz[:, 2],
                                      'time': np.zeros(n, np.float32)},
                                     msgs.make_header(draw(st.floats(0, 2e9)), 'velodyne_1'))
    if kind == 'fields':
        keep = draw(st.sets(st.integers(0, len(msg.fields) - 1), max_size=2))
        msg.fields = [f for i, f in enumerate(msg.fields) if i in keep]
    elif kind == 'datatype':
        f = msg.fields[draw(st.integers(0, 2))]
        f.datatype = draw(st.integers(9, 255))
    elif kind == 'step':
        msg.point_step = draw(st.integers(0, 11))
    elif kind == 'short':
        msg.width = msg.width + draw(st.integers(1, 1 << 24))
    elif kind == 'large':
        msg.width, msg.height = max_points + draw(st.integers(1, 1000)), 1
    elif kind == 'values':
        bad = np.full((n, 3), draw(st.one_of(NONFINITE, st.floats(1e6, 3e38))), np.float32)
        msg = msgs.arrays_to_pointcloud2({'x': bad[:, 0], 'y': bad[:, 1], 'z': bad[:, 2]},
                                         msg.header, layout=msgs.VELODYNE_FIELDS[:3])
    else:
        msg.fields = [PointField(name=draw(st.text(max_size=4)), offset=draw(st.integers(0, 64)),
                                 datatype=draw(st.integers(0, 255)), count=1)
                      for _ in range(draw(st.integers(0, 4)))]
        msg.data = draw(st.binary(max_size=512))
        msg.width, msg.height = draw(st.integers(0, 1 << 20)), draw(st.integers(0, 4))
        msg.point_step, msg.row_step = draw(st.integers(0, 64)), draw(st.integers(0, 1 << 16))
    return msg
