"""Fixtures shared by the tests: the loopback DDS environment, a real client, node processes.

Tests that need ROS carry the ``ros`` marker (setup.cfg): every test of a module that imports
a ROS package, the harness or piaug_nav.ros (at any depth), every test that uses the
``ros_client`` or ``launch`` fixture, and modules marked ``pytestmark = pytest.mark.ros``
(those that start node processes). ``pytest -m "not ros"`` runs the core tests, also where
ROS is not installed: modules that import ROS are then not collected. ``make test`` proves it
with test/no_ros/ (every ROS package unimportable) on PYTHONPATH. This file imports no ROS.
"""

import ast
import functools
import importlib.util
import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from helpers import dds_env  # noqa: E402, I100  (after the path is set)

dds_env.configure_environment()

ROS_NAMES = {'rclpy', 'launch', 'launch_ros', 'ament_index_python', 'ros_harness',
             'rosgraph_msgs', 'builtin_interfaces', 'rcl_interfaces', 'helpers.msg_talker'}
ROS_FIXTURES = {'ros_client', 'launch'}


def _ros_module(name: str) -> bool:
    top = name.split('.')[0]
    return (name in ROS_NAMES or top in ROS_NAMES or top.endswith('_msgs')
            or top.startswith('rosidl') or name == 'piaug_nav.ros'
            or name.startswith('piaug_nav.ros.'))


@functools.lru_cache(maxsize=None)
def imports_ros(path: pathlib.Path) -> bool:
    """Tell whether a test module imports a ROS package, the harness or piaug_nav.ros."""
    try:
        tree = ast.parse(path.read_text(), str(path))
    except (OSError, SyntaxError, UnicodeDecodeError):
        return False
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names = [node.module] + [f'{node.module}.{a.name}' for a in node.names]
        else:
            continue
        if any(_ros_module(n) for n in names):
            return True
    return False


def _ros_available() -> bool:
    try:
        return importlib.util.find_spec('rclpy') is not None
    except ImportError:
        return False


ROS_AVAILABLE = _ros_available()


def pytest_ignore_collect(collection_path, config):
    """Without ROS, leave out the modules that import it (they are all ``ros`` tests)."""
    if (not ROS_AVAILABLE and collection_path.suffix == '.py'
            and collection_path.name.startswith('test_') and imports_ros(collection_path)):
        return True
    return None


def pytest_collection_modifyitems(config, items):
    for item in items:
        path = pathlib.Path(str(item.fspath))
        if imports_ros(path) or ROS_FIXTURES & set(getattr(item, 'fixturenames', ())):
            item.add_marker(pytest.mark.ros)


@pytest.fixture
def ros_client():
    """Yield a real rclpy client node in its own context."""
    import ros_harness
    client = ros_harness.RosClient()
    yield client
    client.close()


@pytest.fixture
def launch(ros_client, tmp_path):
    """Yield a function that starts node processes (exe, node name, params file, ...).

    Every process started is stopped (SIGINT, then SIGKILL) when the test ends, pass or fail.
    """
    import ros_harness
    started = []

    def _launch(exe, node_name, **kwargs):
        proc = ros_harness.start_node(ros_client, tmp_path, exe, node_name, **kwargs)
        started.append(proc)
        return proc

    yield _launch
    for proc in started:
        proc.stop()
