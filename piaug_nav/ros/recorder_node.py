"""recorder_node: topics -> an MCAP ROS 2 bag (``piaug replay/figure8 --record``).

Parameters: ``RecorderConfig`` (``bag`` directory, ``topics`` as 'topic:pkg/msg/Type',
``latched`` topics subscribed transient local). Every message is taken raw (CDR bytes, no
deserialising) and written by ``piaug_nav.core.recording.BagWriter`` at its receive time on the
node clock (the simulated or bag clock under use_sim_time; what arrives before the first
/clock is held and written at the first clock time, so a bag has one time base). Types of
piaug_msgs are
registered from the installed .msg files. The bag gets its final name at exit (SIGINT);
a topic whose type is not installed is left out with one warning. Subscriptions are reliable,
as rosbag2's are by default, and follow the publishers as rosbag2 does: once a publisher of
a topic offers only best effort (sensor drivers do), that topic is subscribed best effort
instead (checked every second, one log line), since a reliable subscription would get none
of its messages. Run it as
``python -m piaug_nav.ros.recorder_node --ros-args -p bag:=... -p topics:=[...]``.
"""

import pathlib
import sys

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from piaug_nav.core import recording
from piaug_nav.core.errors import UserError
from piaug_nav.ros import diagnostics
from piaug_nav.ros.common import message_class, run_node
from piaug_nav.ros.params import declare_config

QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def installed_definitions() -> dict:
    """Return {type: .msg text} of the installed piaug_msgs (the Jazzy store has the rest)."""
    from ament_index_python.packages import get_package_share_directory
    share = pathlib.Path(get_package_share_directory('piaug_msgs'))
    return recording.msg_definitions(share / 'msg', 'piaug_msgs')


class RecorderNode(Node):
    """Subscribe raw, write the bag."""

    def __init__(self) -> None:
        super().__init__('recorder_node')
        self.cfg = declare_config(self, recording.RecorderConfig())
        try:
            wanted = recording.parse_topics(self.cfg.topics)
        except ValueError as exc:
            raise UserError(str(exc)) from None
        if not self.cfg.bag or not wanted:
            raise UserError('recorder_node needs bag and topics')
        topics = {}
        for topic, msgtype in wanted.items():
            try:
                topics[topic] = message_class(msgtype)
            except ValueError as exc:
                self.get_logger().warning(f'not recording {topic}: {exc}')
        self.held = []  # (topic, raw) received before the clock started
        self.writer = recording.BagWriter(self.cfg.bag, {t: wanted[t] for t in topics},
                                          installed_definitions(), self.cfg.latched)
        self.subscriptions_by_topic = {
            topic: self.create_subscription(cls, topic, self._callback(topic),
                                            LATCHED if topic in self.cfg.latched else QOS,
                                            raw=True)
            for topic, cls in topics.items()}
        self.classes = topics
        self.best_effort = set()  # topics subscribed best effort (a publisher offers no more)
        self.create_timer(1.0, self.adapt_qos)
        self.adapt_qos()
        self.diagnostics = diagnostics.attach(self)
        self.get_logger().info(f'recording {len(topics)} topics to {self.cfg.bag}')

    def adapt_qos(self) -> None:
        """Subscribe a topic best effort once one of its publishers offers only that."""
        for topic, sub in list(self.subscriptions_by_topic.items()):
            if topic in self.best_effort or topic in self.cfg.latched:
                continue
            offered = [p.qos_profile.reliability for p in
                       self.get_publishers_info_by_topic(topic)]
            if ReliabilityPolicy.BEST_EFFORT not in offered:
                continue
            self.destroy_subscription(sub)
            self.subscriptions_by_topic[topic] = self.create_subscription(
                self.classes[topic], topic, self._callback(topic), BEST_EFFORT, raw=True)
            self.best_effort.add(topic)
            self.get_logger().info(f'recording {topic} best effort: a publisher offers no '
                                   'more')

    def _callback(self, topic: str):
        def on_raw(raw: bytes) -> None:
            now = self.get_clock().now().nanoseconds
            if now == 0:  # use_sim_time before the first /clock: hold it
                self.held.append((topic, raw))
                return
            for held_topic, held_raw in self.held:
                self.writer.write(held_topic, now, held_raw)
            self.held.clear()
            self.writer.write(topic, now, raw)
        return on_raw

    def destroy_node(self) -> None:
        for topic, raw in self.held:  # the clock never started: time 0
            self.writer.write(topic, 0, raw)
        path = self.writer.close()
        total = sum(self.writer.counts.values())
        print(f'[recorder_node] wrote {total} messages to {path}', file=sys.stderr)
        super().destroy_node()


def main(args=None) -> None:
    """Entry point of the recorder_node executable."""
    sys.exit(run_node(RecorderNode, args))


if __name__ == '__main__':
    main()
