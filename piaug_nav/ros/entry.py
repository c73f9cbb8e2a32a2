"""The nodes' console scripts: a node module is imported only once the script runs.

A node module imports torch, rclpy and the message packages, which takes a second or two; a
Ctrl-C in that time raised KeyboardInterrupt out of the import with a traceback (outside
audit, 2026-12-24). Here the import is inside a guard: interrupted, the script says so in
one line and exits 130, as a shell does for SIGINT. Once the node's ``main`` runs, its own
handlers take over (``common.run_node``).
"""

import importlib
import sys


def _run(name: str) -> None:
    try:
        module = importlib.import_module(f'piaug_nav.ros.{name}')
    except KeyboardInterrupt:
        print(f'[FATAL] {name}: interrupted while starting', file=sys.stderr)
        sys.exit(130)
    module.main()


def waypoint_publisher() -> None:
    """Console script waypoint_publisher."""
    _run('waypoint_publisher')


def costmap_node() -> None:
    """Console script costmap_node."""
    _run('costmap_node')


def map_node() -> None:
    """Console script map_node."""
    _run('map_node')


def mppi_node() -> None:
    """Console script mppi_node."""
    _run('mppi_node')


def bag_replay_node() -> None:
    """Console script bag_replay_node."""
    _run('bag_replay_node')


def sim_node() -> None:
    """Console script sim_node."""
    _run('sim_node')


def monitor_node() -> None:
    """Console script monitor_node."""
    _run('monitor_node')


def recorder_node() -> None:
    """Console script recorder_node."""
    _run('recorder_node')
