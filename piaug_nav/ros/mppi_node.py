"""mppi_node: odometry, steering, maps and waypoints in; throttle/steer out on ``cmd``.

Converts messages, calls ``piaug_nav.core.control.controller.Controller``, publishes. Topic names
are parameters (``topics.*``, relative TartanDrive names by default; ``-r`` remaps too): in
odometry, steering feedback, FPV image and local maps (only for models that use them),
costmap, waypoints (latched Path), intervention (Bool); out ``cmd`` (TwistStamped: linear.x
throttle, angular.z steer), status, plan and, when enabled and subscribed, ``~/rollouts``.
"""

import math
import sys
from typing import Optional

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import OccupancyGrid, Odometry, Path
import numpy as np
from piaug_msgs.msg import LocalMaps, MPPIStatus
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)
from sensor_msgs.msg import Image
from std_msgs.msg import Bool, Float32, Header
import torch

from piaug_nav.core import paths
from piaug_nav.core.control.controller import (Controller, ControllerConfig, Decision, Inputs,
                                               Status)
from piaug_nav.core.control.critics import CostGrid
from piaug_nav.core.control.mission import Mission
from piaug_nav.core.dynamics import observations
from piaug_nav.core.dynamics.modelfile import load_model
from piaug_nav.core.dynamics.state import odometry_to_state, state_to_pose, talon_to_delta
from piaug_nav.core.errors import UserError
from piaug_nav.core.waypoints import load_waypoints, Waypoints
from piaug_nav.ros import msgs
from piaug_nav.ros.common import run_node
from piaug_nav.ros.params import declare_config

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
WARN_PERIOD = 5.0  # s between repeats of the same warning


def pick_device(name: str) -> str:
    """Resolve ``auto`` to cuda when available, else cpu."""
    if name == 'auto':
        return 'cuda' if torch.cuda.is_available() else 'cpu'
    return name


class MPPINode(Node):
    """The controller node; every callback survives bad input with a throttled warning."""

    def __init__(self) -> None:
        super().__init__('mppi_node')
        self.cfg = declare_config(self, ControllerConfig())
        device = pick_device(self.cfg.device)
        model = load_model(paths.resolve(self.cfg.model_path), device)
        if abs(model.dt * self.cfg.control_rate - 1.0) > 1e-6:  # one plan step per control tick
            raise UserError(f'model {model.path} has dt {model.dt} s but control_rate is '
                            f'{self.cfg.control_rate} Hz (needs 1 / dt)')
        self.get_logger().info(f'model {model.model_name} ({model.method}) from {model.path} '
                               f'on {device}; {self.cfg.mppi.num_samples} samples x '
                               f'{self.cfg.mppi.horizon} steps')
        self.controller = Controller(model, self.cfg, device)
        self.controller.mppi.keep_samples = self.cfg.publish_rollouts
        self.model = model
        self.inputs = Inputs()
        self.odom: Optional[msgs.OdometryData] = None
        self.delta = 0.0
        self.frame_id = 'odom'
        if self.cfg.waypoint_file:
            self._set_mission(load_waypoints(paths.resolve(self.cfg.waypoint_file),
                                             self.cfg.default_goal_radius))
        sensor, topics = qos_profile_sensor_data, self.cfg.topics
        self.create_subscription(Odometry, topics.odometry, self.on_odom, sensor)
        self.create_subscription(Float32, topics.steering, self.on_steering, sensor)
        self.create_subscription(OccupancyGrid, topics.costmap, self.on_costmap, sensor)
        self.create_subscription(Path, topics.waypoints, self.on_waypoints, LATCHED)
        self.create_subscription(Bool, topics.intervention, self.on_intervention, 10)
        if self.controller.uses_observations:
            self.create_subscription(Image, topics.image, self.on_image, sensor)
            self.create_subscription(LocalMaps, topics.maps, self.on_maps, sensor)
        self.cmd_pub = self.create_publisher(TwistStamped, topics.cmd, 10)
        self.status_pub = self.create_publisher(MPPIStatus, topics.status, 10)
        self.plan_pub = self.create_publisher(Path, topics.plan, 10)
        self.rollouts_pub = (self.create_publisher(Path, '~/rollouts', 10)
                             if self.cfg.publish_rollouts > 0 else None)
        self.create_timer(1.0 / self.cfg.control_rate, self.on_timer)

    # ------------------------------------------------------------------ inputs
    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def warn(self, text: str) -> None:
        self.get_logger().warning(text, throttle_duration_sec=WARN_PERIOD)

    def on_odom(self, msg: Odometry) -> None:
        try:
            self.odom = msgs.odometry_to_numpy(msg)
        except ValueError as exc:
            return self.warn(f'dropped odometry: {exc}')
        self.frame_id = msg.header.frame_id or self.frame_id
        self.inputs.state = self._state()
        self.inputs.state_time = self.now()

    def _state(self) -> torch.Tensor:
        o = self.odom
        t = [torch.as_tensor(a, dtype=torch.float32) for a in
             (o.position, o.quaternion, o.linear, o.angular)]
        return odometry_to_state(*t, torch.tensor(self.delta),
                                 heading_offset=self.cfg.heading_offset)

    def on_steering(self, msg: Float32) -> None:
        if not math.isfinite(msg.data):
            return self.warn('dropped non-finite steering feedback')
        self.delta = float(talon_to_delta(torch.tensor(msg.data)))
        self.inputs.steering_time = self.now()
        if self.odom is not None:
            self.inputs.state = self._state()

    def on_image(self, msg: Image) -> None:
        try:
            self.inputs.image = observations.image_to_tensor(msgs.image_to_numpy(msg),
                                                             msg.encoding)
        except ValueError as exc:
            return self.warn(f'dropped FPV image: {exc}')
        self.inputs.image_time = self.now()

    def on_maps(self, msg: LocalMaps) -> None:
        try:
            m = msgs.local_maps_to_numpy(msg)  # heights already relative to the vehicle z
            self.inputs.maps = observations.maps_to_tensor(m.rgb, m.heights, m.valid)
        except ValueError as exc:
            return self.warn(f'dropped local maps: {exc}')
        self.inputs.maps_time = self.now()

    def on_costmap(self, msg: OccupancyGrid) -> None:
        try:
            grid = msgs.occupancy_grid_to_numpy(msg)
        except ValueError as exc:
            return self.warn(f'dropped costmap: {exc}')
        if abs(grid.origin_quaternion[2]) > 1e-3:
            return self.warn('dropped costmap: its origin must be aligned with the world axes')
        self.inputs.costmap = CostGrid(torch.from_numpy(grid.cells.astype(np.float32)),
                                       torch.tensor(grid.origin_position[:2],
                                                    dtype=torch.float32), grid.resolution)
        self.inputs.costmap_time = self.now()

    def on_waypoints(self, msg: Path) -> None:
        if self.cfg.waypoint_file:
            return self.warn('ignoring waypoints topic: waypoint_file is set')
        try:
            positions, _ = msgs.path_to_numpy(msg)
        except ValueError as exc:
            return self.warn(f'dropped waypoints: {exc}')
        if len(positions) == 0:
            return self.warn('dropped waypoints: the path is empty')
        self._set_mission(Waypoints(positions, np.zeros(len(positions)),
                                    np.full(len(positions), self.cfg.default_goal_radius),
                                    msg.header.frame_id or 'odom'))

    def _set_mission(self, waypoints: Waypoints) -> None:
        self.controller.set_mission(Mission(waypoints, self.cfg.goal_radius))
        self.get_logger().info(f'new mission: {len(waypoints)} waypoints')

    def on_intervention(self, msg: Bool) -> None:
        self.inputs.intervention = bool(msg.data)

    # ------------------------------------------------------------------ control
    def on_timer(self) -> None:
        try:
            decision = self.controller.step(self.now(), self.inputs)
        except Exception as exc:  # never die in the control loop; stop the vehicle instead
            self.get_logger().error(f'control step failed: {exc}', throttle_duration_sec=1.0)
            decision = Decision(True, 0.0, 0.0, Status.NO_PLAN, f'control step failed: {exc}')
        self.publish(decision)

    def publish(self, d: Decision) -> None:
        stamp = self.get_clock().now().to_msg()
        throttle = min(max(d.throttle, 0.0), 1.0) if math.isfinite(d.throttle) else 0.0
        steer = min(max(d.steer, -1.0), 1.0) if math.isfinite(d.steer) else 0.0
        if d.publish:
            cmd = TwistStamped()
            cmd.header.stamp, cmd.header.frame_id = stamp, 'vehicle'
            cmd.twist.linear.x, cmd.twist.angular.z = throttle, steer
            self.cmd_pub.publish(cmd)
        if d.status is not Status.OK:
            self.get_logger().warning(f'{d.status.name}: {d.reason}',
                                      throttle_duration_sec=WARN_PERIOD)
        self.status_pub.publish(self._status(d, stamp, throttle if d.publish else 0.0,
                                             steer if d.publish else 0.0))
        if d.plan is not None:
            self.plan_pub.publish(self._path(d.plan.states, stamp))
            if d.plan.samples is not None and self.rollouts_pub.get_subscription_count() > 0:
                for states in d.plan.samples:
                    self.rollouts_pub.publish(self._path(states, stamp))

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
