"""Open ROS 1 and ROS 2 bags with rosbags and decode the messages extraction needs to numpy.

``AnyReader`` registers every type from the definitions a bag stores (ROS 1 bags always
embed them, custom racepak and grid_map types included; ROS 2 bags since format 8); for a
bag without definitions the stock store for its format (``Stores.ROS1_NOETIC`` or
``Stores.ROS2_JAZZY``, passed explicitly) is used. Topics whose type cannot be decoded are
skipped (one warning lists them). A message's time is its header stamp when it has one above
1000 s (the lab converter's test), else the bag's receive time.
"""

import functools
import os
import pathlib
import struct
from typing import Dict, Iterator, List, NamedTuple, Optional, Tuple

import numpy as np
import yaml

from piaug_nav.core.errors import one_line, UserError
from piaug_nav.core.pointcloud import cloud_columns

_IMAGE_CHANNELS = {'rgb8': (0, 1, 2), 'bgr8': (2, 1, 0), 'rgba8': (0, 1, 2),
                   'bgra8': (2, 1, 0), 'mono8': (0, 0, 0), '8UC3': (0, 1, 2),
                   '8UC1': (0, 0, 0)}
_IMAGE_DEPTH = {'rgb8': 3, 'bgr8': 3, 'rgba8': 4, 'bgra8': 4, 'mono8': 1, '8UC3': 3, '8UC1': 1}
IMAGE_ENCODINGS = tuple(_IMAGE_CHANNELS)  # what :func:`image` decodes
MIN_STAMP_NS = 1000 * 10 ** 9


class BagError(UserError):
    """A bag that cannot be read (missing, not a bag, truncated, corrupt)."""


def bag_format(path: pathlib.Path) -> str:
    """Return 'ros1' (a .bag file) or 'ros2' (a bag directory); raise BagError otherwise."""
    if path.is_dir() and (path / 'metadata.yaml').is_file():
        return 'ros2'
    if path.is_file() and path.suffix == '.bag':
        return 'ros1'
    if not path.exists():
        raise BagError(f'{path} does not exist')
    raise BagError(f'{path} is neither a ROS 1 .bag file nor a ROS 2 bag directory')


def open_bag(path: pathlib.Path):
    """Return an opened ``AnyReader`` for a bag; raise BagError with a one-line reason.

    A bag whose stored type definitions do not all parse is opened again without the broken
    ones (:func:`open_any`): their topics are then undecodable, the rest reads as usual.
    """
    from rosbags.typesys import get_typestore, Stores
    fmt = bag_format(path)
    store = get_typestore(Stores.ROS1_NOETIC if fmt == 'ros1' else Stores.ROS2_JAZZY)
    try:
        return open_any(path, store)
    except UnicodeDecodeError:  # rosbags decoding a header of bytes that are no bag's
        raise BagError(f'cannot read {path}: not a ROS 1 bag or ROS 2 bag directory (its '
                       'header does not decode)') from None
    except (AssertionError, struct.error):  # a record running past the end of the file
        raise BagError(f'cannot read {path}: corrupt or truncated (a record does not fit the '
                       'file)') from None
    except Exception as exc:  # rosbags raises its own errors, struct and OS errors
        raise BagError(f'cannot read {path}: {one_line(exc)}') from None


def _check_file_list(path: pathlib.Path) -> None:
    """Refuse a ROS 2 bag whose ``metadata.yaml`` lists one storage file twice.

    rosbags reads each listed file, so every message of it would be counted, extracted and
    replayed twice (stamps running backwards). An unreadable metadata file is left to rosbags.
    """
    try:
        info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        files = [os.path.normpath(str(f)) for f in info['relative_file_paths']]
    except Exception:  # noqa: B902 - rosbags names what is wrong with it
        return
    twice = sorted({f for f in files if files.count(f) > 1})
    if twice:
        raise BagError(f'its metadata.yaml lists {", ".join(twice)} more than once '
                       '(relative_file_paths): each message would be read as many times')


def open_any(path: pathlib.Path, default_typestore):
    """Return an opened ``AnyReader`` of one bag, tolerant of broken type definitions.

    rosbags' reader refuses the whole bag when one connection's stored definition does not
    parse or does not match its digest (a garbled custom type on a topic nobody uses). Then
    the bag is opened again by a subclass (:func:`_tolerant_reader`) that registers every
    definition it can and lists the others in ``reader.broken`` ('topic (type): reason');
    otherwise ``reader.broken`` is empty. Other errors propagate as rosbags raises them. A
    ROS 2 bag whose metadata lists one storage file twice is refused (BagError).
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import TypesysError
    if path.is_dir():
        _check_file_list(path)
    reader = AnyReader([path], default_typestore=default_typestore)
    try:
        reader.open()
        reader.broken = []
        return reader
    except Exception as exc:  # noqa: B902 - AnyReaderError wraps the typesys errors
        if not isinstance(exc.__cause__ or exc.__context__, TypesysError) and \
                'hash mismatch' not in str(exc) and 'is unknown' not in str(exc):
            raise
    reader = _tolerant_reader()([path], default_typestore=default_typestore)
    reader.open()
    return reader


def _connection_types(connection) -> dict:
    """Return the types of one connection's stored definition (rosbags' parsers)."""
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import get_types_from_idl, get_types_from_msg
    definition = connection.msgdef
    if definition.format == MessageDefinitionFormat.MSG:
        return get_types_from_msg(definition.data, connection.msgtype)
    sep = '=' * 80 + '\n'
    types: dict = {}
    parts = definition.data.split(sep)[1:] if definition.data.startswith(f'{sep}IDL: ') \
        else ['IDL: \n' + definition.data]
    for part in parts:
        types.update(get_types_from_idl(part.split('\n', 1)[1]))
    return types


@functools.lru_cache(maxsize=None)
def _tolerant_reader():
    """Return the ``AnyReader`` subclass of :func:`open_any` (made once, rosbags loaded late)."""
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import get_typestore, Stores

    class TolerantReader(AnyReader):
        """``AnyReader`` whose typestore holds every stored definition that parses."""

        def _open(self) -> None:
            for sub in self.readers:
                self.stack.enter_context(sub)
            self.connections = [c for sub in self.readers for c in sub.connections]
            types: dict = {}
            self.broken: List[str] = []
            for con in self.connections:
                if con.msgdef.format == MessageDefinitionFormat.NONE:
                    continue
                try:  # the definition parses, its types register and match the digest
                    candidate = {**types, **_connection_types(con)}
                    store = get_typestore(Stores.EMPTY)
                    store.register(candidate)
                    digest = store.hash_rihs01(con.msgtype) if self.is2 else \
                        store.generate_msgdef(con.msgtype)[1]
                    if con.digest and digest != con.digest:
                        raise ValueError('its definition does not match its digest')
                except Exception as exc:  # noqa: B902 - rosbags' parsers raise many types
                    self.broken.append(f'{con.topic} ({con.msgtype}): {one_line(exc)}')
                    continue
                types = candidate
            self.typestore = get_typestore(Stores.EMPTY)
            self.typestore.register(types)
            self.broken = sorted(set(self.broken))

    return TolerantReader


class Selection(NamedTuple):
    """The connections of the wanted topics and what was left out."""

    connections: Dict[str, list]  # wanted topic -> its connections
    missing: List[str]  # wanted topics the bag does not have
    undecodable: List[str]  # 'topic (type)' without a type definition
    ignored: List[str]  # topics in the bag nobody asked for


def select(reader, topics: List[str]) -> Selection:
    """Split a bag's connections into wanted (decodable), undecodable and ignored topics."""
    known = set(reader.typestore.fielddefs)
    wanted: Dict[str, list] = {}
    undecodable, ignored = [], []
    for con in reader.connections:
        if con.topic not in topics:
            ignored.append(con.topic)
        elif con.msgtype not in known:
            undecodable.append(f'{con.topic} ({con.msgtype})')
        else:
            wanted.setdefault(con.topic, []).append(con)
    missing = [t for t in topics if t not in wanted]
    return Selection(wanted, missing, sorted(set(undecodable)), sorted(set(ignored)))


def messages(reader, connections: list) -> Iterator[Tuple[str, int, object]]:
    """Yield (topic, bag time ns, message) in bag order; raise BagError on a corrupt record."""
    try:
        for con, t, raw in reader.messages(connections=connections):
            yield con.topic, int(t), reader.deserialize(raw, con.msgtype)
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f'corrupt or truncated data: {one_line(exc)}') from None


def stamp_ns(msg: object, bag_time: int) -> int:
    """Return the header stamp in ns if the message has a plausible one, else the bag time."""
    header = getattr(msg, 'header', None)
    if header is None and hasattr(msg, 'info'):  # grid_map_msgs/GridMap keeps it in info
        header = getattr(msg.info, 'header', None)
    if header is not None:
        ns = int(header.stamp.sec) * 10 ** 9 + int(header.stamp.nanosec)
        if ns > MIN_STAMP_NS:
            return ns
    return bag_time


def _vector(v) -> List[float]:
    return [float(v.x), float(v.y), float(v.z)]


def odometry(msg) -> np.ndarray:
    """Return (13,) position (3), quaternion x, y, z, w (4), linear (3), angular (3)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    t = msg.twist.twist
    return np.array(_vector(p) + [float(q.x), float(q.y), float(q.z), float(q.w)]
                    + _vector(t.linear) + _vector(t.angular))


def command(msg) -> np.ndarray:
    """Return (2,) [throttle, steer] = [linear.x, angular.z] of a TwistStamped (or Twist)."""
    twist = getattr(msg, 'twist', msg)
    return np.array([float(twist.linear.x), float(twist.angular.z)])


def scalar(msg) -> float:
    """Return the ``data`` of a std_msgs/Float32 (or Float64)."""
    return float(msg.data)


def image(msg) -> np.ndarray:
    """Return an (H, W, 3) uint8 RGB copy of an 8-bit sensor_msgs/Image; ValueError if not."""
    if msg.encoding not in _IMAGE_CHANNELS:
        raise ValueError(f'image encoding {msg.encoding!r} is not 8-bit colour or mono')
    depth = _IMAGE_DEPTH[msg.encoding]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if step < w * depth or len(data) < step * h:
        raise ValueError(f'image {w}x{h} {msg.encoding}: {len(data)} bytes are too few')
    rows = data[:step * h].reshape(h, step)[:, :w * depth].reshape(h, w, depth)
    return np.ascontiguousarray(rows[:, :, list(_IMAGE_CHANNELS[msg.encoding])])


def cloud(msg) -> Tuple[np.ndarray, Optional[np.ndarray]]:
    """Return (points (N, 3) float64, per-point time (N,) s or None) of a PointCloud2.

    Decoded by the nodes' decoder (:func:`piaug_nav.core.pointcloud.cloud_columns`); a
    malformed cloud raises its InvalidInput (a ValueError).
    """
    columns = cloud_columns(msg, ('x', 'y', 'z'), optional=('time',))
    xyz = np.stack([columns['x'], columns['y'], columns['z']], axis=1).astype(np.float64)
    times = columns['time'].astype(np.float64) if 'time' in columns else None
    return xyz, times


def gridmap(msg, layer_names: Tuple[str, ...], fallback: str,
            empty_value: float) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return (heights (4, H, W) min, max, mean, std, valid (H, W)) of a grid_map_msgs/GridMap.

    Layers named min/max/mean/std are used when present; otherwise ``fallback`` gives min,
    max and mean and std is 0. Each layer is reshaped to (dim[0].size, dim[1].size) as the
    lab's parser does; cells with |value| >= ``empty_value`` or non-finite are empty.
    """
    layers = list(msg.layers)

    def layer(name: str) -> np.ndarray:
        array = msg.data[layers.index(name)]
        dims = array.layout.dim
        shape = (int(dims[0].size), int(dims[1].size))
        return np.asarray(array.data, dtype=np.float64).reshape(shape)

    if all(name in layers for name in layer_names):
        stack = np.stack([layer(name) for name in layer_names])
    elif fallback in layers:
        base = layer(fallback)
        stack = np.stack([base, base, base, np.zeros_like(base)])
    else:
        raise ValueError(f'GridMap has neither {"/".join(layer_names)} nor {fallback!r} '
                         f'layers (has {layers})')
    valid = np.isfinite(stack).all(axis=0) & (np.abs(stack[:3]) < empty_value).all(axis=0)
    return np.where(valid, stack, 0.0), valid
