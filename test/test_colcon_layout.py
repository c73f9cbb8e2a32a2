"""The colcon path of a real Jazzy system: build, then run an installed executable.

`colcon build --base-paths . piaug_msgs` must give install/piaug_nav/lib/piaug_nav/<exe>
(where `ros2 run` looks) and an install/piaug_msgs that imports from its own prefix.
"""

import os
import pathlib
import subprocess
import sys

from nav_msgs.msg import Path
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
import ros_harness

REPO = ros_harness.REPO
BIN = pathlib.Path(sys.executable).parent


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory):
    base = tmp_path_factory.mktemp('colcon')
    env = dict(os.environ, PATH=f'{BIN}:{os.environ["PATH"]}', AMENT_PREFIX_PATH=sys.prefix,
               CMAKE_PREFIX_PATH=sys.prefix)
    result = subprocess.run(
        [str(BIN / 'colcon'), '--log-base', str(base / 'log'), 'build', '--base-paths', '.',
         'piaug_msgs', '--build-base', str(base / 'build'), '--install-base',
         str(base / 'install'), '--cmake-args', '-DBUILD_TESTING=OFF'],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return base / 'install'


def sourced(install: pathlib.Path, command: str) -> list:
    return ['bash', '-c', f'source {install}/setup.bash && {command}']


def test_layout_has_executables_and_messages(colcon_install):
    exe = colcon_install / 'piaug_nav' / 'lib' / 'piaug_nav' / 'waypoint_publisher'
    assert exe.is_file() and os.access(exe, os.X_OK)
    assert (colcon_install / 'piaug_nav' / 'share' / 'piaug_nav' / 'package.xml').is_file()
    assert (colcon_install / 'piaug_nav' / 'share' / 'piaug_nav' / 'params' /
            'waypoint_publisher.yaml').is_file()
    result = subprocess.run(sourced(colcon_install, 'python3 -c "import piaug_msgs.msg as m, '
                                    'sys; print(m.__file__)"'),
                            capture_output=True, text=True, timeout=60,
                            env=dict(os.environ, PATH=f'{BIN}:{os.environ["PATH"]}'))
    assert result.returncode == 0, result.stderr
    assert str(colcon_install / 'piaug_msgs') in result.stdout


def test_installed_executable_runs_like_ros2_run(colcon_install, ros_client, tmp_path):
    exe = colcon_install / 'piaug_nav' / 'lib' / 'piaug_nav' / 'waypoint_publisher'
    params = colcon_install / 'piaug_nav' / 'share' / 'piaug_nav' / 'params'
    cmd = sourced(colcon_install, f'exec {exe} --ros-args --params-file '
                                  f'{params}/waypoint_publisher.yaml')
    proc = ros_harness.NodeProcess(cmd, tmp_path / 'installed.log', cwd=tmp_path)
    try:
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        got = ros_client.wait_for_messages(Path, 'waypoints', qos=latched, timeout=30)
        assert got and len(got[0].poses) == 3, proc.output()
    finally:
        proc.stop()
