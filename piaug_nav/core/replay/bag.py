"""Read a ROS 1 (TartanDrive) or ROS 2 bag as ROS 2 (Jazzy) CDR bytes, per output topic.

``BagSource`` opens the bag with rosbags' ``AnyReader``, chooses topics (include, exclude),
renames them (``remap``; by default the recorded ``/cmd`` becomes ``/recorded/cmd`` so it never
shares a topic with the controller's output, DESIGN.md) and converts every message to the
Jazzy wire format: ROS 1 bytes through rosbags' byte-level converter (a ROS 1 header's ``seq``
is dropped; types differing from Jazzy are migrated field by field), ROS 2 bytes as they are.
Types that Jazzy's typestore lacks are registered from the bag's own definitions; whether a
type can be published is the node's question (``TopicPlan.skip``). A missing, unindexed,
truncated or foreign bag raises ``BagError`` (a ``UserError``) with one line.
"""

import dataclasses
import math
import pathlib
from typing import Dict, Iterator, List, NamedTuple, Optional, Tuple

from piaug_nav.core.errors import UserError

NS = 1_000_000_000


class BagError(UserError):
    """A bag that cannot be read; the message says why in one line."""


@dataclasses.dataclass(frozen=True)
class ReplayConfig:
    """Parameters of bag_replay_node (ROS names as the fields)."""

    bag: str = ''  # ROS 1 .bag file or ROS 2 bag directory
    rate: float = 1.0  # playback speed factor (2 = twice as fast as recorded)
    start_offset: float = 0.0  # s after the bag's first message
    duration: float = 0.0  # s of bag time to play; 0 = to the end
    loop: bool = False
    include: Tuple[str, ...] = ('',)  # topics to play; [''] = all (ROS has no empty list)
    exclude: Tuple[str, ...] = ('',)
    # 'from:=to' renames; the recorded command must never share the controller's topic.
    remap: Tuple[str, ...] = ('/cmd:=/recorded/cmd',)
    clock: bool = True  # publish /clock (rosgraph_msgs/Clock) for use_sim_time
    clock_period: float = 0.01  # s of bag time between /clock messages
    late_tolerance: float = 0.05  # s of wall time after its due time a message is late
    drop_late: bool = False  # False: late messages are still published (and counted)
    latched: Tuple[str, ...] = ('/tf_static', '/waypoints')  # transient-local output topics
    queue_depth: int = 10
    stats_period: float = 1.0  # s (wall) between ~/stats messages and log lines
    stats_file: str = ''  # JSON written at exit; '' = none
    wait_for_subscribers: float = 0.0  # s to wait for a subscriber on every topic first
    exit_when_done: bool = True  # False: keep the node (and its latched topics) alive

    def __post_init__(self) -> None:
        if not self.rate > 0 or self.start_offset < 0 or self.duration < 0:
            raise ValueError('rate must be > 0, start_offset and duration >= 0')
        if not (math.isfinite(self.rate) and max(self.start_offset, self.duration) <= 1e9):
            raise ValueError('rate must be finite, start_offset and duration at most 1e9 s '
                             '(duration 0 = to the end)')
        if self.clock_period <= 0 or self.late_tolerance < 0 or self.queue_depth < 1:
            raise ValueError('clock_period > 0, late_tolerance >= 0, queue_depth >= 1')
        for entry in self.remap:
            if entry and ':=' not in entry:
                raise ValueError(f'remap entry {entry!r} is not "from:=to"')


class TopicPlan(NamedTuple):
    """One bag topic: its name in the bag, the name it is published on, its type."""

    name: str
    out: str
    msgtype: str
    count: int
    latched: bool


def remap_table(entries) -> Dict[str, str]:
    """Return {from: to} of 'from:=to' entries ('' entries are ignored)."""
    return dict(e.split(':=', 1) for e in entries if e)


def _open_reader(path: pathlib.Path):
    from rosbags.typesys import get_typestore, Stores
    from piaug_nav.core.data.bagread import open_any
    if not path.exists():
        raise BagError(f'bag {path} does not exist')
    if not (path.is_file() or path.is_dir()):  # a FIFO or device: the reader would block
        raise BagError(f'bag {path} is not a regular file or a bag directory')
    try:  # a broken type definition costs its topic only (bagread.open_any)
        reader = open_any(path, get_typestore(Stores.ROS2_JAZZY))
    except Exception as exc:  # noqa: B902 - rosbags raises several types for bad files
        raise BagError(f'cannot read bag {path}: {_one_line(exc)}') from None
    return reader


def _one_line(exc: BaseException) -> str:
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return text if len(text) < 200 else text[:197] + '...'


class BagSource:
    """The selected topics of one bag as (plan, bag time ns, Jazzy CDR bytes)."""

    def __init__(self, cfg: ReplayConfig) -> None:
        if not cfg.bag:
            raise BagError('no bag given (parameter "bag")')
        self.path = pathlib.Path(cfg.bag).expanduser()
        self.cfg = cfg
        self.errors: Dict[str, str] = {}  # output topic -> why its latest message did not convert
        self.reader = _open_reader(self.path)
        try:
            self._plan(cfg)
        except BagError:
            self.close()
            raise

    def _plan(self, cfg: ReplayConfig) -> None:
        from rosbags.typesys import get_typestore, Stores
        reader = self.reader
        if not reader.connections or reader.message_count == 0:
            raise BagError(f'bag {self.path} holds no messages')
        self.bag_start, self.bag_end = reader.start_time, reader.end_time
        self.start = self.bag_start + int(round(cfg.start_offset * NS))
        if self.start > self.bag_end:
            raise BagError(f'start_offset {cfg.start_offset} s is past the end of the bag '
                           f'({(self.bag_end - self.bag_start) / NS:.1f} s)')
        self.stop = (self.bag_end + 1 if cfg.duration == 0
                     else min(self.bag_end + 1, self.start + int(round(cfg.duration * NS))))
        remap = remap_table(cfg.remap)
        include, exclude = set(cfg.include) - {''}, set(cfg.exclude) - {''}
        self.jazzy = get_typestore(Stores.ROS2_JAZZY)
        self.plans: Dict[int, TopicPlan] = {}
        self.converters = {}
        self.unknown: Dict[str, str] = {}  # topic -> type without a definition anywhere
        counts: Dict[str, int] = {}
        for c in reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        for c in reader.connections:
            if (include and c.topic not in include) or c.topic in exclude:
                continue
            converter = self._converter(c.msgtype)
            if converter is None:
                self.unknown[c.topic] = c.msgtype
                continue
            out = remap.get(c.topic, c.topic)
            self.plans[c.id] = TopicPlan(c.topic, out, c.msgtype, counts[c.topic],
                                         out in cfg.latched or c.topic in cfg.latched)
        missing = sorted(include - {c.topic for c in reader.connections})
        if missing:
            raise BagError(f'bag {self.path} has no topic {", ".join(missing)}')
        if not self.plans:
            raise BagError(f'no topic of bag {self.path} is selected for playback')

    def _converter(self, msgtype: str):
        if msgtype in self.converters:
            return self.converters[msgtype]
        from rosbags.convert.converter import generate_message_converter
        from rosbags.typesys import get_types_from_msg
        src = self.reader.typestore
        if msgtype not in src.fielddefs:
            self.converters[msgtype] = None
            return None
        if msgtype not in self.jazzy.fielddefs:  # a custom type: register the bag's definition
            text, _ = src.generate_msgdef(msgtype, ros_version=2)
            types = get_types_from_msg(text, msgtype)
            types.pop('std_msgs/msg/Header', None)
            self.jazzy.register(types)
        convert = generate_message_converter(src, self.jazzy, msgtype, msgtype, {},
                                             src_is2=self.reader.is2, dst_is2=True)
        self.converters[msgtype] = convert
        return convert

    @property
    def topics(self) -> List[TopicPlan]:
        """The selected topics, one entry per output name."""
        seen: Dict[str, TopicPlan] = {}
        for plan in self.plans.values():
            seen.setdefault(plan.out, plan)
        return list(seen.values())

    @property
    def duration(self) -> float:
        """Seconds of bag time in the selected window."""
        return max(0, min(self.stop, self.bag_end) - self.start) / NS

    def messages(self, skip: Optional[set] = None
                 ) -> Iterator[Tuple[TopicPlan, int, Optional[bytes]]]:
        """Yield (plan, bag time ns, CDR bytes) in time order; ``skip``: output names to leave.

        A message that does not convert gives ``None`` bytes (the caller counts it; why is in
        ``errors[plan.out]``, the latest failure per output topic); a bag that cannot be read
        further raises BagError.
        """
        skip = skip or set()
        conns = [c for c in self.reader.connections
                 if c.id in self.plans and self.plans[c.id].out not in skip]
        try:
            for conn, t, raw in self.reader.messages(connections=conns, start=self.start,
                                                     stop=self.stop):
                plan = self.plans[conn.id]
                yield plan, t, self._convert(plan, raw)
        except Exception as exc:  # noqa: B902 - truncated chunk, bad record, ...
            raise BagError(f'cannot read bag {self.path}: {_one_line(exc)}') from None

    def _convert(self, plan: TopicPlan, raw) -> Optional[bytes]:
        try:
            return bytes(self.converters[plan.msgtype](raw))
        except Exception as exc:  # noqa: B902 - one malformed message must not end the playback
            self.errors[plan.out] = f'{type(exc).__name__}: {_one_line(exc)}'
            return None

    def close(self) -> None:
        """Close the bag."""
        try:
            self.reader.close()
        except Exception:  # noqa: B902 - closing a half-open reader
            pass
