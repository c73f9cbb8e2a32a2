"""What ``monitor_node`` records, and reading it back (no ROS).

The record file (``.npz``, written atomically every ``flush_period`` and at exit) holds, for
every recorded topic with key ``k`` (``topic_key``): ``k__wall`` (N,) wall receive time (s,
``time.time()``), ``k__clock`` (N,) the monitor's ROS clock at receipt (s; sim time with
``use_sim_time``), ``k__stamp`` (N,) the header stamp (s, NaN without a header),
``k__values`` (N, M) the fields of ``VALUE_FIELDS`` for its type and, for a Path, ``k__xy``
(N, P, 2) the poses' positions (NaN padded). ``__topics__`` is a JSON {topic: type}.
"""

import dataclasses
import json
import pathlib
import re
from typing import Dict, NamedTuple, Tuple

import numpy as np

VALUE_FIELDS = {  # type -> names of the columns of k__values
    'geometry_msgs/msg/TwistStamped': ('throttle', 'steer'),
    'piaug_msgs/msg/MPPIStatus': ('status', 'solve_time_ms', 'waypoint_index', 'throttle',
                                  'steer', 'waypoint_distance', 'encode_time_ms', 'stalled',
                                  'missed'),
    'nav_msgs/msg/Odometry': ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw', 'vx', 'vy', 'vz'),
}
PATH_TYPE = 'nav_msgs/msg/Path'
PATH_POSES = 60  # poses kept per Path message (a 50-step plan fits)


@dataclasses.dataclass(frozen=True)
class MonitorConfig:
    """Parameters of monitor_node."""

    # 'topic:package/msg/Type' entries; absolute topic names are used as given.
    topics: Tuple[str, ...] = ('/mppi/status:piaug_msgs/msg/MPPIStatus',)
    record_file: str = ''  # '' = do not record
    graph_file: str = ''  # '' = do not write the graph status
    flush_period: float = 5.0  # s (wall) between record writes
    graph_period: float = 0.5  # s (wall) between graph status writes

    def __post_init__(self) -> None:
        if not (self.flush_period > 0 and self.graph_period > 0):
            raise ValueError(f'flush_period and graph_period must be > 0 s, got '
                             f'{self.flush_period}, {self.graph_period}')


def topic_key(topic: str) -> str:
    """Return the npz key stem of a topic name ('/mppi/status' -> 'mppi_status')."""
    return re.sub(r'[^A-Za-z0-9]+', '_', topic).strip('_') or 'root'


def parse_topics(entries) -> Dict[str, str]:
    """Return {topic: type} of 'topic:pkg/msg/Type' entries; raise ValueError if malformed."""
    out = {}
    for entry in entries:
        topic, sep, msgtype = entry.rpartition(':')
        if not sep or not topic or msgtype.count('/') != 2:
            raise ValueError(f'topic entry {entry!r} is not "topic:package/msg/Type"')
        out[topic] = msgtype
    return out


class TopicRecord(NamedTuple):
    """One topic's record: wall (N,), clock (N,), stamp (N,), values (N, M), xy or None."""

    msgtype: str
    wall: np.ndarray
    clock: np.ndarray
    stamp: np.ndarray
    values: np.ndarray
    xy: np.ndarray

    def column(self, name: str) -> np.ndarray:
        """Return the values column ``name`` of this topic's type."""
        return self.values[:, VALUE_FIELDS[self.msgtype].index(name)]

    def __len__(self) -> int:
        return len(self.wall)


def load_records(path) -> Dict[str, TopicRecord]:
    """Return {topic: TopicRecord} of a monitor record file ({} if it does not exist)."""
    path = pathlib.Path(path)
    if not path.is_file():
        return {}
    with np.load(path) as data:
        topics = json.loads(str(data['__topics__']))
        out = {}
        for topic, msgtype in topics.items():
            k = topic_key(topic)
            xy = data[f'{k}__xy'] if f'{k}__xy' in data else np.zeros((0, 0, 2))
            out[topic] = TopicRecord(msgtype, data[f'{k}__wall'], data[f'{k}__clock'],
                                     data[f'{k}__stamp'], data[f'{k}__values'], xy)
    return out
