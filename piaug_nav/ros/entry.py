"""The nodes' console scripts: a node module is imported only once the script runs.

A node module imports torch, rclpy and the message packages, which takes a second or two; a
Ctrl-C in that time raised KeyboardInterrupt out of the import with a traceback (outside
audit, 2026-12-24). Here the import is inside a guard: interrupted, the script says so in
one line and exits 130, as a shell does for SIGINT. Once the node's ``main`` runs, its own
handlers take over (``common.run_node``).
"""

import functools
import importlib
import sys


def _run(name: str) -> None:
    try:
        module = importlib.import_module(f'piaug_nav.ros.{name}')
    except KeyboardInterrupt:
        print(f'[FATAL] {name}: interrupted while starting', file=sys.stderr)
        sys.exit(130)
    module.main()


# one console script per node (setup.py NODES)
waypoint_publisher = functools.partial(_run, 'waypoint_publisher')
costmap_node = functools.partial(_run, 'costmap_node')
map_node = functools.partial(_run, 'map_node')
mppi_node = functools.partial(_run, 'mppi_node')
bag_replay_node = functools.partial(_run, 'bag_replay_node')
sim_node = functools.partial(_run, 'sim_node')
monitor_node = functools.partial(_run, 'monitor_node')
recorder_node = functools.partial(_run, 'recorder_node')
