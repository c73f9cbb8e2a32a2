"""mppi_node: odometry, steering, maps and waypoints in; throttle/steer out on ``cmd``.

Also ``/diagnostics`` at 1 Hz and ``mppi/markers`` while watched (``piaug_nav.ros.markers``).

Converts messages, calls ``piaug_nav.core.control.controller.Controller``, publishes. Topic names
are parameters (``topics.*``, relative TartanDrive names by default; ``-r`` remaps too): in
odometry, steering feedback, FPV image and local maps (only for models that use them),
costmap, waypoints (latched Path), intervention (Bool); out ``cmd`` (TwistStamped: linear.x
throttle, angular.z steer), status, plan and, when enabled and subscribed, ``~/rollouts``.

Safety structure (issue 18): every input is validated in ``piaug_nav.ros.msgs`` /
``piaug_nav.core.validation`` (one throttled warning per reason, counts in ``self.reasons``) and
its time is its header stamp (or its arrival, if earlier) on the node clock. Inputs, the
control timer and the watchdog run on a single-threaded executor; the solve runs on a thread
of its own (``piaug_nav.ros.worker``, which says why not rclpy's MultiThreadedExecutor): the
watchdog publishes throttle 0 when inputs are stale or a solve overruns its budget, even
while the solve is stuck, and a thread of its own runs the watchdog's check whenever a
callback holds the executor (and so the watchdog's timer); a late solve result is dropped.
On shutdown, SIGINT/SIGTERM or a callback exception the node publishes throttle 0 and
STOPPED with the reason.
"""

import copy
import math
import sys
import threading
import time
from typing import Optional

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import OccupancyGrid, Odometry, Path
import numpy as np
from piaug_msgs.msg import LocalMaps, MPPIStatus
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from std_msgs.msg import Bool, Float32, Header
import torch

from piaug_nav.core import paths, validation
from piaug_nav.core.control import MISS_REASON, STALL_REASON
from piaug_nav.core.control.clock_repeat import ClockRepeats, Repeat
from piaug_nav.core.control.controller import (Controller, ControllerConfig, Decision, Inputs,
                                               over_limit, pick_device, Status)
from piaug_nav.core.control.critics import CostGrid
from piaug_nav.core.control.mission import Mission
from piaug_nav.core.data.conventions import log_line, OnlineDetector
from piaug_nav.core.dynamics import observations
from piaug_nav.core.dynamics.modelfile import load_model
from piaug_nav.core.dynamics.state import odometry_to_state, state_to_pose
from piaug_nav.core.errors import one_line, UserError
from piaug_nav.core.validation import ReasonLog
from piaug_nav.core.waypoints import load_waypoints, Waypoints
from piaug_nav.ros import diagnostics, markers, msgs
from piaug_nav.ros.common import check_arguments_early, contained, LargeMessages, \
    ReasonWarnings, run_node
from piaug_nav.ros.params import declare_config
from piaug_nav.ros.worker import Worker

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
WARN_PERIOD = 5.0  # s between repeats of the same warning


class MPPINode(ReasonWarnings, Node):
    """The controller node; every callback survives bad input with a throttled warning."""

    def __init__(self) -> None:
        super().__init__('mppi_node')
        self.reasons = ReasonLog(WARN_PERIOD)  # rejected inputs by reason (for diagnostics)
        self.cfg = declare_config(self, ControllerConfig())
        check_arguments_early(self)  # a misspelt name is refused before the model loads
        self.limits = self.cfg.limits
        self.lock = threading.RLock()  # inputs, publication and the closing flag
        self.closing = False
        # node-clock times (s): the running solve's start, the last /cmd. The node clock is the
        # wall clock on the vehicle and the simulator's under use_sim_time, whose lockstep
        # clock waits for the command: there a slow solve is never over its budget.
        self.solve_started: Optional[float] = None
        self.last_cmd: Optional[float] = None
        self.last_throttle = 0.0
        self.tick_missed = False  # a control tick came while the solve still ran
        self.odom_frame: Optional[str] = None  # the frame of the first accepted odometry
        self.odom_time = -math.inf  # when the odometry in use was valid (node clock, s)
        self.jumps = validation.JumpCheck(self.limits)
        device = pick_device(self.cfg.device)
        model = load_model(paths.find(self.cfg.model_path, 'model file'), device)
        if abs(model.dt * self.cfg.control_rate - 1.0) > 1e-6:  # one plan step per control tick
            raise UserError(f'model {model.path} has dt {model.dt} s but control_rate is '
                            f'{self.cfg.control_rate} Hz (needs 1 / dt)')
        self.get_logger().info(f'model {model.model_name} ({model.method}) from {model.path} '
                               f'on {device}; {self.cfg.mppi.num_samples} samples x '
                               f'{self.cfg.mppi.horizon} steps')
        self.controller = Controller(model, self.cfg, device, log=self.get_logger().info)
        self.controller.mppi.keep_samples = self.cfg.publish_rollouts
        self.model = model
        self.inputs = Inputs()
        self.odom: Optional[msgs.OdometryData] = None
        self.conventions = OnlineDetector(self.cfg.conventions)
        self.delta = 0.0
        self.frame_id = 'odom'
        if self.cfg.waypoint_file:
            self._set_mission(load_waypoints(paths.find(self.cfg.waypoint_file, 'waypoint file'),
                                             self.cfg.default_goal_radius,
                                             self.limits.max_position))
        sensor, topics = qos_profile_sensor_data, self.cfg.topics
        self.create_subscription(Odometry, topics.odometry, self.on_odom, sensor)
        self.create_subscription(Float32, topics.steering, self.on_steering, sensor)
        # The readers of large messages give a large one's memory back once their stream is
        # small again (LargeMessages); not on a jump of resident memory, which the solve's own
        # first allocations make here.
        self.memory = LargeMessages(self, watch_resident=False)
        self.create_timer(1.0, self.memory.tick)
        self.memory.subscribe(OccupancyGrid, topics.costmap, self.on_costmap, sensor)
        # latched (a mission published before this node started) and volatile (`ros2 topic
        # pub`, whose default QoS a transient-local reader does not match); a message that
        # both deliver is the same course again, which keeps its progress (_set_mission)
        self.repeated_missions = ReasonLog(WARN_PERIOD)
        self.last_path_stamp: Optional[tuple] = None
        self.create_subscription(Path, topics.waypoints, self.on_waypoints, LATCHED)
        self.create_subscription(Path, topics.waypoints, self.on_waypoints, 10)
        self.create_subscription(Bool, topics.intervention, self.on_intervention, 10)
        if self.controller.uses_observations:
            self.memory.subscribe(Image, topics.image, self.on_image, sensor)
            self.memory.subscribe(LocalMaps, topics.maps, self.on_maps, sensor,
                                  size=lambda m: len(m.rgb) + 4 * len(m.heights) + len(m.valid))
        self.cmd_pub = self.create_publisher(TwistStamped, topics.cmd, 10)
        self.create_timer(1.0, self.check_commanders)
        self.status_pub = self.create_publisher(MPPIStatus, topics.status, 10)
        self.plan_pub = self.create_publisher(Path, topics.plan, 10)
        self.rollouts_pub = (self.create_publisher(Path, '~/rollouts', 10)
                             if self.cfg.publish_rollouts > 0 else None)
        self.period = 1.0 / self.cfg.control_rate
        # The solve runs on its own thread; the executor (inputs, this timer, the watchdog)
        # never waits for it, so a slow or stuck solve cannot silence the watchdog.
        self.solver = Worker(self.solve, 'mppi_solve')
        self.create_timer(self.period, self.on_timer)
        self.create_timer(self.period, self.on_watchdog)
        # Under a simulated clock that repeats its time (lockstep, waiting for this node's
        # answer), the last answer is sent again, or the tick is decided if nothing answered
        # it (on_clock)
        # (stamp ns, /cmd or None, status, when sent: monotonic s)
        self.last_answer: Optional[tuple] = None
        self.clock_repeats = ClockRepeats(self.period)
        if self.get_parameter('use_sim_time').value:
            self.create_subscription(Clock, '/clock', self.on_clock, 10)
        self.markers = markers.PlanMarkers(self, self.controller)  # mppi/markers, if watched
        self.diagnostics = diagnostics.attach(self, [topics.odometry] + (  # /diagnostics, 1 Hz
            [topics.costmap] if self.cfg.require_costmap else []) + (
            [topics.steering] if self.cfg.require_steering else []))
        # The watchdog's timer runs on the executor, so a callback that holds the executor
        # (converting a 45 MB local map took 0.8-1.0 s, with throttle 0.84 in force: outside
        # audit 2026-12-25) holds it too. A thread apart from the executor runs the same check
        # whenever the timer has not run for two periods of wall time.
        self.watchdog_ran = time.monotonic()
        threading.Thread(target=self.watch_the_watchdog, name='mppi_watchdog',
                         daemon=True).start()

    # ------------------------------------------------------------------ inputs
    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def warn(self, reason: str, text: Optional[str] = None) -> None:
        """Count ``reason``; log ``text`` (default: the reason) once per reason per period."""
        text = reason if text is None else text
        self.diagnostics.warned(text)
        if self.reasons(reason):
            self.get_logger().warning(text)

    def input_time(self, name: str, header: Header, held: float = -math.inf,
                   timeout: float = math.inf) -> float:
        """Return when an input was valid: its stamp, or its arrival if that is earlier.

        A message stamped older than the input's timeout is stale whatever its arrival and
        is dropped (the input held ages on), as is one stamped beyond
        ``limits.future_tolerance`` in the future, or older than the ``held`` input's while
        that is fresh (out of order), or malformed (``msgs.stamp_to_sec``); each raises
        InvalidInput.
        """
        now = self.now()
        t = min(validation.stamp(name, msgs.stamp_to_sec(header.stamp), now, self.limits), now)
        if over_limit(now - t, timeout):  # the same test as the controller's staleness
            raise validation.InvalidInput(f'{name} stamp stale',
                                          f'{now - t:.3f} s old > timeout {timeout:g} s')
        if t < held and not over_limit(now - held, timeout):
            raise validation.InvalidInput(f'{name} stamp older than the last',
                                          f'{held - t:.3f} s before the one in use')
        return t

    @contained('odometry')
    def on_odom(self, msg: Odometry) -> None:
        try:
            odom = msgs.odometry_to_numpy(msg, self.limits)
            t = self.input_time('odometry', msg.header, self.inputs.state_time,
                                self.cfg.odom_timeout)
            frame = msg.header.frame_id or 'odom'
            if self.odom_frame is not None and frame != self.odom_frame:
                if not over_limit(self.now() - self.odom_time, self.cfg.odom_timeout):
                    raise validation.InvalidInput('odometry frame changed',
                                                  f'{frame!r}, was {self.odom_frame!r}')
                # the frame in use went stale: nothing to protect, take the new one
                self.warn('odometry frame replaced', f'odometry frame changed to {frame!r} '
                          f'after {self.odom_frame!r} went stale: taken')
                self.jumps.reset()
            if self.jumps(odom.stamp, odom.position):
                self.warn('odometry relocated', 'odometry relocated: positions far from the '
                          'last accepted one held for 1 s, taken as the new reference')
        except ValueError as exc:
            return self.reject('odometry', exc)
        with self.lock:
            self.odom, self.odom_frame, self.odom_time = odom, frame, t
            self.frame_id = frame
            if self.conventions.add(odom.stamp, odom.position, odom.quaternion, odom.linear):
                self.get_logger().info(log_line(self.conventions.resolved,
                                                self.conventions.detection))
            if self.conventions.checked and self.conventions.contradiction:
                self.warn('conventions contradicted', self.conventions.contradiction)
            if not self.conventions.ready:  # auto, not decided yet: on_timer says why
                return
            self.inputs.state = self._state()
            self.inputs.state_time = t

    def _state(self) -> torch.Tensor:
        o = self.odom
        linear, angular = self.conventions.child_twist(o.quaternion, o.linear, o.angular)
        t = [torch.as_tensor(a, dtype=torch.float32) for a in
             (o.position, o.quaternion, linear, angular)]
        return odometry_to_state(*t, torch.tensor(self.delta),
                                 heading_offset=self.conventions.resolved.heading_offset)

    @contained('steering')
    def on_steering(self, msg: Float32) -> None:
        try:
            value = validation.steering(float(msg.data), self.limits)
        except ValueError as exc:
            return self.reject('steering feedback', exc)
        with self.lock:
            self.delta = value * self.cfg.conventions.talon_to_delta
            self.inputs.steering_time = self.now()
            if self.odom is not None and self.conventions.ready:
                self.inputs.state = self._state()

    @contained('image')
    def on_image(self, msg: Image) -> None:
        try:
            t = self.input_time('image', msg.header, self.inputs.image_time,
                                self.cfg.observation_timeout)
            image = observations.image_to_tensor(msgs.image_to_rgb(msg, self.limits), 'rgb8')
        except ValueError as exc:
            return self.reject('FPV image', exc)
        with self.lock:
            self.inputs.image, self.inputs.image_time = image, t

    @contained('local maps')
    def on_maps(self, msg: LocalMaps) -> None:
        try:
            t = self.input_time('local maps', msg.header, self.inputs.maps_time,
                                self.cfg.observation_timeout)
            m = msgs.local_maps_to_numpy(msg, self.limits)  # sizes checked before any resize
            frame = self.odom_frame or 'odom'
            if m.frame_id != frame:
                raise validation.InvalidInput('local maps frame not the odometry frame',
                                              f'{m.frame_id!r}, odometry is {frame!r}')
            maps = observations.maps_to_tensor(m.rgb, m.heights, m.valid)
        except ValueError as exc:
            return self.reject('local maps', exc)
        with self.lock:
            self.inputs.maps, self.inputs.maps_time = maps, t

    @contained('costmap')
    def on_costmap(self, msg: OccupancyGrid) -> None:
        try:
            t = self.input_time('costmap', msg.header, self.inputs.costmap_time,
                                self.cfg.costmap_timeout)
            grid = msgs.occupancy_grid_to_numpy(msg, self.limits)
            if abs(grid.origin_quaternion[2]) > self.limits.planar_tolerance:
                raise validation.InvalidInput('costmap origin rotated',
                                              'its axes must be the world axes')
            frame = self.odom_frame or 'odom'
            if grid.frame_id != frame:
                raise validation.InvalidInput('costmap frame not the odometry frame',
                                              f'{grid.frame_id!r}, odometry is {frame!r}')
        except ValueError as exc:
            return self.reject('costmap', exc)
        costmap = CostGrid(torch.from_numpy(grid.cells.astype(np.float32)),
                           torch.tensor(grid.origin_position[:2], dtype=torch.float32),
                           grid.resolution)
        with self.lock:
            self.inputs.costmap, self.inputs.costmap_time = costmap, t

    @contained('waypoints')
    def on_waypoints(self, msg: Path) -> None:
        if self.cfg.waypoint_file:
            return self.warn('waypoints ignored', 'ignoring waypoints topic: waypoint_file is set')
        try:
            positions, _ = msgs.path_to_numpy(msg, self.limits)
        except ValueError as exc:
            return self.reject('waypoints', exc)
        if len(positions) == 0:
            return self.warn('waypoints empty', 'dropped waypoints: the path is empty')
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        # one message that both subscriptions delivered: said nothing of the second time
        quiet, self.last_path_stamp = stamp == self.last_path_stamp, stamp
        self._set_mission(Waypoints(positions, np.zeros(len(positions)),
                                    np.full(len(positions), self.cfg.default_goal_radius),
                                    msg.header.frame_id or 'odom'), quiet)

    def _set_mission(self, waypoints: Waypoints, quiet: bool = False) -> None:
        """Start a mission; the same course again (republished) keeps its progress."""
        mission = Mission(waypoints, self.cfg.goal_radius)
        with self.lock:
            current = self.controller.mission
            if current is not None and current.same_course(mission):
                if not quiet and self.repeated_missions('same course'):
                    self.get_logger().info(
                        f'the same {len(waypoints)} waypoints again: progress kept (waypoint '
                        f'{min(current.index + 1, len(waypoints))} of {len(waypoints)})')
                return
            self.controller.set_mission(mission)
        self.get_logger().info(f'new mission: {len(waypoints)} waypoints')

    @contained('intervention')
    def on_intervention(self, msg: Bool) -> None:
        self.inputs.intervention = bool(msg.data)

    # ------------------------------------------------------------------ control
    @contained('control')
    def on_timer(self) -> None:
        """Start a solve on the solver thread, unless one still runs (the watchdog sees it).

        A tick that comes while the solve runs is answered when it ends (``solve`` starts the
        next one at once): under the simulator's lockstep clock every tick must get its
        status, and the clock does not move on (nor fire this timer again) until it does.
        """
        with self.lock:
            if self.closing:
                return
            if self.solve_started is not None:
                self.tick_missed = True
                return
            if not self.conventions.ready:  # auto, not decided yet: stand still and say why
                return self.publish(Decision(True, 0.0, 0.0, Status.STALE_INPUT,
                                             self.conventions.reason))
            if self.conventions.contradiction:  # the odometry says otherwise: do not drive
                return self.publish(Decision(True, 0.0, 0.0, Status.STALE_INPUT,
                                             self.conventions.contradiction))
            mission = self.controller.mission
            if mission is not None and self.odom_frame is not None \
                    and mission.frame_id != self.odom_frame:  # goals the vehicle cannot place
                reason = (f'waypoints in frame {mission.frame_id!r}, odometry in '
                          f'{self.odom_frame!r}')
                self.warn('waypoints frame', f'not driving: {reason}')
                return self.publish(Decision(True, 0.0, 0.0, Status.STALE_INPUT, reason))
            now, inputs = self.now(), copy.copy(self.inputs)  # a snapshot: inputs move on
            self.solve_started = started = now
            if not self.solver.submit(now, inputs, started):  # closing
                self.solve_started = None

    @contained('control')
    def solve(self, now: float, inputs: Inputs, started: float) -> None:
        """One control step (on the solver thread); publish it unless it came too late."""
        try:
            self.markers.before_step()
            try:
                decision = self.controller.step(now, inputs)
            except Exception as exc:  # noqa: B902 - never die in the control loop; stop instead
                reason = f'control step failed: {one_line(exc)}'
                self.warn('control step failed', reason)
                decision = Decision(True, 0.0, 0.0, Status.NO_PLAN, reason)
            elapsed = self.now() - started
            with self.lock:
                if decision.publish and decision.status is Status.OK:
                    if elapsed > self.cfg.budget:
                        self.warn('solve over budget',
                                  f'solve took {elapsed * 1e3:.0f} ms, over the '
                                  f'{self.cfg.budget * 1e3:.0f} ms budget')
                        self.controller.mppi.stop()
                        decision = Decision(True, 0.0, decision.steer, Status.NO_PLAN,
                                            f'solve over budget ({elapsed * 1e3:.0f} ms > '
                                            f'{self.cfg.budget * 1e3:.0f} ms): result dropped',
                                            decision.plan)
                    else:  # the inputs may have gone stale while it solved
                        decision = self.controller.check(self.now(), self.inputs) or decision
                header = self.publish(decision, markers=False)
            if header is not None:  # built outside the lock: the inputs' callbacks go on
                self.markers.publish(decision, header)
        finally:
            with self.lock:
                self.solve_started = None
                again, self.tick_missed = self.tick_missed, False
            if again:  # a tick came while this ran: answer it now, from this thread
                self.on_timer()

    @contained('clock')
    def on_clock(self, msg: Clock) -> None:
        """Answer a tick the simulated clock repeats (see ``__init__``).

        sim_node's lockstep repeats /clock (every ``republish_clock`` s of wall time) while
        it waits for the controller's status of a tick: the last answer goes again (no new
        solve) unless the repeat crossed it in flight, and a tick the control timer did not
        fire for (seen with rclpy's simulated-time timers, outside audit of 2026-12-24) is
        decided now; the rules are ``core.control.clock_repeat``'s.
        """
        t = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        with self.lock:
            answer = self.last_answer
            action = self.clock_repeats.on_clock(
                t, time.monotonic(), None if answer is None else answer[0],
                0.0 if answer is None else answer[3],
                self.closing or self.solve_started is not None)
            if action is Repeat.RESEND:
                if answer[1] is not None:
                    self.cmd_pub.publish(answer[1])
                self.status_pub.publish(answer[2])
                self.warn('answer repeated', f'the clock repeated {t * 1e-9:.2f} s: its '
                          'status sent again (the simulator had not received it)')
        if action is Repeat.DECIDE:
            self.warn('tick repeated', f'the clock repeated the tick {t * 1e-9:.2f} s that '
                      'the control timer did not fire for: decided now')
            self.on_timer()

    @contained('commanders')
    def check_commanders(self) -> None:
        """Warn while another node publishes on the command topic (a second controller).

        ROS 2 refuses neither a second node of the same name nor a second publisher: two
        controllers would both drive the vehicle. Said, not stopped: which one is wrong is
        not this node's to know.
        """
        others = self.count_publishers(self.cmd_pub.topic_name) - 1
        if others > 0:
            self.warn('other commanders', f'{others} other publisher(s) on '
                      f'{self.cmd_pub.topic_name}: another controller or teleop drives too')

    def on_watchdog(self) -> None:
        """Run the check on the executor's timer, and say that the timer ran."""
        self.watchdog_ran = time.monotonic()
        self.check_stop()

    def watch_the_watchdog(self) -> None:
        """Run the watchdog's check from this thread while the executor holds its timer.

        Under a simulated clock that stands still (lockstep waiting for this node) the check
        finds nothing stale, so it publishes nothing then.
        """
        while not self.closing:
            time.sleep(self.period)
            if time.monotonic() - self.watchdog_ran > 2.0 * self.period and not self.closing:
                try:
                    self.check_stop()  # contained: it logs and swallows its own errors
                except Exception:  # noqa: B902 - e.g. its log call while the node goes
                    if self.closing:
                        return  # a raise would end this thread, and the watchdog with it

    @contained('watchdog')
    def check_stop(self) -> None:
        """Stop the vehicle when inputs are stale or a solve runs over budget.

        Publishes only when the control loop does not: the last /cmd asked for throttle, or
        no /cmd came for more than 1.5 periods (a stuck solve).
        """
        with self.lock:
            if self.closing or self.inputs.intervention or self.last_cmd is None:
                return
            now = self.now()
            decision = self.controller.check(now, self.inputs)
            if decision is None and self.solve_started is not None \
                    and now - self.solve_started > self.cfg.budget:
                running = now - self.solve_started
                decision = Decision(True, 0.0, self.controller.last_steer, Status.NO_PLAN,
                                    f'solve running {running * 1e3:.0f} ms, over the '
                                    f'{self.cfg.budget * 1e3:.0f} ms budget: stopped')
            if decision is None or not decision.publish:
                return
            if self.last_throttle > 0 or now - self.last_cmd > 1.5 * self.period:
                self.publish(decision)

    def on_callback_error(self, kind: str, exc: BaseException) -> None:
        """Stop the vehicle (STOPPED, the reason) after a callback raised; keep running."""
        if kind != 'watchdog':
            self.stop(f'{kind} callback raised {type(exc).__name__}: {exc}')

    def stop(self, reason: str) -> None:
        """Publish throttle 0 and STOPPED with ``reason``."""
        with self.lock:
            self.publish(Decision(True, 0.0, 0.0, Status.STOPPED, reason), force=True)

    def on_exit(self, reason: str) -> None:
        """Say the last word before the node goes: throttle 0, STOPPED, delivered if possible."""
        with self.lock:
            self.closing = True
            self.stop(f'node exiting: {reason}')
        self.solver.close(timeout=1.0)  # a solve ending now publishes nothing: closing
        for pub in (self.cmd_pub, self.status_pub):
            pub.wait_for_all_acked(Duration(seconds=1.0))

    def publish(self, d: Decision, force: bool = False, markers: bool = True
                ) -> Optional[Header]:
        """Publish a decision: /cmd (if it says so), status, plan, markers (``markers``).

        :return: the header used, None while closing
        """
        if self.closing and not force:
            return None
        stamp = self.get_clock().now().to_msg()
        throttle = min(max(d.throttle, 0.0), 1.0) if math.isfinite(d.throttle) else 0.0
        steer = min(max(d.steer, -1.0), 1.0) if math.isfinite(d.steer) else 0.0
        if d.publish:
            cmd = TwistStamped()
            cmd.header.stamp, cmd.header.frame_id = stamp, 'vehicle'
            cmd.twist.linear.x, cmd.twist.angular.z = throttle, steer
            self.cmd_pub.publish(cmd)
            self.last_cmd, self.last_throttle = self.now(), throttle
        self.diagnostics.controller(d.status.name, d.reason, d.plan.solve_ms if d.plan else None)
        if d.status is Status.DONE and (self.last_answer is None
                                        or self.last_answer[2].status != MPPIStatus.DONE):
            self.get_logger().info(f'DONE: {d.reason}')  # once, not a warning every tick
        if d.status not in (Status.OK, Status.DONE):
            self.warn(f'status {d.status.name} {d.reason.split(":")[0]}',
                      f'{d.status.name}: {d.reason}')
        elif d.reason.startswith((STALL_REASON, MISS_REASON)):  # counted, not as 'OK'
            self.warn(f'status {d.status.name} {d.reason.split(":")[0]}', d.reason)
        status = self._status(d, stamp, throttle if d.publish else 0.0,
                              steer if d.publish else 0.0)
        self.status_pub.publish(status)
        self.last_answer = (stamp.sec * 1_000_000_000 + stamp.nanosec,
                            cmd if d.publish else None, status, time.monotonic())
        if d.plan is not None:
            self.plan_pub.publish(self._path(d.plan.states, stamp))
            if (d.plan.samples is not None and self.rollouts_pub is not None
                    and self.rollouts_pub.get_subscription_count() > 0):
                for states in d.plan.samples[:self.cfg.publish_rollouts]:
                    self.rollouts_pub.publish(self._path(states, stamp))
        header = Header(stamp=stamp, frame_id=self.frame_id)
        if markers:
            self.markers.publish(d, header)
        return header

    def _status(self, d: Decision, stamp, throttle: float, steer: float) -> MPPIStatus:
        mission = self.controller.mission
        xy = self.inputs.state[:2].numpy() if self.inputs.state is not None else np.zeros(2)
        p = d.plan
        return MPPIStatus(
            header=Header(stamp=stamp, frame_id=self.frame_id),
            model_name=self.model.model_name, num_samples=self.cfg.mppi.num_samples,
            horizon=self.cfg.mppi.horizon, solve_time_ms=_f(p.solve_ms if p else 0.0),
            encode_time_ms=_f(p.encode_ms if p else 0.0), min_cost=_f(p.min_cost if p else 0.0),
            mean_cost=_f(p.mean_cost if p else 0.0),
            effective_sample_size=_f(p.effective_sample_size if p else 0.0),
            waypoint_index=mission.index if mission else -1,
            waypoint_distance=_f(mission.distance(xy) if mission else 0.0),
            throttle=throttle, steer=steer, status=int(d.status), reason=d.reason)

    def _path(self, states: torch.Tensor, stamp) -> Path:
        positions, quaternions = state_to_pose(states)
        return msgs.numpy_to_path(positions.numpy(), quaternions.numpy(),
                                  Header(stamp=stamp, frame_id=self.frame_id))


def _f(value: float) -> float:
    """Finite float for a status field."""
    return float(value) if math.isfinite(value) else 0.0


def main(args=None) -> None:
    """Entry point of the mppi_node executable."""
    sys.exit(run_node(MPPINode, args))
