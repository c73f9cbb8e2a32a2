"""The replay and simulator launch files name installed executables and existing params.

launch and launch_ros do not exist on these machines, so the files are parsed, not run.
"""

import ast
import pathlib

from helpers.launch_files import launch_graph, literal

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent


@pytest.mark.parametrize('name', ['replay.launch.py', 'sim.launch.py'])
def test_launch_file_nodes_and_params(name):
    launch = ast.parse((REPO / 'launch' / name).read_text())
    installed = set(literal(ast.parse((REPO / 'setup.py').read_text()), 'NODES'))
    nodes, params = launch_graph(launch)
    assert nodes and set(nodes) <= installed
    for node in nodes:
        for f in params[node]:
            assert (REPO / 'params' / f).is_file(), (node, f)
    assert any(isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description'
               for n in launch.body)


def test_replay_launch_keeps_the_recorded_cmd_off_the_controller_topic():
    import yaml
    params = yaml.safe_load((REPO / 'params' / 'bag_replay_node.yaml').read_text())
    remap = params['bag_replay_node']['ros__parameters']['remap']
    assert '/cmd:=/recorded/cmd' in remap
