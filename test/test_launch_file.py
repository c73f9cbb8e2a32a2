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


def _launch_with_stand_ins(monkeypatch, arguments):
    """Run piaug_nav.launch.py against minimal stand-ins of launch's classes.

    Return {node name: Node keyword arguments} for the launch arguments ``arguments``
    (the others at their declared defaults), as ``ros2 launch`` would evaluate them.
    """
    import importlib.util
    import sys
    import types

    class Entity:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]
    modules = {
        'launch': {'LaunchDescription': Entity},
        'launch.actions': {'DeclareLaunchArgument': type('Declare', (Entity,), {}),
                           'OpaqueFunction': type('Opaque', (Entity,), {})},
        'launch.substitutions': {'LaunchConfiguration': LaunchConfiguration},
        'launch_ros': {}, 'launch_ros.actions': {'Node': Entity},
        'ament_index_python': {},
        'ament_index_python.packages': {'get_package_share_directory': lambda p: '/share'},
    }
    for name, members in modules.items():
        monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(**members))
    spec = importlib.util.spec_from_file_location('vehicle_launch',
                                                  REPO / 'launch' / 'piaug_nav.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    entities = module.generate_launch_description().args[0]
    declared = {e.args[0]: e.kwargs['default_value'] for e in entities
                if type(e).__name__ == 'Declare'}
    assert set(arguments) <= set(declared)
    context = {**declared, **arguments}
    nodes = [n for e in entities if type(e).__name__ == 'Opaque'
             for n in e.kwargs['function'](context)]
    return {n.kwargs['name']: n.kwargs for n in nodes}


def test_launch_arguments_reach_the_nodes_and_defaults_stay_in_the_params_files(monkeypatch):
    nodes = _launch_with_stand_ins(monkeypatch, {})
    assert sorted(nodes) == sorted(launch_graph(ast.parse(
        (REPO / 'launch' / 'piaug_nav.launch.py').read_text()))[0])
    for name, node in nodes.items():
        *files, overrides = node['parameters']
        assert files[-1] == '/share/params/tartandrive.yaml', name
        assert overrides == {'use_sim_time': False}, name  # model_path: params/mppi.yaml's
    nodes = _launch_with_stand_ins(monkeypatch, {
        'model_path': 'models/kbm.pt', 'waypoint_file': '/data/course.yaml',
        'conventions': 'simulator.yaml', 'use_sim_time': 'true'})
    assert nodes['mppi_node']['parameters'][-1] == {
        'use_sim_time': True, 'model_path': 'models/kbm.pt',
        'waypoint_file': '/data/course.yaml'}
    assert nodes['costmap_node']['parameters'][-1] == {'use_sim_time': True}
    assert all(n['parameters'][-2] == '/share/params/simulator.yaml' for n in nodes.values())
