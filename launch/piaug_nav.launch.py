"""Launch the piaug_nav nodes on a real ROS 2 Jazzy system (``ros2 launch``).

    ros2 launch piaug_nav piaug_nav.launch.py model_path:=models/piaug.pt \
        waypoint_file:=/data/course.yaml conventions:=tartandrive.yaml

The nodes of the ``vehicle`` graph (``piaug_nav.core.graph``, the one description of the node
graph), each with its params files from the package share directory and the conventions
file (``conventions:=`` another file in the share's params/). ``model_path`` and
``waypoint_file`` override mppi_node's only when given: their defaults live in
params/mppi.yaml, not here. No launch system exists on the development machines: a test
runs this file against stand-ins of launch's classes (test/test_launch_file.py).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from piaug_nav.core.graph import GRAPHS, params_files

GRAPH = 'vehicle'
# The dataset's conventions (topics, twist frame, heading offset, Talon conversion) for every
# node; ``auto`` is detected online, and the controller stands still until then: for autonomy
# from a stand-still set the values ``piaug inspect`` finds on a recorded bag.
CONVENTIONS = 'tartandrive.yaml'
# '' = not given: the params file's value stands
ARGUMENTS = {'use_sim_time': 'false', 'conventions': CONVENTIONS, 'model_path': '',
             'waypoint_file': ''}
MPPI_OVERRIDES = ('model_path', 'waypoint_file')


def _nodes(context):
    share = get_package_share_directory('piaug_nav')
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    mppi = {name: value[name] for name in MPPI_OVERRIDES if value[name]}
    use_sim_time = value['use_sim_time'].lower() in ('true', '1')
    return [Node(package='piaug_nav', executable=name, name=name, output='screen',
                 parameters=[os.path.join(share, 'params', f) for f in params_files(name)]
                 + [os.path.join(share, 'params', value['conventions']),
                    {'use_sim_time': use_sim_time, **(mppi if name == 'mppi_node' else {})}])
            for name in GRAPHS[GRAPH]]


def generate_launch_description():
    return LaunchDescription([DeclareLaunchArgument(name, default_value=default)
                              for name, default in ARGUMENTS.items()]
                             + [OpaqueFunction(function=_nodes)])
