"""params/tartandrive.yaml and params/simulator.yaml reach every consumer, with valid names."""

import ast
import pathlib

from helpers.launch_files import literal
import pytest

from piaug_nav.core.config import load_config
from piaug_nav.core.control.controller import ControllerConfig
from piaug_nav.core.data.config import ExtractConfig
from piaug_nav.core.mapping.pipeline import CostmapNodeConfig

REPO = pathlib.Path(__file__).resolve().parent.parent
CONSUMERS = {'extract': ('extract.yaml', ExtractConfig),
             'mppi_node': ('mppi.yaml', ControllerConfig),
             'costmap_node': ('costmap_node.yaml', CostmapNodeConfig)}


@pytest.mark.parametrize('node', sorted(CONSUMERS))
def test_both_files_load_for_every_consumer(node):
    own, cls = CONSUMERS[node]
    td = load_config([REPO / 'params' / own, REPO / 'params' / 'tartandrive.yaml'], node, cls)
    assert (td.conventions.twist_frame, td.conventions.offset) == ('auto', None)
    sim = load_config([REPO / 'params' / own, REPO / 'params' / 'simulator.yaml'], node, cls)
    assert (sim.conventions.twist_frame, sim.conventions.offset) == ('child', 0.0)


@pytest.mark.parametrize('name, expected', [('replay.launch.py', 'tartandrive.yaml'),
                                            ('piaug_nav.launch.py', 'tartandrive.yaml'),
                                            ('sim.launch.py', 'simulator.yaml')])
def test_launch_files_pass_the_conventions_to_every_node(name, expected):
    text = (REPO / 'launch' / name).read_text()
    assert literal(ast.parse(text), 'CONVENTIONS') == expected
    assert 'heading_offset' not in text  # nothing set by hand
