"""Helper process: publish seeded piaug_msgs messages (LocalMaps, MPPIStatus) periodically."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))

from helpers import samples  # noqa: E402
from piaug_msgs.msg import LocalMaps, MPPIStatus  # noqa: E402
from rclpy.node import Node  # noqa: E402

from piaug_nav.ros import msgs  # noqa: E402
from piaug_nav.ros.common import run_node  # noqa: E402


class MsgTalker(Node):
    def __init__(self) -> None:
        super().__init__('msg_talker')
        seed = self.declare_parameter('seed', 0).value
        period = self.declare_parameter('period', 0.1).value
        self.maps = msgs.numpy_to_local_maps(samples.local_maps(seed))
        self.status = MPPIStatus(**samples.status_fields(seed))
        self.maps_pub = self.create_publisher(LocalMaps, 'local_maps', 10)
        self.status_pub = self.create_publisher(MPPIStatus, 'mppi/status', 10)
        self.create_timer(period, self.publish)

    def publish(self) -> None:
        self.maps_pub.publish(self.maps)
        self.status_pub.publish(self.status)


if __name__ == '__main__':
    sys.exit(run_node(MsgTalker))
