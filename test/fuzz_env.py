"""What the fuzz tests share: a node process per module, a valid feed, the safety checks.

The checks judge by message order and the node's own stamps, never by the test's clock:
after the last valid message of a topic (its stamp ``t``), every ``/cmd`` stamped later than
``t + timeout + period`` must have throttle 0 and every status then must not be OK; after the
valid feed resumes, status must become OK again (waited for, not timed).
"""

import math
import pathlib
import time
from typing import Callable, Dict, List, Optional, Sequence

from geometry_msgs.msg import TwistStamped
from helpers import hostile
from nav_msgs.msg import OccupancyGrid, Odometry, Path
import numpy as np
from piaug_msgs.msg import LocalMaps, MPPIStatus
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
import ros_harness
from sensor_msgs.msg import Image
from std_msgs.msg import Bool, Float32

from piaug_nav.ros import msgs

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
PARAMS = 'test/params/mppi_test.yaml'
PERIOD = 0.1  # control_rate 10 Hz in mppi_test.yaml
TIMEOUTS = {'odometry': 0.5, 'costmap': 1.0, 'steering': 1.0, 'image': 1.0, 'maps': 1.0}
# steering feedback has no header: its time is its arrival, a little after it was sent
ARRIVAL_SLACK = {'steering': 0.5}
WAYPOINTS = np.array([[300.0, 0.0], [600.0, 0.0]])  # far: the mission never ends in a test
TOPICS = {'odometry': (Odometry, 'odometry/filtered_odom'),
          'steering': (Float32, 'ros_talon/current_position'),
          'costmap': (OccupancyGrid, 'local_costmap'),
          'image': (Image, 'multisense/left/image_rect_color'),
          'maps': (LocalMaps, 'local_maps'),
          'intervention': (Bool, 'mux/intervention')}


def stamp_of(msg) -> float:
    """Return the stamp as written, malformed ones too (nanosec >= 1e9: the nodes refuse it)."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class MppiEnv:
    """An mppi_node process, a real client and a valid feed that can be switched per topic."""

    def __init__(self, log_dir: pathlib.Path, model: str = 'models/kbm_lab.pt',
                 ros_args: Sequence[str] = (), cmd: Optional[List[str]] = None) -> None:
        self.client = ros_harness.RosClient('fuzz_client')
        self.observations = 'kbm' not in model
        self.node = ros_harness.start_node(self.client, log_dir, 'mppi_node', 'mppi_node',
                                           params=PARAMS,
                                           ros_args=['-p', f'model_path:={model}',
                                                     *ros_args], timeout=120.0, cmd=cmd)
        n = self.client.node
        self.cmds: List[TwistStamped] = self.client.subscribe(TwistStamped, 'cmd')
        self.statuses: List[MPPIStatus] = self.client.subscribe(MPPIStatus, 'mppi/status')
        self.pubs = {name: n.create_publisher(tp, topic, 10) for name, (tp, topic) in
                     TOPICS.items()}
        self.waypoints = n.create_publisher(Path, 'waypoints', LATCHED)
        self.waypoints.publish(msgs.numpy_to_path(WAYPOINTS, header=msgs.make_header(0, 'odom')))
        self.feeding = {'odometry', 'steering', 'costmap'} | (
            {'image', 'maps'} if self.observations else set())
        self.last: Dict[str, float] = {}
        n.create_timer(0.05, lambda: self._send('odometry', 'steering'))
        n.create_timer(0.2, lambda: self._send('costmap'))
        if self.observations:
            n.create_timer(0.1, lambda: self._send('image', 'maps'))

    def _valid(self, topic: str, now: float):
        if topic == 'odometry':
            return hostile.odometry(now)
        if topic == 'steering':
            return Float32(data=0.0)
        if topic == 'costmap':
            return hostile.costmap(now)
        if topic == 'image':
            return hostile.image(now, 256, 136, 'rgb8')
        return hostile.local_maps(now)

    def _send(self, *topics: str) -> None:
        for topic in topics:
            if topic in self.feeding:
                now = time.time()
                self.pubs[topic].publish(self._valid(topic, now))
                self.last[topic] = now

    def ok(self) -> bool:
        return bool(self.statuses) and self.statuses[-1].status == MPPIStatus.OK

    def wait_ok(self, timeout: float = 30.0) -> None:
        assert self.client.spin_until(lambda: self.ok() or not self.node.alive(), timeout), \
            self.tail()
        assert self.node.alive(), self.tail()

    def tail(self) -> str:
        last = self.statuses[-1].reason if self.statuses else 'no status'
        return f'last status: {last}\n' + self.node.output()[-2500:]

    def check_commands(self, start: int = 0) -> None:
        """Every /cmd so far is finite and in range."""
        for c in self.cmds[start:]:
            t, s = c.twist.linear.x, c.twist.angular.z
            assert math.isfinite(t) and math.isfinite(s), (t, s)
            assert 0.0 <= t <= 1.0 and -1.0 <= s <= 1.0, (t, s)

    def starve(self, topic: str, messages: List, drawn: float) -> None:
        """Stop the valid feed of ``topic``, send only ``messages`` there; check the stop.

        Hostile messages go out in turn (50 ms apart) until three zero-throttle commands
        stamped after the bound have come; then the valid feed resumes and status must be
        OK again.
        """
        self.wait_ok()
        since = time.time()  # the bound counts from a valid message of the feed itself
        assert self.client.spin_until(lambda: self.last.get(topic, 0.0) > since, 20.0)
        self.feeding.discard(topic)
        try:
            self._starved(topic, messages, drawn)
        finally:  # a failed check must not leave the feed off for the next example
            self.feeding.add(topic)
        self.wait_ok()

    def _starved(self, topic: str, messages: List, drawn: float) -> None:
        bound = self.last[topic] + TIMEOUTS[topic] + PERIOD + ARRIVAL_SLACK.get(topic, 0.0)
        first_cmd, first_status = len(self.cmds), len(self.statuses)

        def stopped() -> bool:
            return sum(1 for c in self.cmds[first_cmd:]
                       if stamp_of(c) > bound and c.twist.linear.x == 0.0) >= 3

        self.send_until(topic, messages, drawn, lambda: stopped() or not self.node.alive())
        assert self.node.alive(), self.tail()
        assert stopped(), f'no stop after the bound; {self.tail()}'
        late = [c.twist.linear.x for c in self.cmds[first_cmd:] if stamp_of(c) > bound]
        assert max(late) == 0.0, f'throttle {max(late)} after {topic} went stale/invalid'
        states = {s.status for s in self.statuses[first_status:] if stamp_of(s) > bound}
        assert MPPIStatus.OK not in states, self.tail()
        self.check_commands(first_cmd)

    def send_until(self, topic: str, messages: List, drawn: float, done: Callable[[], bool],
                   limit: float = 20.0) -> None:
        """Publish ``messages`` on ``topic`` in turn, spinning, until ``done()`` or a limit.

        A message stamped ``drawn`` (the fresh stamp when it was drawn) is re-stamped now, so
        that it is rejected for what is wrong with it, not for its age.
        """
        fresh = [hasattr(m, 'header') and abs(stamp_of(m) - drawn) < 1e-3 for m in messages]
        end = time.monotonic() + limit
        k = 0
        while not done() and time.monotonic() < end:
            msg = messages[k % len(messages)]
            if fresh[k % len(messages)]:
                msg.header.stamp = hostile.stamp(time.time())
            self.pubs[topic].publish(msg)
            k += 1
            self.client.spin_for(0.05)

    def more_statuses(self, n: int = 5, timeout: float = 10.0) -> None:
        """Wait for ``n`` more statuses (the node goes on deciding)."""
        start = len(self.statuses)
        assert self.client.spin_until(lambda: len(self.statuses) > start + n, timeout), \
            self.tail()

    def close(self) -> Optional[int]:
        code = self.node.stop()
        self.client.close()
        return code

    def __enter__(self) -> 'MppiEnv':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
