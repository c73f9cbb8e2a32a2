"""bag_replay_node: plays a ROS 1 (TartanDrive) or ROS 2 bag onto ROS 2 topics, with /clock.

Reads through rosbags (``piaug_nav.core.replay.bag``), publishes each message's Jazzy CDR bytes as
they are (no Python deserialisation, so 57k-point clouds at 10 Hz cost little) on its output
topic (reliable; transient local for ``latched``), and ``/clock`` for ``use_sim_time``. The
recorded ``/cmd`` goes to ``/recorded/cmd`` by default. A type without an installed Python
message class (TartanDrive's ``racepak/rp_wheel_encoders``) is skipped with one warning.
``~/stats`` (std_msgs/String, JSON) and the log say every ``stats_period`` how many messages
were late (published more than ``late_tolerance`` after their due time). A missing,
unindexed or truncated bag stops the node with one line and exit code 2; at the end of the
bag the node exits 0 (``exit_when_done``), writing ``stats_file``.
"""

import json
import pathlib
import sys
import threading
import time

import rclpy
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from piaug_nav.core import health
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import write_text_atomic
from piaug_nav.core.replay.bag import BagError, BagSource, ReplayConfig
from piaug_nav.core.replay.player import play, ReplayStats
from piaug_nav.ros import diagnostics
from piaug_nav.ros.common import message_class, run_node
from piaug_nav.ros.params import declare_config

exit_code = 0


class BagReplayNode(Node):
    """Convert (already done by the core), publish on schedule, report lateness."""

    def __init__(self) -> None:
        super().__init__('bag_replay_node')
        self.cfg = declare_config(self, ReplayConfig())
        if self.cfg.stats_file:  # written at exit: a folder it cannot have is a start-up error
            folder = pathlib.Path(self.cfg.stats_file).resolve().parent
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise UserError(f'stats_file {self.cfg.stats_file}: cannot create {folder} '
                                f'({exc.strerror or exc})') from None
        self.source = BagSource(self.cfg)
        self.stats = ReplayStats(str(self.source.path), self.cfg.rate)
        self.skip, self.pubs = set(), {}
        for topic, msgtype in self.source.unknown.items():
            self._skip(topic, msgtype, 'no definition of the type in the bag or in Jazzy')
        for plan in self.source.topics:
            try:
                cls = message_class(plan.msgtype)
            except ValueError:
                self._skip(plan.out, plan.msgtype, 'registered from the bag, but no Python '
                           'message class is installed to publish it')
                continue
            qos = QoSProfile(depth=self.cfg.queue_depth, reliability=ReliabilityPolicy.RELIABLE,
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if plan.latched
                                         else DurabilityPolicy.VOLATILE))
            self.pubs[plan.out] = self.create_publisher(cls, plan.out, qos)
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) if self.cfg.clock else None
        self.stats_pub = self.create_publisher(String, '~/stats', 10)
        self.stopping = False
        self.done = False  # the final report was made
        self.create_timer(self.cfg.stats_period, self.report,
                          clock=RclClock(clock_type=ClockType.STEADY_TIME))
        renamed = [f'{p.name} -> {p.out}' for p in self.source.topics if p.name != p.out]
        self.get_logger().info(
            f'playing {self.source.path} ({self.source.duration:.1f} s, {len(self.pubs)} '
            f'topics) at rate {self.cfg.rate:g}' + (f'; {", ".join(renamed)}' if renamed else ''))
        self.diagnostics = diagnostics.attach(self)  # /diagnostics at 1 Hz (late messages)
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def _skip(self, topic: str, msgtype: str, why: str) -> None:
        self.skip.add(topic)
        self.stats.skipped[topic] = f'{msgtype}: {why}'
        self.get_logger().warning(f'skipping {topic} ({msgtype}): {why}')

    def warn(self, line: str) -> None:
        """Log a dropped or unconvertible message, throttled (the summary counts them all)."""
        self.get_logger().warning(line, throttle_duration_sec=5.0)

    def publish(self, topic: str, data: bytes) -> None:
        self.pubs[topic].publish(data)

    def publish_clock(self, t_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        self.clock_pub.publish(msg)

    def should_stop(self) -> bool:
        return self.stopping or not rclpy.ok(context=self.context)

    def run(self) -> None:
        global exit_code
        try:
            self._wait_for_subscribers()
            play(self.source, self.cfg, self.publish,
                 self.publish_clock if self.clock_pub else None, self.should_stop,
                 skip=self.skip, stats=self.stats, warn=self.warn)
        except BagError as exc:
            self.get_logger().error(str(exc))
            exit_code = 2
        except Exception as exc:  # noqa: B902 - e.g. publishing after shutdown began
            if not self.should_stop():
                self.get_logger().error(f'playback failed: {type(exc).__name__}: {exc}')
                exit_code = 1
        if self.should_stop():
            return
        self.report(final=True)
        if self.cfg.exit_when_done or exit_code:
            self.context.try_shutdown()

    def _wait_for_subscribers(self) -> None:
        end = time.monotonic() + self.cfg.wait_for_subscribers
        while time.monotonic() < end and not self.should_stop():
            if all(p.get_subscription_count() > 0 for p in self.pubs.values()):
                return
            time.sleep(0.05)

    def report(self, final: bool = False) -> None:
        if self.done and not final:
            return  # the playback thread reported and is shutting the context down
        self.done = self.done or final
        stats = self.stats
        stats.cpu_seconds = time.process_time()
        self.diagnostics.report(health.WARN if stats.late else health.OK,
                                f'behind schedule: {stats.late} late' if stats.late else '',
                                published=stats.published, late=stats.late,
                                skipped_topics=len(stats.skipped), behind_s=stats.behind)
        if final:
            self.get_logger().info(f'done: {stats.summary()}')
        elif stats.late:
            self.get_logger().warning(f'behind schedule: {stats.summary()}',
                                      throttle_duration_sec=5.0)
        try:
            self.stats_pub.publish(String(data=json.dumps(stats.as_dict())))
        except Exception:  # noqa: B902 - rclpy's RCLError once the context is shut down
            if rclpy.ok(context=self.context):
                raise

    def destroy_node(self) -> None:
        self.stopping = True
        self.thread.join(timeout=5.0)
        if self.cfg.stats_file:
            try:
                write_text_atomic(self.cfg.stats_file,
                                  json.dumps(self.stats.as_dict(), indent=1))
            except OSError as exc:  # the stats are lost, the node still stops cleanly
                self.get_logger().error(f'cannot write stats_file {self.cfg.stats_file}: '
                                        f'{exc.strerror or exc}')
        self.source.close()
        super().destroy_node()


def main(args=None) -> None:
    """Entry point of the bag_replay_node executable."""
    code = run_node(BagReplayNode, args)
    sys.exit(code or exit_code)
