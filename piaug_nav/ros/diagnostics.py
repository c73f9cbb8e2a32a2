"""/diagnostics for every node: one diagnostic_msgs/DiagnosticArray per second (wall clock).

``attach(node, required=...)``, called at the end of a node's ``__init__``, wraps every
subscription and timer callback the node created so far (arrival count, age, rate and the
callback's duration per topic; the duration per timer), and starts the 1 Hz publisher. The
bookkeeping is ``piaug_nav.core.health`` (no ROS). A node adds its own verdict and values with
``Diagnostics.report`` (mppi_node: ``Diagnostics.controller``) and counts a dropped or
malformed message by passing its warning text to ``Diagnostics.warned``. The status name is
the node's name; ``hardware_id`` is empty (this is software health). Every message also says,
per topic the node publishes or subscribes, how many endpoints its publishers or
subscriptions have matched (``piaug_nav.core.discovery``: "/local_costmap subscribers
matched: 2"), which is what sim_node waits for before its lockstep starts.
"""

import time
from typing import Iterable, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.subscription import Subscription

from piaug_nav.core import discovery, health
from piaug_nav.core.health import Health, HealthConfig

TOPIC = '/diagnostics'


class Diagnostics:
    """The node side of :class:`piaug_nav.core.health.Health`."""

    def __init__(self, node: Node, required: Iterable[str] = (),
                 config: HealthConfig = HealthConfig()) -> None:
        self.node = node
        self.health = Health(config, [node.resolve_topic_name(t).lstrip('/')
                                      for t in required])
        self.pub = node.create_publisher(DiagnosticArray, TOPIC, 10)
        for sub in list(node.subscriptions):
            self._wrap_subscription(sub)
        for timer in list(node.timers):
            self._wrap_timer(timer)
        self.timer = node.create_timer(config.period, self.publish,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _wrap_subscription(self, sub: Subscription) -> None:
        name, callback = sub.topic_name.lstrip('/'), sub.callback
        with_info = sub._callback_type is Subscription.CallbackType.WithMessageInfo
        self.health.add_input(name)

        def timed(*args):
            t0 = time.perf_counter()
            try:
                return callback(*args)
            finally:
                self.health.received(name, self.now(), (time.perf_counter() - t0) * 1e3)
        sub.callback = timed if with_info else (lambda msg: timed(msg))

    def _wrap_timer(self, timer) -> None:
        callback = timer.callback
        name = getattr(callback, '__name__', 'timer')

        def timed():
            t0 = time.perf_counter()
            try:
                return callback()
            finally:
                self.health.timed(name, (time.perf_counter() - t0) * 1e3)
        timer.callback = timed

    # ------------------------------------------------------------------ node hooks
    def warned(self, text: str) -> None:
        """Count a warning ('dropped ...' / 'skipped ...' count as dropped messages)."""
        self.health.warned(text)

    def report(self, level: int, message: str = '', **values) -> None:
        """Set the node's verdict (health.OK / WARN / ERROR) and extra values."""
        self.health.report(level, message, **values)

    def controller(self, status: str, reason: str, solve_ms: Optional[float]) -> None:
        """Report one controller decision: its status name, reason and solve time.

        Without a next decision within ``HealthConfig.stale_after`` the status turns WARN.
        """
        extra = {'controller status': status}
        if solve_ms is not None:
            extra['solve ms'] = float(solve_ms)
        self.health.report(health.controller_level(status, reason),
                           f'{status}: {reason}' if reason else status,
                           until=self.now() + self.health.config.stale_after, **extra)

    # ------------------------------------------------------------------ output
    def matched(self):
        """Return the (key, value) pairs of the node's matched endpoint counts."""
        return discovery.matched_values(
            [(discovery.PUBLISHES, p.topic_name, p.get_subscription_count())
             for p in self.node.publishers]
            + [(discovery.SUBSCRIBES, s.topic_name, s.get_publisher_count())
               for s in self.node.subscriptions])

    def message(self) -> DiagnosticArray:
        """Return the DiagnosticArray of the node's health now."""
        snap = self.health.snapshot(self.now())
        status = DiagnosticStatus(level=bytes([snap.level]), name=self.node.get_name(),
                                  message=snap.message, hardware_id='',
                                  values=[KeyValue(key=k, value=v)
                                          for k, v in list(snap.values) + self.matched()])
        out = DiagnosticArray(status=[status])
        out.header.stamp = self.node.get_clock().now().to_msg()
        return out

    def publish(self) -> None:
        try:
            self.pub.publish(self.message())
        except Exception as exc:  # noqa: B902 - diagnostics must never stop a node
            self.node.get_logger().warning(f'diagnostics not published: {exc}',
                                           throttle_duration_sec=5.0)


def attach(node: Node, required: Iterable[str] = (),
           config: HealthConfig = HealthConfig()) -> Diagnostics:
    """Start /diagnostics for ``node`` (call it after its subscriptions and timers exist)."""
    return Diagnostics(node, required, config)
