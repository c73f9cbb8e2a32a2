"""waypoint_publisher: publish a mission file as a latched ``waypoints`` nav_msgs/Path."""

import dataclasses
import sys

from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from piaug_nav.core import paths
from piaug_nav.core.errors import ConfigError
from piaug_nav.core.geometry import yaw_to_quaternion
from piaug_nav.core.waypoints import load_waypoints
from piaug_nav.ros import diagnostics, msgs
from piaug_nav.ros.common import run_node
from piaug_nav.ros.params import declare_config

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)


@dataclasses.dataclass(frozen=True)
class WaypointPublisherConfig:
    """Parameters of waypoint_publisher."""

    # Waypoint file in the lab's YAML format; a relative path is taken from the current
    # directory if the file is there, else from the package share dir (paths.resolve).
    waypoint_file: str = 'params/waypoints/example.yaml'
    # Seconds between re-publications; 0 = publish once (the topic is transient local).
    republish_period: float = 0.0


class WaypointPublisher(Node):
    """Load the waypoint file at start-up and publish it as a Path."""

    def __init__(self) -> None:
        super().__init__('waypoint_publisher')
        self.config = declare_config(self, WaypointPublisherConfig())
        path = paths.resolve(self.config.waypoint_file)
        waypoints = load_waypoints(path)
        if self.config.republish_period < 0:
            raise ConfigError('republish_period must be >= 0')
        header = msgs.make_header(0.0, waypoints.frame_id)
        header.stamp = self.get_clock().now().to_msg()
        self.path = msgs.numpy_to_path(waypoints.positions, yaw_to_quaternion(waypoints.yaw),
                                       header)
        self.publisher = self.create_publisher(Path, 'waypoints', LATCHED)
        self.publisher.publish(self.path)
        if self.config.republish_period > 0:
            self.create_timer(self.config.republish_period,
                              lambda: self.publisher.publish(self.path))
        self.get_logger().info(f'published {len(waypoints)} waypoints from {path} '
                               f'in frame {waypoints.frame_id!r}')
        self.diagnostics = diagnostics.attach(self)  # /diagnostics at 1 Hz
        self.diagnostics.report(0, '', waypoints=len(waypoints), frame=waypoints.frame_id)


def main(args=None) -> None:
    """Entry point of the waypoint_publisher executable."""
    sys.exit(run_node(WaypointPublisher, args))
