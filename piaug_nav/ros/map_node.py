"""map_node: registered lidar sweeps + the FPV image -> piaug_msgs/LocalMaps on ``local_maps``.

Input, by ``use_registered_points``: false (default) the raw ``velodyne_1/velodyne_points``,
registered here with its own KISS-ICP; true ``kiss/registered_points`` (odom frame) plus
``kiss/odometry`` from costmap_node, matched by stamp (no second ICP). The FPV image
``multisense/left/image_rect_color`` that colours a sweep is the newest stamped at or before
the sweep's end, within ``max_image_age``: the image ``piaug extract`` gives the same sweep
in the training data, and one that has arrived whichever message comes first (a newer image
of the same moment may come before or after the sweep; taking it made lockstep runs of the
PIAug controller differ). All inputs use sensor-data QoS; a bad message gives one throttled
warning.
Also ``/diagnostics`` at 1 Hz and, while watched, each height layer as an OccupancyGrid on
``local_maps/<min|max|mean|std>`` and the colour on ``local_maps/rgb``
(``piaug_nav.ros.markers.LocalMapGrids``).
"""

import collections
import sys
from typing import List, Optional, Tuple

from nav_msgs.msg import Odometry
import numpy as np
from piaug_msgs.msg import LocalMaps
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image, PointCloud2

from piaug_nav.core.mapping import transforms as tf
from piaug_nav.core.mapping.odometry import Skipped
from piaug_nav.core.mapping.pipeline import MapNodeConfig, MapPipeline
from piaug_nav.core.rig import CameraConfig
from piaug_nav.core.validation import InvalidInput, reason_of, ReasonLog
from piaug_nav.ros import diagnostics, markers, msgs
from piaug_nav.ros.common import (contained, LargeMessages, read_cloud, ReasonWarnings, run_node,
                                  WARN_PERIOD)
from piaug_nav.ros.params import declare_config

RELIABLE = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
KEEP = 50  # odometry stamps remembered for matching registered clouds
IMAGES = 4  # FPV images kept at most (those within max_image_age of the newest)


def maps_message(maps, frame_id: str) -> LocalMaps:
    """Return the LocalMaps message of core local maps."""
    position, quaternion = tf.pose_to_arrays(maps.origin_pose)
    return msgs.numpy_to_local_maps(msgs.LocalMapsData(
        maps.rgb, maps.heights, maps.valid, maps.resolution, position, quaternion, frame_id,
        maps.stamp))


class MapNode(ReasonWarnings, Node):
    """Convert, call :class:`MapPipeline`, publish."""

    def __init__(self) -> None:
        super().__init__('map_node')
        self.reasons = ReasonLog(WARN_PERIOD)  # dropped inputs by reason (for diagnostics)
        self.config: MapNodeConfig = declare_config(self, MapNodeConfig())
        self.pipeline = MapPipeline(self.config)
        self.images: List[Tuple[float, np.ndarray]] = []  # (stamp s, rgb), stamp order
        self.memory = LargeMessages(self)
        self.create_timer(1.0, self.memory.tick)
        self.poses = collections.OrderedDict()  # stamp ns -> vehicle pose (registered input)
        self.pending = collections.OrderedDict()  # stamp ns -> odom points awaiting a pose
        self.maps_pub = self.create_publisher(LocalMaps, 'local_maps', RELIABLE)
        sensor = qos_profile_sensor_data
        self.memory.subscribe(Image, 'multisense/left/image_rect_color', self.on_image, sensor)
        if self.config.use_registered_points:
            self.memory.subscribe(PointCloud2, 'kiss/registered_points', self.on_registered,
                                  sensor)
            self.create_subscription(Odometry, 'kiss/odometry', self.on_odometry, RELIABLE)
        else:
            self.memory.subscribe(PointCloud2, 'velodyne_1/velodyne_points', self.on_cloud,
                                  sensor)
        if self.config.camera.scale != CameraConfig.scale:
            self.get_logger().warning(
                f"camera.scale {self.config.camera.scale} ignored: it is the simulator's "
                'rendering scale; map_node maps every image at its own size')
        c = self.config.local_maps
        self.get_logger().info(f'local maps {c.width}x{c.height}, x [{c.x_min}, {c.x_max}] '
                               f'y [{c.y_min}, {c.y_max}] m')
        self.grids = markers.LocalMapGrids(self)  # viewer topics, only while subscribed
        self.diagnostics = diagnostics.attach(self, ['kiss/registered_points', 'kiss/odometry']
                                              if self.config.use_registered_points
                                              else ['velodyne_1/velodyne_points'])

    def warn(self, kind: str, text: str) -> None:
        self.diagnostics.warned(text)
        if self.reasons(kind):
            self.get_logger().warning(text)

    @contained('image')
    def on_image(self, msg: Image) -> None:
        try:
            stamp = msgs.stamp_to_sec(msg.header.stamp)
            rgb = msgs.image_to_rgb(msg, self.config.limits)
        except ValueError as exc:
            self.warn('image ' + reason_of(exc), f'skipped an image: {exc}')
            return
        if self.images and stamp < self.images[-1][0] - self.config.max_image_age:
            self.images.clear()  # the clock jumped back (a replay restarted)
        self.images = [i for i in self.images if i[0] != stamp] + [(stamp, rgb)]
        self.images.sort(key=lambda i: i[0])
        newest = self.images[-1][0]
        self.images = [i for i in self.images
                       if i[0] >= newest - self.config.max_image_age][-IMAGES:]

    def image_for(self, stamp: float) -> Optional[np.ndarray]:
        """Return the newest image at or before ``stamp`` (a sweep's end), or None.

        None, with a throttled warning, when that image is older than ``max_image_age``.
        """
        older = [i for i in self.images if i[0] <= stamp + 1e-6]
        if not older or stamp - older[-1][0] > self.config.max_image_age:
            self.warn('no image', f'no FPV image within {self.config.max_image_age} s before '
                                  f'the end of the sweep at {stamp:.3f}: the local map is not '
                                  'coloured')
            return None
        return older[-1][1]

    @contained('cloud')
    def on_cloud(self, msg: PointCloud2) -> None:
        try:
            stamp = msgs.stamp_to_sec(msg.header.stamp)
            points, times = read_cloud(msg, self.config.limits)
            registered = self.pipeline.odometry.register(points, times, stamp)
        except ValueError as exc:
            registered = Skipped(stamp, f'malformed cloud: {exc}', 'cloud ' + reason_of(exc))
        if isinstance(registered, Skipped):
            self.warn(registered.kind, f'skipped a cloud at {stamp:.3f}: {registered.reason}')
            return
        self.publish(registered.points, registered.vehicle_pose, registered.stamp)

    @contained('registered cloud')
    def on_registered(self, msg: PointCloud2) -> None:
        try:
            if msg.header.frame_id != self.config.odom_frame:  # else mapped as if it were
                raise InvalidInput(
                    'registered cloud frame not odom_frame',
                    f'{msg.header.frame_id!r}, odom_frame is {self.config.odom_frame!r}')
            points, _ = read_cloud(msg, self.config.limits)
        except ValueError as exc:
            self.warn('registered cloud ' + reason_of(exc),
                      f'skipped a malformed registered cloud: {exc}')
            return
        key = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        self.pending[key] = np.asarray(points, dtype=np.float64)
        while len(self.pending) > 3:
            self.pending.popitem(last=False)
        self.match()

    @contained('odometry')
    def on_odometry(self, msg: Odometry) -> None:
        try:
            odom = msgs.odometry_to_numpy(msg, self.config.limits)
        except ValueError as exc:
            self.warn('odometry ' + reason_of(exc), f'skipped an odometry message: {exc}')
            return
        key = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        self.poses[key] = tf.arrays_to_pose(odom.position, odom.quaternion)
        while len(self.poses) > KEEP:
            self.poses.popitem(last=False)
        self.match()

    def match(self) -> None:
        for key in [k for k in self.pending if k in self.poses]:
            self.publish(self.pending.pop(key), self.poses[key], key * 1e-9)

    def publish(self, points: np.ndarray, pose: np.ndarray, stamp: float) -> None:
        finite = np.isfinite(points).all(axis=1)
        maps = self.pipeline.add(points[finite], pose, stamp, self.image_for(stamp))
        self.maps_pub.publish(maps_message(maps, self.config.odom_frame))
        self.grids.publish(maps, self.config.odom_frame)


def main(args=None) -> None:
    """Entry point of the map_node executable."""
    sys.exit(run_node(MapNode, args))
