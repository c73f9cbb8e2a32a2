"""Make every ROS package unimportable (``PYTHONPATH=test/no_ros``): the core tests' proof.

``make test`` runs ``pytest -m "not ros"`` with this directory first on PYTHONPATH, so this
process and every child it starts (CLI commands, ``python -m`` tools) fail to import rclpy,
any ``*_msgs`` / ``*_interfaces`` package, rosidl_*, rcl*, rmw*, launch and the ament index,
as on a machine without ROS. rosbags (pure Python, no ROS install) stays importable.
"""

import importlib.abc
import sys

NAMES = {'rclpy', 'rpyutils', 'launch', 'launch_ros', 'launch_testing', 'ament_index_python',
         'message_filters', 'tf2_ros', 'ros2cli', 'rosgraph_msgs'}
PREFIXES = ('rosidl', 'rcl', 'rmw', 'ros2')
SUFFIXES = ('_msgs', '_interfaces', '_srvs')


def blocked(name: str) -> bool:
    """Tell whether module ``name`` belongs to a ROS package."""
    top = name.split('.')[0]
    return top in NAMES or top.startswith(PREFIXES) or top.endswith(SUFFIXES)


class NoRos(importlib.abc.MetaPathFinder):
    """Refuse ROS packages, whatever is installed."""

    def find_spec(self, name, path=None, target=None):
        if blocked(name):
            raise ModuleNotFoundError(f'No module named {name!r} (ROS blocked by test/no_ros)',
                                      name=name)
        return None


sys.meta_path.insert(0, NoRos())
