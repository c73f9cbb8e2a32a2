"""Replay a bag through the stack on a real ROS 2 Jazzy system (``ros2 launch``).

    ros2 launch piaug_nav replay.launch.py bag:=/data/run.bag model_path:=models/piaug.pt

Every node also takes params/tartandrive.yaml (``conventions:=`` another file in the share's
params/): the dataset's conventions, ``auto`` = detected online from the first moving
window (the controller reports STALE_INPUT until then; docs/conventions.md).

bag_replay_node plays the bag with /clock (the recorded /cmd goes to /recorded/cmd);
costmap_node, map_node and mppi_node run on the bag's clock, the controller open loop (the
nodes, their params files and overrides: ``piaug_nav.core.graph``). On
these development machines there is no launch system: ``piaug replay`` runs the same graph
through piaug_nav.tools.supervisor (and writes the report). A test parses this file.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from piaug_nav.core.graph import GRAPHS, params_files, SIM_CLOCK

GRAPH = 'replay'  # the nodes and their params files: piaug_nav.core.graph
CONVENTIONS = 'tartandrive.yaml'  # topics, twist frame, heading offset, Talon conversion
ARGUMENTS = {'bag': '', 'rate': '1.0', 'model_path': 'models/piaug.pt', 'waypoint_file': '',
             'conventions': CONVENTIONS}


def generate_launch_description():
    share = get_package_share_directory('piaug_nav')
    arg = {name: LaunchConfiguration(name) for name in ARGUMENTS}
    overrides = {
        'bag_replay_node': {'bag': arg['bag'],
                            'rate': ParameterValue(arg['rate'], value_type=float)},
        'mppi_node': {'model_path': arg['model_path'], 'waypoint_file': arg['waypoint_file']},
    }
    conventions = PathJoinSubstitution([share, 'params', arg['conventions']])
    nodes = [Node(package='piaug_nav', executable=name, name=name, output='screen',
                  parameters=[os.path.join(share, 'params', f) for f in params_files(name)]
                  + [conventions, {**SIM_CLOCK.get(name, {}), **overrides.get(name, {})}])
             for name in GRAPHS[GRAPH]]
    return LaunchDescription([DeclareLaunchArgument(name, default_value=value)
                              for name, value in ARGUMENTS.items()] + nodes)
