"""The three layers hold (import-linter contracts in .importlinter) and the core needs no ROS.

``make test`` runs lint-imports and vulture itself; these tests check that the contracts can
fail (a tiny package that breaks each one) and that test/no_ros really hides ROS.
"""

import os
import pathlib
import shutil
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent
NO_ROS = REPO / 'test' / 'no_ros'


def _lint_imports(cwd: pathlib.Path, pythonpath: pathlib.Path) -> subprocess.CompletedProcess:
    pytest.importorskip('importlinter', reason='import-linter is not installed')
    code = 'import sys; from importlinter.cli import lint_imports_command as c; sys.exit(c())'
    env = dict(os.environ, PYTHONPATH=str(pythonpath))
    return subprocess.run([sys.executable, '-c', code, '--no-cache'], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def test_contracts_hold_on_the_repository():
    result = _lint_imports(REPO, REPO)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'Contracts: 3 kept, 0 broken.' in result.stdout


def test_each_contract_catches_its_violation(tmp_path):
    files = {
        'piaug_nav/__init__.py': '',
        'piaug_nav/core/__init__.py': '',
        'piaug_nav/core/dynamics.py': 'from geometry_msgs.msg import Pose\n',
        'piaug_nav/core/sim.py': 'from piaug_nav.ros import msgs\n',
        'piaug_nav/ros/__init__.py': '',
        'piaug_nav/ros/msgs.py': 'import rclpy\n',
        'piaug_nav/ros/costmap_node.py': '',
        'piaug_nav/ros/map_node.py': 'from piaug_nav.ros.costmap_node import read_cloud\n',
        'piaug_nav/tools/__init__.py': '',
    }
    for node in ('bag_replay_node', 'monitor_node', 'mppi_node', 'recorder_node', 'sim_node',
                 'waypoint_publisher'):
        files[f'piaug_nav/ros/{node}.py'] = ''  # the contract names every node
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    shutil.copy(REPO / '.importlinter', tmp_path / '.importlinter')
    result = _lint_imports(tmp_path, tmp_path)
    out = result.stdout
    assert result.returncode == 1, out + result.stderr
    assert 'piaug_nav.core.sim -> piaug_nav.ros.msgs' in out  # layers
    assert 'piaug_nav.core.dynamics -> geometry_msgs' in out  # no ROS in the core
    assert 'piaug_nav.ros.map_node -> piaug_nav.ros.costmap_node' in out  # nodes independent


def _python(code: str, no_ros: bool) -> subprocess.CompletedProcess:
    path = os.pathsep.join(([str(NO_ROS)] if no_ros else []) + [str(REPO)])
    return subprocess.run([sys.executable, '-c', code], env=dict(os.environ, PYTHONPATH=path),
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize('module', ['rclpy', 'geometry_msgs.msg', 'piaug_msgs.msg',
                                    'builtin_interfaces.msg', 'rosidl_runtime_py'])
def test_no_ros_path_hides_every_ros_package(module):
    result = _python(f'import {module}', no_ros=True)
    assert result.returncode == 1 and 'ROS blocked by test/no_ros' in result.stderr


def test_the_core_and_the_tools_import_without_ros():
    code = ('import piaug_nav.core.sim.simulator, piaug_nav.core.control.controller, '
            'piaug_nav.core.mapping.pipeline, piaug_nav.core.training.train, '
            'piaug_nav.core.sim.bag, piaug_nav.tools.cli')
    result = _python(code, no_ros=True)
    assert result.returncode == 0, result.stderr
