"""The node graph, described once (no ROS): the nodes of each graph and their params files.

Read by the launch files (``launch/*.launch.py``, on a real Jazzy system), by
``tools/experiments/stack.py`` (``piaug figure8``, the faults experiment, ``piaug replay``)
and so by the supervisor's command lines. A node's params files come first, in order, then
the graph's overrides, then a run's own (ROS 2: later ones win).
"""

from typing import Dict, Tuple

PARAMS: Dict[str, Tuple[str, ...]] = {  # node -> its files in params/ (default <node>.yaml)
    'sim_node': ('sim.yaml', 'sim_node.yaml'),
    'mppi_node': ('mppi.yaml',),
}

GRAPHS: Dict[str, Tuple[str, ...]] = {
    # the vehicle (piaug_nav.launch.py): the mission, mapping and the controller
    'vehicle': ('waypoint_publisher', 'costmap_node', 'map_node', 'mppi_node'),
    # closed loop with the simulator (sim.launch.py; piaug figure8 starts sim_node last and
    # gives mppi_node the waypoint file instead of waypoint_publisher)
    'sim': ('sim_node', 'costmap_node', 'map_node', 'mppi_node', 'waypoint_publisher'),
    # a bag through the stack, controller open loop (replay.launch.py, piaug replay)
    'replay': ('bag_replay_node', 'costmap_node', 'map_node', 'mppi_node'),
}

# On a simulated or recorded clock map_node reuses costmap_node's registration (no second ICP).
SIM_CLOCK: Dict[str, Dict[str, object]] = {
    'costmap_node': {'use_sim_time': True, 'publish_registered_points': True},
    'map_node': {'use_sim_time': True, 'use_registered_points': True},
    'mppi_node': {'use_sim_time': True},
    'waypoint_publisher': {'use_sim_time': True},
}


def params_files(node: str) -> Tuple[str, ...]:
    """Return the names of ``node``'s params files in params/, in order."""
    return PARAMS.get(node, (node + '.yaml',))
