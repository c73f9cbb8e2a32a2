"""The launch file for real Jazzy systems names only executables that setup.py installs.

launch and launch_ros do not exist on these machines, so the file is parsed, not run.
"""

import ast
import pathlib

from helpers.launch_files import launch_graph, literal

REPO = pathlib.Path(__file__).resolve().parent.parent


def test_launch_nodes_are_installed_executables():
    launch = ast.parse((REPO / 'launch' / 'piaug_nav.launch.py').read_text())
    setup = ast.parse((REPO / 'setup.py').read_text())
    nodes, params = launch_graph(launch)
    assert nodes and set(nodes) <= set(literal(setup, 'NODES'))
    for name in nodes:
        assert all((REPO / 'params' / f).is_file() for f in params[name]), name
    assert any(isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description'
               for n in launch.body)
