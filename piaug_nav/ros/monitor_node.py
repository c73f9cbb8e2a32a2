"""monitor_node: records topics (receive times, stamps, a few fields) and the node graph.

The supervised runs (``piaug figure8``, ``piaug replay``) learn what happens in the graph
through this node, so the core never imports rclpy. Every ``topics`` entry
(``topic:pkg/msg/Type``) is subscribed (reliable, depth 50); messages whose first field is a
header are taken raw and only their stamp is read, unless ``experiments.records`` lists
fields for the type. The record (see ``piaug_nav.core.records``) is written
atomically every ``flush_period`` and at exit; the graph status JSON (node names, message
counts, the last values per topic, the ROS clock) every ``graph_period``.
"""

import json
import math
import sys
import time
from typing import Dict, List

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from piaug_nav.core import records as rec
from piaug_nav.core.control import MISS_REASON, STALL_REASON
from piaug_nav.core.fileio import atomic_path, write_text_atomic
from piaug_nav.ros import diagnostics
from piaug_nav.ros.common import message_class, raw_stamp, run_node
from piaug_nav.ros.params import declare_config

QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
# No QoS event handlers: rclpy's default ones (incompatible QoS / type warnings) are two
# waitables per subscription that the executor visits on every message; without them this
# node's executor costs about a third less CPU per message (12 subscriptions, 3000 messages:
# 0.75-0.81 s against 1.13-1.25 s). A topic that delivers nothing shows as 0 messages in
# the record and in the reports built on it.
NO_EVENTS = SubscriptionEventCallbacks(use_default_callbacks=False)


def header_first(cls) -> bool:
    """Tell whether the first field is a std_msgs/Header (its stamp leads the CDR)."""
    fields = list(cls.get_fields_and_field_types().items())
    return bool(fields) and fields[0][1] == 'std_msgs/Header'


def _values(msgtype: str, msg) -> List[float]:
    if msgtype == 'geometry_msgs/msg/TwistStamped':
        return [msg.twist.linear.x, msg.twist.angular.z]
    if msgtype == 'piaug_msgs/msg/MPPIStatus':
        return [msg.status, msg.solve_time_ms, msg.waypoint_index, msg.throttle, msg.steer,
                msg.waypoint_distance, msg.encode_time_ms,
                float(msg.reason.startswith(STALL_REASON)), float(MISS_REASON in msg.reason)]
    p, q, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
    return [p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z]


class _Topic:
    def __init__(self, msgtype: str) -> None:
        self.msgtype = msgtype
        self.rows: List[tuple] = []
        self.xy: List[np.ndarray] = []
        self.width = len(rec.VALUE_FIELDS.get(msgtype, ()))


class MonitorNode(Node):
    """Subscribe, keep rows in memory, write the record and the graph status."""

    def __init__(self) -> None:
        super().__init__('monitor_node')
        self.cfg = declare_config(self, rec.MonitorConfig())
        try:
            wanted = rec.parse_topics(self.cfg.topics)
        except ValueError as exc:
            from piaug_nav.core.errors import UserError
            raise UserError(str(exc)) from None
        self.topics: Dict[str, _Topic] = {}
        for topic, msgtype in wanted.items():
            try:
                cls = message_class(msgtype)
            except ValueError as exc:
                self.get_logger().warning(f'not recording {topic}: {exc}')
                continue
            self.topics[topic] = entry = _Topic(msgtype)
            raw = msgtype not in rec.VALUE_FIELDS and msgtype != rec.PATH_TYPE
            if raw and header_first(cls):
                callback = self._raw_callback(entry)
            else:
                callback = self._callback(entry)
            self.create_subscription(cls, topic, callback, QOS, raw=raw and header_first(cls),
                                     event_callbacks=NO_EVENTS)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        if self.cfg.graph_file:
            self.create_timer(self.cfg.graph_period, self.write_graph, clock=wall)
        if self.cfg.record_file:
            self.create_timer(self.cfg.flush_period, self.write_record, clock=wall)
        self.diagnostics = diagnostics.attach(self)  # /diagnostics at 1 Hz
        self.get_logger().info(f'recording {len(self.topics)} topics')

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _raw_callback(self, entry: _Topic):
        def on_raw(raw: bytes) -> None:
            entry.rows.append((time.time(), self.now(), raw_stamp(raw)))
        return on_raw

    def _callback(self, entry: _Topic):
        def on_msg(msg) -> None:
            header = getattr(msg, 'header', None)
            stamp = (header.stamp.sec + header.stamp.nanosec * 1e-9) if header else math.nan
            if entry.msgtype == 'rosgraph_msgs/msg/Clock':
                stamp = msg.clock.sec + msg.clock.nanosec * 1e-9
            row = (time.time(), self.now(), stamp)
            if entry.width:
                row += tuple(float(v) for v in _values(entry.msgtype, msg))
            if entry.msgtype == rec.PATH_TYPE:
                xy = np.full((rec.PATH_POSES, 2), np.nan)
                for i, pose in enumerate(msg.poses[:rec.PATH_POSES]):
                    xy[i] = pose.pose.position.x, pose.pose.position.y
                entry.xy.append(xy)
            entry.rows.append(row)
        return on_msg

    def write_graph(self) -> None:
        nodes = sorted((ns.rstrip('/') + '/' + name) for name, ns in
                       self.get_node_names_and_namespaces())
        status = {'wall': time.time(), 'clock': self.now(), 'nodes': nodes,
                  'counts': {t: len(e.rows) for t, e in self.topics.items()},
                  'last': {t: list(e.rows[-1]) for t, e in self.topics.items() if e.rows}}
        write_text_atomic(self.cfg.graph_file, json.dumps(status))

    def write_record(self) -> None:
        arrays = {'__topics__': np.array(json.dumps(
            {t: e.msgtype for t, e in self.topics.items()}))}
        for topic, e in self.topics.items():
            k = rec.topic_key(topic)
            rows = np.array(e.rows, dtype=np.float64).reshape(len(e.rows), 3 + e.width)
            arrays[f'{k}__wall'], arrays[f'{k}__clock'] = rows[:, 0], rows[:, 1]
            arrays[f'{k}__stamp'], arrays[f'{k}__values'] = rows[:, 2], rows[:, 3:]
            if e.msgtype == rec.PATH_TYPE:
                arrays[f'{k}__xy'] = np.array(e.xy).reshape(len(e.xy), rec.PATH_POSES, 2)
        with atomic_path(self.cfg.record_file) as tmp:
            with open(tmp, 'wb') as f:
                np.savez(f, **arrays)

    def destroy_node(self) -> None:
        if self.cfg.record_file:
            self.write_record()
        if self.cfg.graph_file:
            try:
                self.write_graph()
            except Exception:  # noqa: B902 - the context may already be shut down
                pass
        super().destroy_node()


def main(args=None) -> None:
    """Entry point of the monitor_node executable."""
    sys.exit(run_node(MonitorNode, args))
