"""Fixtures shared by the tests: the loopback DDS environment, a real client, node processes."""

import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import ros_harness  # noqa: E402  (after the path is set)

ros_harness.configure_environment()


@pytest.fixture
def ros_client():
    """Yield a real rclpy client node in its own context."""
    client = ros_harness.RosClient()
    yield client
    client.close()


@pytest.fixture
def launch(ros_client, tmp_path):
    """Yield a function that starts node processes (exe, node name, params file, ...).

    Every process started is stopped (SIGINT, then SIGKILL) when the test ends, pass or fail.
    """
    started = []

    def _launch(exe, node_name, **kwargs):
        proc = ros_harness.start_node(ros_client, tmp_path, exe, node_name, **kwargs)
        started.append(proc)
        return proc

    yield _launch
    for proc in started:
        proc.stop()
