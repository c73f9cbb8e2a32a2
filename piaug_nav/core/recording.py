"""MCAP ROS 2 bags of a run (``--record``), written and read with rosbags; no ROS.

``BagWriter`` writes raw CDR messages (as recorder_node receives them) into a ROS 2 bag with
the MCAP storage plugin, under ``.<bag>.partial/`` until ``close`` moves it (an interrupted
run leaves no half bag under the final name). ``read_bag`` reopens one (message counts and
deserialised messages per topic); ``piaug_nav.tools.recording_plot`` draws a recording.
"""

import dataclasses
import pathlib
import shutil
from typing import Dict, Iterable, Iterator, Mapping, Optional, Tuple

from piaug_nav.core.errors import UserError

# What a recorded run holds (topic -> type). The viewer topics (markers, height layers) are
# published only because the recorder subscribes to them.
COMMON = {
    '/mppi/status': 'piaug_msgs/msg/MPPIStatus', '/mppi/plan': 'nav_msgs/msg/Path',
    '/mppi/markers': 'visualization_msgs/msg/MarkerArray',
    '/cmd': 'geometry_msgs/msg/TwistStamped',
    '/odometry/filtered_odom': 'nav_msgs/msg/Odometry',
    '/kiss/odometry': 'nav_msgs/msg/Odometry',
    '/local_costmap': 'nav_msgs/msg/OccupancyGrid',
    '/local_maps': 'piaug_msgs/msg/LocalMaps',
    '/local_maps/mean': 'nav_msgs/msg/OccupancyGrid',
    '/local_maps/max': 'nav_msgs/msg/OccupancyGrid',
    '/local_maps/rgb': 'sensor_msgs/msg/Image',
    '/tf': 'tf2_msgs/msg/TFMessage', '/tf_static': 'tf2_msgs/msg/TFMessage',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/ros_talon/current_position': 'std_msgs/msg/Float32',
}
FIGURE8_TOPICS = {**COMMON, '/sim_node/ground_truth': 'nav_msgs/msg/Odometry'}
REPLAY_TOPICS = {**COMMON, '/recorded/cmd': 'geometry_msgs/msg/TwistStamped'}
BAG_NAME = 'recording'  # the bag directory inside a run's output directory


@dataclasses.dataclass(frozen=True)
class RecorderConfig:
    """Parameters of recorder_node."""

    bag: str = ''  # output ROS 2 bag directory (MCAP storage); required
    topics: Tuple[str, ...] = ('',)  # 'topic:pkg/msg/Type' entries
    latched: Tuple[str, ...] = ('/tf_static',)  # subscribed transient local


def parse_topics(entries: Iterable[str]) -> Dict[str, str]:
    """Return {topic: type} of 'topic:pkg/msg/Type' entries; raise ValueError if malformed."""
    out = {}
    for entry in entries:
        if not entry:
            continue
        topic, _, msgtype = entry.rpartition(':')
        if not topic or msgtype.count('/') != 2:
            raise ValueError(f'topic entry {entry!r} is not "topic:pkg/msg/Type"')
        out[topic] = msgtype
    return out


def typestore(definitions: Optional[Mapping[str, str]] = None):
    """Return the Jazzy typestore plus ``definitions`` ({type: .msg text}) registered."""
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for msgtype, text in (definitions or {}).items():
        if msgtype not in store.types:
            types.update(get_types_from_msg(text, msgtype))
    if types:
        store.register(types)
    return store


def msg_definitions(msg_dir: pathlib.Path, package: str) -> Dict[str, str]:
    """Return {pkg/msg/Name: text} of every .msg file in ``msg_dir``."""
    return {f'{package}/msg/{p.stem}': p.read_text()
            for p in sorted(pathlib.Path(msg_dir).glob('*.msg'))}


class BagWriter:
    """A ROS 2 MCAP bag being written (raw CDR in, ``close`` to finish)."""

    def __init__(self, path, topics: Mapping[str, str],
                 definitions: Optional[Mapping[str, str]] = None,
                 latched: Iterable[str] = ()) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        self.path = pathlib.Path(path)
        self.partial = self.path.parent / f'.{self.path.name}.partial'
        shutil.rmtree(self.partial, ignore_errors=True)
        self.partial.mkdir(parents=True)
        store = typestore(definitions)
        for topic, msgtype in topics.items():
            if msgtype not in store.types:
                raise ValueError(f'message type {msgtype} of {topic} has no definition')
        # the bag directory's name names its .mcap file: write it under its final name
        self.writer = Writer(self.partial / self.path.name, version=9,
                             storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections = {}
        self.counts: Dict[str, int] = {}
        latched = set(latched)
        for topic, msgtype in topics.items():
            self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=store,
                offered_qos_profiles=[_latched_qos()] if topic in latched else ())
            self.counts[topic] = 0
        self.closed = False

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """Write one raw CDR message of ``topic`` at log time ``t_ns``."""
        self.writer.write(self.connections[topic], int(t_ns), bytes(data))
        self.counts[topic] += 1

    def close(self) -> pathlib.Path:
        """Finish the bag and move it to its final name; return that path."""
        if not self.closed:
            self.closed = True
            self.writer.close()
            shutil.rmtree(self.path, ignore_errors=True)
            (self.partial / self.path.name).rename(self.path)
            self.partial.rmdir()
        return self.path


def _latched_qos():
    """Return the QoS a latched (transient local, reliable, depth 1) publisher offers."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
               zero, zero, QosLiveliness.AUTOMATIC, zero, False)


def read_counts(path) -> Dict[str, int]:
    """Return {topic: message count} of a ROS 2 bag (from its index, no deserialising)."""
    from rosbags.rosbag2 import Reader
    with _open(path, Reader) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def read_messages(path, topics: Iterable[str],
                  definitions: Optional[Mapping[str, str]] = None) -> Iterator[tuple]:
    """Yield (topic, log time ns, message) of ``topics`` in a ROS 2 bag, in log-time order."""
    from rosbags.rosbag2 import Reader
    store = typestore(definitions)
    wanted = set(topics)
    with _open(path, Reader) as reader:
        conns = [c for c in reader.connections if c.topic in wanted]
        if not conns:  # rosbags reads every connection for an empty list
            return
        for conn, t_ns, raw in reader.messages(connections=conns):
            yield conn.topic, t_ns, store.deserialize_cdr(raw, conn.msgtype)


def _open(path, reader_cls):
    path = pathlib.Path(path)
    if not (path / 'metadata.yaml').is_file():
        raise UserError(f'{path} is not a ROS 2 bag directory (no metadata.yaml)')
    return reader_cls(path)
