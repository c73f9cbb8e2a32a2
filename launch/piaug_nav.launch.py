"""Launch the piaug_nav nodes on a real ROS 2 Jazzy system (``ros2 launch``).

No launch system exists on the development machines, so this file stays thin: the nodes of
the ``vehicle`` graph (``piaug_nav.core.graph``, the one description of the node graph), each
with its params files from the package share directory. A test checks what it reads.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from piaug_nav.core.graph import GRAPHS, params_files

GRAPH = 'vehicle'
# The dataset's conventions (topics, twist frame, heading offset, Talon conversion) for every
# node; ``auto`` is detected online, and the controller stands still until then: for autonomy
# from a stand-still set the values ``piaug inspect`` finds on a recorded bag.
CONVENTIONS = 'tartandrive.yaml'


def generate_launch_description():
    share = get_package_share_directory('piaug_nav')
    use_sim_time = LaunchConfiguration('use_sim_time')
    nodes = [
        Node(package='piaug_nav', executable=name, name=name, output='screen',
             parameters=[os.path.join(share, 'params', f)
                         for f in params_files(name) + (CONVENTIONS,)]
             + [{'use_sim_time': use_sim_time}])
        for name in GRAPHS[GRAPH]
    ]
    return LaunchDescription(
        [DeclareLaunchArgument('use_sim_time', default_value='false')] + nodes)
