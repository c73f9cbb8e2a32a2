"""costmap_node: lidar sweeps -> vehicle poses, TF and a lethal-height costmap.

Subscribes ``velodyne_1/velodyne_points`` (PointCloud2, sensor-data QoS) and, for
``pose_source`` ins or kiss_ins_prior, the INS odometry ``ins.topic`` (default
``odometry/filtered_odom``); publishes ``kiss/odometry`` (nav_msgs/Odometry, odom -> vehicle:
the pose the costmap used), ``local_costmap`` (OccupancyGrid in odom) once per registered
sweep, TF odom -> vehicle on ``/tf`` and vehicle -> lidar, vehicle -> camera (optical frame,
``piaug_nav.core.rig``) on ``/tf_static`` (transient local; tf2_msgs: ``make setup``),
``/diagnostics`` at 1 Hz, and optionally ``kiss/registered_points``. A bad cloud or INS
message, a missing INS and a fallback each give one throttled warning; the node keeps running.
"""

import collections
import sys
from typing import Optional

from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)
from sensor_msgs.msg import PointCloud2

from piaug_nav.core.data.conventions import log_line, OnlineDetector
from piaug_nav.core.mapping import transforms as tf
from piaug_nav.core.mapping.ins import vehicle_sample
from piaug_nav.core.mapping.odometry import Skipped
from piaug_nav.core.mapping.pipeline import CostmapNodeConfig, CostmapPipeline
from piaug_nav.core.rig import CameraConfig
from piaug_nav.core.validation import InvalidInput, reason_of, ReasonLog
from piaug_nav.ros import diagnostics, msgs
from piaug_nav.ros.common import (contained, LargeMessages, read_cloud, ReasonWarnings, run_node,
                                  WARN_PERIOD)
from piaug_nav.ros.params import declare_config

try:  # tf2_msgs is not among the pip-installed Jazzy wheels; a ROS install has it
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the installation
    TFMessage = None

RELIABLE = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
# 50 Hz INS: room for the messages that arrive while a sweep is being processed
INS_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def transform_msg(pose: np.ndarray, stamp, parent: str, child: str):
    """Return a geometry_msgs/TransformStamped of a 4x4 pose."""
    out = TransformStamped()
    out.header.stamp, out.header.frame_id, out.child_frame_id = stamp, parent, child
    p, q = tf.pose_to_arrays(pose)
    t, r = out.transform.translation, out.transform.rotation
    t.x, t.y, t.z = (float(v) for v in p)
    r.x, r.y, r.z, r.w = (float(v) for v in q)
    return out


def camera_pose(camera: CameraConfig = CameraConfig()) -> np.ndarray:
    """Return the 4x4 pose of the camera's optical frame in the vehicle frame (core.rig)."""
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = camera.rotation_vehicle_from_optical(), camera.position()
    return pose


class CostmapNode(ReasonWarnings, Node):
    """Convert, call :class:`CostmapPipeline`, publish."""

    def __init__(self) -> None:
        super().__init__('costmap_node')
        self.reasons = ReasonLog(WARN_PERIOD)  # dropped inputs by reason (for diagnostics)
        self.config: CostmapNodeConfig = declare_config(self, CostmapNodeConfig())
        self.pipeline = CostmapPipeline(self.config)
        self.conventions = OnlineDetector(self.config.conventions)  # of the INS odometry
        self.previous: Optional[tuple] = None  # (stamp, vehicle pose) for the twist
        self.pending: collections.deque = collections.deque()  # sweeps waiting for the INS
        self.memory = LargeMessages(self)
        self.create_timer(1.0, self.memory.tick)
        self.odom_pub = self.create_publisher(Odometry, 'kiss/odometry', RELIABLE)
        self.costmap_pub = self.create_publisher(OccupancyGrid, 'local_costmap', RELIABLE)
        self.points_pub = (self.create_publisher(PointCloud2, 'kiss/registered_points',
                                                 RELIABLE)
                           if self.config.publish_registered_points else None)
        self.tf_pub = self.static_pub = None
        self.static_lidar: Optional[str] = None  # the lidar frame /tf_static holds
        if self.config.publish_tf and TFMessage is None:
            self.get_logger().warning('tf2_msgs is not installed: TF is not published '
                                      '(kiss/odometry carries the same pose)')
        elif self.config.publish_tf:
            self.tf_pub = self.create_publisher(TFMessage, '/tf', 100)
            self.static_pub = self.create_publisher(TFMessage, '/tf_static', LATCHED)
            # the mounts at once (the camera's, and the lidar's when its frame is set), not
            # after the first mapped sweep: a viewer has the sensor frames while inputs wait
            self.publish_static(self.get_clock().now().to_msg(), self.config.lidar_frame)
        self.memory.subscribe(PointCloud2, 'velodyne_1/velodyne_points', self.on_cloud,
                              qos_profile_sensor_data)
        if self.config.pose_source != 'kiss':
            self.create_subscription(Odometry, self.config.ins.topic, self.on_ins, INS_QOS)
        self.get_logger().info(f'costmap {self.config.grid.cells}^2 cells of '
                               f'{self.config.grid.resolution} m, lethal above '
                               f'{self.config.costmap.lethal_height} m, poses from '
                               f'{self.config.pose_source}')
        self.diagnostics = diagnostics.attach(self, ['velodyne_1/velodyne_points'] + (
            [self.config.ins.topic] if self.config.pose_source != 'kiss' else []))

    def warn(self, kind: str, text: str) -> None:
        self.diagnostics.warned(text)
        if self.reasons(kind):
            self.get_logger().warning(text)

    @contained('INS')
    def on_ins(self, msg: Odometry) -> None:
        try:
            o = msgs.odometry_to_numpy(msg, self.config.limits)
            if not np.isfinite(o.stamp):
                raise InvalidInput('INS stamp non-finite')
            if self.conventions.add(o.stamp, o.position, o.quaternion, o.linear):
                self.get_logger().info(log_line(self.conventions.resolved,
                                                self.conventions.detection))
            if self.conventions.checked and self.conventions.contradiction:
                self.warn('conventions contradicted', self.conventions.contradiction)
            if not self.conventions.ready:
                return
            linear, angular = self.conventions.child_twist(o.quaternion, o.linear, o.angular)
            reason = self.pipeline.add_ins(vehicle_sample(
                o.stamp, o.position, o.quaternion, linear, angular,
                self.conventions.resolved.heading_offset))
            key = 'INS ' + str(reason)
        except ValueError as exc:
            reason, key = str(exc), 'INS ' + reason_of(exc)
        if reason:
            self.warn(key, f'skipped an INS odometry message: {reason}')
        while self.pending and self.pipeline.ins.ready(self.pending[0][0]):
            self.process(*self.pending.popleft()[1:])

    @contained('cloud')
    def on_cloud(self, msg: PointCloud2) -> None:
        try:
            stamp = msgs.stamp_to_sec(msg.header.stamp)
            points, times = read_cloud(msg, self.config.limits)
        except ValueError as exc:
            self.warn('cloud ' + reason_of(exc), f'skipped a malformed cloud: {exc}')
            return
        ins = self.pipeline.ins
        if ins is not None and not self.conventions.ready:  # auto: the INS frame is unknown
            self.warn('conventions', f'skipped a cloud at {stamp:.3f}: INS '
                      f'{self.conventions.reason}')
            return
        finite = times[np.isfinite(times)] if times is not None else np.zeros(0)
        end = stamp + (float(finite.max()) if finite.size else 0.0)  # the sweep's last point
        if ins is not None and (self.pending or ins.worth_waiting(end)):
            # the cloud came before the odometry of the same moment: wait for the INS
            self.pending.append((end, points, times, stamp, msg.header.frame_id))
            if len(self.pending) > self.config.ins.pending_sweeps:
                self.process(*self.pending.popleft()[1:])  # skipped with the reason if uncovered
            return
        self.process(points, times, stamp, msg.header.frame_id)

    def process(self, points: np.ndarray, times, stamp: float, frame_id: str) -> None:
        """Register one sweep, update the costmap and publish; log why if it is skipped."""
        try:
            result = self.pipeline.process(points, times, stamp)
        except Exception as exc:  # noqa: B902 - a bad sweep must not stop the costmap
            result = Skipped(stamp, f'{type(exc).__name__}: {exc}', 'error')
        if isinstance(result, Skipped):  # one warning per kind; per reason for a missing INS
            self.warn(result.reason if result.kind == 'no ins' else result.kind,  # the kind
                      f'skipped a cloud ({result.kind}) at {stamp:.3f}: {result.reason}')
            return
        registered, costmap = result
        if registered.note:
            self.warn(registered.note, f'sweep at {stamp:.3f}: {registered.note}')
        self.publish(registered, costmap, frame_id)

    def publish(self, registered, costmap, cloud_frame: str) -> None:
        c, pose = self.config, registered.vehicle_pose
        header = msgs.make_header(registered.stamp, c.odom_frame)
        linear = angular = np.zeros(3)
        if self.previous is not None:
            linear, angular = tf.body_twist(self.previous[1], pose,
                                            registered.stamp - self.previous[0])
        self.previous = (registered.stamp, pose)
        position, quaternion = tf.pose_to_arrays(pose)
        self.odom_pub.publish(msgs.numpy_to_odometry(msgs.OdometryData(
            registered.stamp, position, quaternion, linear, angular, c.odom_frame,
            c.vehicle_frame)))
        self.costmap_pub.publish(msgs.numpy_to_occupancy_grid(msgs.GridData(
            costmap.cells, costmap.resolution, np.array([*costmap.origin, 0.0]),
            np.array([0.0, 0.0, 0.0, 1.0]), c.odom_frame, costmap.stamp)))
        if self.points_pub is not None:
            pts = registered.points.astype(np.float32)
            self.points_pub.publish(msgs.arrays_to_pointcloud2(
                {'x': pts[:, 0], 'y': pts[:, 1], 'z': pts[:, 2]}, header,
                layout=msgs.VELODYNE_FIELDS[:3]))
        if self.tf_pub is not None:
            self.publish_tf(header.stamp, pose, c.lidar_frame or cloud_frame)

    def publish_tf(self, stamp, pose: np.ndarray, lidar_frame: str) -> None:
        c = self.config
        self.tf_pub.publish(TFMessage(transforms=[
            transform_msg(pose, stamp, c.odom_frame, c.vehicle_frame)]))
        if self.static_lidar != lidar_frame:  # the clouds' frame, first known now
            self.publish_static(stamp, lidar_frame)

    def publish_static(self, stamp, lidar_frame: str) -> None:
        """Publish the mounts on /tf_static: one latched message holds them all (depth 1)."""
        c = self.config
        transforms = [transform_msg(camera_pose(), stamp, c.vehicle_frame, c.camera_frame)]
        if lidar_frame:
            transforms.insert(0, transform_msg(self.pipeline.odometry.mount, stamp,
                                               c.vehicle_frame, lidar_frame))
        self.static_pub.publish(TFMessage(transforms=transforms))
        self.static_lidar = lidar_frame


def main(args=None) -> None:
    """Entry point of the costmap_node executable."""
    sys.exit(run_node(CostmapNode, args))
