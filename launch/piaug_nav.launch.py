"""Launch the piaug_nav nodes on a real ROS 2 Jazzy system (``ros2 launch``).

No launch system exists on the development machines, so this file stays thin: each node with
its params file from the package share directory. A test checks that it parses and names only
executables that setup.py installs.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

NODES = ('waypoint_publisher', 'costmap_node', 'map_node', 'mppi_node')
# params file of a node when it is not params/<node>.yaml
PARAMS = {'mppi_node': 'mppi.yaml'}
# The dataset's conventions (topics, twist frame, heading offset, Talon conversion) for every
# node; ``auto`` is detected online, and the controller stands still until then: for autonomy
# from a stand-still set the values ``piaug inspect`` finds on a recorded bag.
CONVENTIONS = 'tartandrive.yaml'


def generate_launch_description():
    share = get_package_share_directory('piaug_nav')
    use_sim_time = LaunchConfiguration('use_sim_time')
    nodes = [
        Node(package='piaug_nav', executable=name, name=name, output='screen',
             parameters=[os.path.join(share, 'params', PARAMS.get(name, name + '.yaml')),
                         os.path.join(share, 'params', CONVENTIONS),
                         {'use_sim_time': use_sim_time}])
        for name in NODES
    ]
    return LaunchDescription(
        [DeclareLaunchArgument('use_sim_time', default_value='false')] + nodes)
