"""The stack in closed loop with the built-in simulator on a real Jazzy system (``ros2 launch``).

    ros2 launch piaug_nav sim.launch.py model_path:=models/piaug.pt mode:=lockstep

sim_node (params/sim.yaml + params/sim_node.yaml) publishes the TartanDrive sensors and
/clock and consumes /cmd; costmap_node, map_node and mppi_node run on its clock;
waypoint_publisher sends the mission. ``piaug figure8`` runs the same graph through
piaug_nav.tools.supervisor on machines without a launch system. A test parses this file.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from piaug_nav.core.graph import GRAPHS, params_files, SIM_CLOCK

GRAPH = 'sim'  # the nodes and their params files: piaug_nav.core.graph
# the simulator's odometry conventions, for every node
CONVENTIONS = 'simulator.yaml'
ARGUMENTS = {'model_path': 'models/piaug.pt', 'mode': 'lockstep'}


def generate_launch_description():
    share = get_package_share_directory('piaug_nav')
    arg = {name: LaunchConfiguration(name) for name in ARGUMENTS}
    overrides = {'sim_node': {'mode': arg['mode']}, 'mppi_node': {'model_path': arg['model_path']}}
    nodes = [Node(package='piaug_nav', executable=name, name=name, output='screen',
                  parameters=[os.path.join(share, 'params', f)
                              for f in params_files(name) + (CONVENTIONS,)]
                  + [{**SIM_CLOCK.get(name, {}), **overrides.get(name, {})}])
             for name in GRAPHS[GRAPH]]
    return LaunchDescription([DeclareLaunchArgument(name, default_value=value)
                              for name, value in ARGUMENTS.items()] + nodes)
