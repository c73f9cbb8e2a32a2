"""sim_node: the built-in simulator as a ROS 2 node: /cmd in, TartanDrive sensors and /clock out.

Parameters: the simulator's (``params/sim.yaml``, ``SimConfig``) plus the node's
(``params/sim_node.yaml``, ``SimNodeConfig``). The sensors go out under their TartanDrive
names as the simulator's plain data converted by ``piaug_nav.ros.msgs`` (reliable QoS); the
custom ``/wheel_rpm`` type is not installed here and is skipped with one line. ``/clock``
carries the simulated time (this node itself runs on wall time). Modes:
- ``lockstep`` (default): the clock advances only when the graph answered
  (``piaug_nav.core.sim.lockstep``), so results do not depend on the CPU; it starts once DDS
  discovery has settled (:meth:`SimNode.discovery_settled`, ``discovery_timeout``);
- ``realtime``: one simulator step per control period of wall time, from the moment a
  subscriber listens to /clock (or ``startup_timeout``).
Also ``~/ground_truth`` (Odometry of the true vehicle origin; the same on ``/tf`` as odom ->
``truth_frame``, a frame apart from the estimate's odom -> vehicle), ``/diagnostics`` at 1 Hz
(WARN while odometry is withheld), ``~/applied_cmd`` (the command
the vehicle held) and ``~/drop_odometry`` (std_msgs/Bool in: true withholds the odometry, a
fault to inject; ``odometry_outage`` does the same for a window of sim time). At exit (or
when ``duration``, ``stop_when_done`` or ``stop_on_collision`` ends the run) the ground
truth of every integration tick goes to ``truth_file``.
"""

import array
import json
import math
import sys
import time
from typing import Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped, Vector3
from nav_msgs.msg import Odometry
import numpy as np
from piaug_msgs.msg import MPPIStatus
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_check_compatible, QoSCompatibility, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, PointCloud2, PointField
from std_msgs.msg import Bool, Float32, Header

try:  # tf2_msgs: a ROS install has it; `make setup` builds it where the pip wheels lack it
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the installation
    TFMessage = None

from piaug_nav.core import discovery
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import atomic_path
from piaug_nav.core.sim import lockstep, messages as sm
from piaug_nav.core.sim.bag import topics as bag_topics
from piaug_nav.core.sim.config import SimConfig
from piaug_nav.core.sim.kinematics import quaternion
from piaug_nav.core.sim.simulator import Simulator
from piaug_nav.core.sim.world import World
from piaug_nav.ros import diagnostics, msgs
from piaug_nav.ros.common import message_class, raw_stamp, run_node
from piaug_nav.ros.params import declare_config

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LOCKSTEP_WAIT_WARN = 2.0  # s (wall) the lockstep clock may wait for one party before WARN
_FIELD_TYPES = {np.dtype(np.float32): PointField.FLOAT32, np.dtype(np.uint16): PointField.UINT16}
CLOUD_FIELDS = [PointField(name=n, offset=sm.VELODYNE_DTYPE.fields[n][1],
                           datatype=_FIELD_TYPES[sm.VELODYNE_DTYPE.fields[n][0]], count=1)
                for n in sm.VELODYNE_DTYPE.names]


def header(stamp_ns: int, frame_id: str) -> Header:
    """Return a Header with an exact integer-nanosecond stamp."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)


def _vec(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def to_ros(m: sm.Message):
    """Return the ROS message of one simulator message (None for types not published)."""
    d = m.data
    if isinstance(d, sm.OdometryData):
        out = msgs.numpy_to_odometry(d)
        out.header = header(m.stamp_ns, d.frame_id)
        return out
    if isinstance(d, sm.LidarScan):
        n, step = len(d.points), sm.VELODYNE_DTYPE.itemsize
        out = PointCloud2(header=header(m.stamp_ns, d.frame_id), height=1, width=n,
                          fields=CLOUD_FIELDS, is_bigendian=False, point_step=step,
                          row_step=step * n, is_dense=True)
        out.data = array.array('B', np.ascontiguousarray(d.points).tobytes())
        return out
    if isinstance(d, sm.CameraImage):
        return msgs.numpy_to_image(d.image, 'rgb8', header(m.stamp_ns, d.frame_id))
    if isinstance(d, sm.ImuData):
        q = d.orientation
        out = Imu(header=header(m.stamp_ns, d.frame_id),
                  angular_velocity=_vec(d.angular_velocity),
                  linear_acceleration=_vec(d.linear_acceleration))
        out.orientation.x, out.orientation.y, out.orientation.z, out.orientation.w = (
            float(v) for v in q)
        return out
    if isinstance(d, sm.SteerPosition):
        return Float32(data=float(d.position))
    if isinstance(d, sm.CmdData):
        out = TwistStamped(header=header(m.stamp_ns, 'vehicle'))
        out.twist.linear.x, out.twist.angular.z = float(d.throttle), float(d.steer)
        return out
    return None


def truth_tf(truth: Odometry, child_frame: str):
    """Return the TFMessage odom -> ``child_frame`` of a ground-truth Odometry."""
    out = TransformStamped(header=truth.header, child_frame_id=child_frame)
    p, t = truth.pose.pose.position, out.transform.translation
    t.x, t.y, t.z = p.x, p.y, p.z
    out.transform.rotation = truth.pose.pose.orientation
    return TFMessage(transforms=[out])


class SimNode(Node):
    """Convert the simulator's messages, publish them, drive the loop."""

    def __init__(self) -> None:
        super().__init__('sim_node')
        self.sim_cfg: SimConfig = declare_config(self, SimConfig())
        self.cfg: lockstep.SimNodeConfig = declare_config(self, lockstep.SimNodeConfig())
        if self.get_parameter('use_sim_time').value:
            raise UserError('sim_node is the clock source: it must not use use_sim_time')
        self.sim = Simulator(self.sim_cfg, World.from_config(self.sim_cfg),
                             start=self.cfg.start_pose)
        self.pubs = {}  # every sensor topic up front, so subscribers match before step 1
        for topic in bag_topics(self.sim_cfg):
            if topic.name == self.sim_cfg.cmd_topic:
                continue
            try:
                self.pubs[topic.name] = self.create_publisher(message_class(topic.msgtype),
                                                              topic.name, QOS)
            except ValueError:
                self.pubs[topic.name] = None
                self.get_logger().info(f'not publishing {topic.name}: its type '
                                       f'{topic.msgtype} is not installed')
        self.applied_pub = self.create_publisher(TwistStamped, '~/applied_cmd', QOS)
        self.odom_topic, self.lidar_topic = self.sim_cfg.odom.topic, self.sim_cfg.lidar.topic
        self.drop_odometry = False
        self.clock_pub = self.create_publisher(Clock, '/clock', QOS)
        self.truth_pub = self.create_publisher(Odometry, '~/ground_truth', QOS)
        self.tf_pub = (self.create_publisher(TFMessage, '/tf', 100)
                       if TFMessage is not None and self.cfg.truth_frame else None)
        barriers = [b for b in self.cfg.barriers if b]
        self.barrier_topics = [b.split(':')[0] for b in barriers]
        self.loop = lockstep.SimLoop(self.sim, self.cfg, self.barrier_topics,
                                     self.publish_step, self.publish_clock, self.lidar_topic)
        for entry in barriers:
            topic, _, msgtype = entry.partition(':')
            self.create_subscription(message_class(msgtype), topic, self._barrier(topic),
                                     QOS, raw=True)
        self.create_subscription(TwistStamped, self.cfg.command_topic, self.on_cmd, QOS)
        self.create_subscription(MPPIStatus, self.cfg.status_topic, self.on_status, QOS)
        self.create_subscription(Bool, '~/drop_odometry', self.on_drop_odometry, QOS)
        self.held_since: Optional[float] = None  # wall time the hold began (hold_at)
        self.hold_done = self.cfg.hold_at <= 0
        self.reports = {}  # node name -> its matched endpoint counts (core.discovery)
        self.settling_since: Optional[float] = None  # wall: the other start conditions hold
        self.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, 50)
        wall = RclClock(clock_type=ClockType.STEADY_TIME)
        period = 1.0 / self.sim_cfg.control_rate_hz
        self.realtime = self.cfg.mode == 'realtime'
        self.create_timer(period if self.realtime else self.cfg.poll_period, self.on_timer,
                          clock=wall)
        self.wall0, self.next_wall, self.overruns = time.monotonic(), time.monotonic(), 0
        self.written, self.listened = False, False
        self.diagnostics = diagnostics.attach(self)  # /diagnostics at 1 Hz
        self.get_logger().info(f'{self.cfg.mode} simulation, seed {self.sim_cfg.seed}, start '
                               f'{list(self.cfg.start_pose)}, barriers {barriers or "none"}')

    # ------------------------------------------------------------ publishing
    def publish_step(self, result) -> None:
        for m in result.messages:
            if m.topic == self.odom_topic and (self.drop_odometry
                                               or self.loop.in_outage(m.stamp_ns)):
                continue
            pub = self.applied_pub if isinstance(m.data, sm.CmdData) else self.pubs.get(m.topic)
            out = to_ros(m) if pub is not None else None
            if out is not None:
                pub.publish(out)
        if self.cfg.publish_ground_truth:
            truth = self.ground_truth()
            self.truth_pub.publish(truth)
            if self.tf_pub is not None:
                self.tf_pub.publish(truth_tf(truth, self.cfg.truth_frame))

    def ground_truth(self) -> Odometry:
        snap = self.sim.snapshot()
        data = msgs.OdometryData(0.0, snap.position, quaternion(*snap.euler), snap.linear,
                                 snap.angular, 'odom', self.cfg.truth_frame)  # as on /tf
        out = msgs.numpy_to_odometry(data)
        out.header = header(snap.stamp_ns, 'odom')
        return out

    def publish_clock(self, t_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        self.clock_pub.publish(msg)

    # ------------------------------------------------------------ inputs
    def _barrier(self, topic: str):
        def on_raw(raw: bytes) -> None:
            self.loop.on_barrier(topic, int(round(raw_stamp(raw) * 1e9)))
            self._answered()
        return on_raw

    def on_cmd(self, msg: TwistStamped) -> None:
        throttle, steer = msg.twist.linear.x, msg.twist.angular.z
        if not (math.isfinite(throttle) and math.isfinite(steer)):
            self.get_logger().warning('ignored a non-finite /cmd', throttle_duration_sec=5.0)
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.loop.on_cmd(stamp, throttle, steer)
        self._answered()

    def on_status(self, msg: MPPIStatus) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.loop.on_status(stamp, msg.status, msg.reason)
        self._answered()

    def _answered(self) -> None:
        """In lockstep, an answer may let the clock go on at once; real time keeps its timer.

        (In real time a step here would be one more than the control period allows: every
        command would advance the simulation, which then ran faster than the wall clock.)
        """
        if not self.realtime:
            self.on_timer()

    def on_drop_odometry(self, msg: Bool) -> None:
        self.drop_odometry = bool(msg.data)
        self._report_health(time.monotonic())
        self.get_logger().warning(f'odometry {"withheld" if msg.data else "restored"}')

    def _report_health(self, wall: float) -> None:
        """WARN while the odometry is withheld or the lockstep clock waits unusually long.

        The other nodes' diagnostics run on the simulated clock, which stands still while
        lockstep waits: their input ages do not grow then. This node's wall clock does, so
        it is the one that says the loop is stuck (and for what).
        """
        problems = ['odometry withheld (fault injection)'] if self.drop_odometry else []
        if not self.realtime and self.listened:
            what, seconds = self.loop.waiting(wall)
            if seconds > LOCKSTEP_WAIT_WARN:
                problems.append(f'lockstep clock waiting {seconds:.1f} s (wall) for {what}')
        self.diagnostics.report(1 if problems else 0, '; '.join(problems))

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        """Keep each node's matched counts; end the hold once ``hold_for`` is heard.

        The counts are kept until the lockstep has started (only its start reads them);
        only messages sent while holding end the hold.
        """
        if not self.listened:
            for s in msg.status:
                self.reports[s.name] = discovery.parse((kv.key, kv.value) for kv in s.values)
        if self.held_since is None or self.hold_done:
            return
        if any(s.name == self.cfg.hold_for for s in msg.status):
            held = self._end_hold()
            self.get_logger().info(f'heard {self.cfg.hold_for} after {held:.1f} s: the clock '
                                   'runs on, barriers that were absent awaited again')
            self.on_timer()

    def _end_hold(self) -> float:
        """End the hold; return its wall seconds (the lockstep's waits go on without them)."""
        held = time.monotonic() - self.held_since
        self.hold_done = True
        self.loop.held(held)
        return held

    def _holding(self) -> bool:
        """Tell whether the clock stands at ``hold_at`` waiting for ``hold_for``."""
        if self.hold_done or (self.loop.now_ns - self.sim.start_ns) * 1e-9 \
                < self.cfg.hold_at - 1e-9:
            return False
        if self.held_since is None:
            self.held_since = time.monotonic()
            self.get_logger().info(f'clock held at {self.cfg.hold_at:g} s until '
                                   f'{self.cfg.hold_for} is heard on /diagnostics')
        elif time.monotonic() - self.held_since > self.cfg.startup_timeout:
            self._end_hold()
            self.get_logger().warning(f'{self.cfg.hold_for} not heard in '
                                      f'{self.cfg.startup_timeout:g} s: the clock runs on')
        return not self.hold_done

    # ------------------------------------------------------------ loop
    def on_timer(self) -> None:
        if self.written:
            return
        if self.realtime:
            now = time.monotonic()
            if not self.listened and self.clock_pub.get_subscription_count() == 0 \
                    and now - self.wall0 < self.cfg.startup_timeout:
                self.next_wall = now
                return  # real time starts when someone listens to /clock
            self.listened = True
            if now - self.next_wall > 1.0 / self.sim_cfg.control_rate_hz:
                self.overruns += 1
            self.next_wall = max(self.next_wall, now) + 1.0 / self.sim_cfg.control_rate_hz
            if self.loop.step() is not None:
                self.publish_clock(self.loop.now_ns)
        elif self.listened or self.graph_ready():
            self.listened = True
            if self._holding():
                return
            self.loop.poll(time.monotonic())
            self._report_health(time.monotonic())
        if self.loop.finished:
            self.finish()

    def graph_ready(self) -> bool:
        """Tell whether lockstep may start (or ``startup_timeout`` has passed).

        It starts once the controller's status and every barrier topic have a publisher and,
        with barriers, the lidar a subscriber, so that the first sweep is not missed.
        """
        if time.monotonic() - self.wall0 > self.cfg.startup_timeout:
            return True
        parties = self.barrier_topics + [self.cfg.status_topic]
        lidar = self.pubs.get(self.lidar_topic)
        if self.barrier_topics and lidar is not None and lidar.get_subscription_count() == 0:
            return False
        if not all(self.count_publishers(t) > 0 for t in parties):
            return False
        return self.discovery_settled(parties)

    def discovery_settled(self, parties) -> bool:
        """Tell whether every endpoint matched what the graph shows (or discovery_timeout).

        Every node that publishes /diagnostics or one of ``parties`` (the controller's status
        and the barrier topics; those even before this node's graph shows their /diagnostics
        publisher) must have reported, and its matched counts, like sim_node's own, equal the
        compatible endpoints in this node's graph (``piaug_nav.core.discovery``); else a
        subscription seen here but not yet matched by its publisher would lose the first
        messages, and the controller wait for them.
        """
        now = time.monotonic()
        if self.settling_since is None:
            self.settling_since = now
        reports = {self.get_name(): discovery.parse(self.diagnostics.matched())}
        required = {info.node_name for topic in ['/diagnostics'] + parties
                    for info in self.get_publishers_info_by_topic(
                        self.resolve_topic_name(topic))} - {self.get_name()}
        silent = [f'{name} has not reported' for name in sorted(required)
                  if name not in self.reports]
        reports.update({name: self.reports[name] for name in required if name in self.reports})
        graph = {}  # topic -> (publishers, subscriptions), read once per topic in this call
        missing = silent + discovery.gaps(
            reports, lambda node, kind, topic: self.expected_matches(graph, node, kind, topic))
        waited = now - self.settling_since
        if not missing:
            self.get_logger().info(f'discovery settled ({len(reports)} nodes reported) after '
                                   f'{waited:.1f} s: the clock starts')
            return True
        if waited > self.cfg.discovery_timeout:
            self.get_logger().warning(
                f'discovery not settled in {self.cfg.discovery_timeout:g} s, the clock starts: '
                + '; '.join(missing[:6]) + (' ...' if len(missing) > 6 else ''))
            return True
        return False

    def expected_matches(self, graph: dict, node: str, kind: str, topic: str) -> int:
        """Return how many endpoints of the other kind ``node``'s can match on ``topic``.

        Those of the same type with a QoS that is not incompatible (DDS matches no others);
        ``graph`` caches the endpoints per topic.
        """
        if topic not in graph:
            graph[topic] = (self.get_publishers_info_by_topic(topic),
                            self.get_subscriptions_info_by_topic(topic))
        pubs, subs = graph[topic]
        mine, others = (pubs, subs) if kind == discovery.PUBLISHES else (subs, pubs)
        count = 0
        for m in mine:
            if m.node_name != node:
                continue
            for o in others:
                pub, sub = (m, o) if kind == discovery.PUBLISHES else (o, m)
                if o.topic_type == m.topic_type and qos_check_compatible(
                        pub.qos_profile, sub.qos_profile)[0] != QoSCompatibility.ERROR:
                    count += 1
        return count

    def info(self) -> dict:
        info = self.loop.summary()
        info.update(mode=self.cfg.mode, wall_seconds=time.monotonic() - self.wall0,
                    cpu_seconds=time.process_time(),
                    realtime_overruns=self.overruns, collision=bool(self.sim.collision),
                    finished=self.loop.finished or 'stopped')
        return info

    def finish(self) -> None:
        info = self.info()
        self.write_truth(info)
        self.get_logger().info(f'finished ({info["finished"]}): {info["sim_seconds"]:.1f} s '
                               f'simulated in {info["wall_seconds"]:.1f} s; {info["gates"]}')
        self.context.try_shutdown()

    def write_truth(self, info: dict) -> None:
        if self.written or not self.cfg.truth_file:
            self.written = True
            return
        self.written = True
        truth = self.sim.truth()
        truth['stamp_ns'] = self.sim.start_ns + np.round(truth['t'] * 1e9).astype(np.int64)
        with atomic_path(self.cfg.truth_file) as tmp:
            with open(tmp, 'wb') as f:
                np.savez(f, info=np.array(json.dumps(info)), **truth)

    def destroy_node(self) -> None:
        if not self.written:
            self.write_truth(self.info())
        super().destroy_node()


def main(args=None) -> None:
    """Entry point of the sim_node executable."""
    sys.exit(run_node(SimNode, args))
