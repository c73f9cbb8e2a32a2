"""The node graph as supervised processes: each node with its params files, the monitor.

Shared by ``piaug figure8`` (sim_node + mapping + controller) and ``piaug replay``
(bag_replay_node + mapping + controller). Every node gets its own params file(s)
(``core.graph``, the one description of the graph) and then the experiment's file, whose
sections override per node (ROS 2: later files win).
"""

import pathlib
import sys
from typing import Dict, Iterable, Mapping, Optional, Sequence

from piaug_nav.core import graph as node_graph, paths
from piaug_nav.tools.supervisor import _param_text, GraphFile, node_command, Supervisor


def start_node(sup: Supervisor, name: str, extra_files: Sequence = (),
               params: Optional[Mapping] = None, remap: Optional[Mapping] = None) -> None:
    """Start node executable ``name`` with its params files, ``extra_files`` and ``params``."""
    files = [paths.params_file(f) for f in node_graph.params_files(name)] + list(extra_files)
    sup.start(name, node_command(name, files, params, remap))


def start_monitor(sup: Supervisor, run_dir: pathlib.Path, topics: Dict[str, str],
                  use_sim_time: bool = True) -> GraphFile:
    """Start monitor_node recording ``topics`` ({name: type}); return its graph file."""
    graph = run_dir / 'graph.json'
    graph.unlink(missing_ok=True)
    sup.start('monitor_node', node_command('monitor_node', params={
        'topics': [f'{t}:{m}' for t, m in topics.items()],
        'record_file': str(run_dir / 'records.npz'), 'graph_file': str(graph),
        'use_sim_time': use_sim_time}))
    return GraphFile(graph)


def start_recorder(sup: Supervisor, bag: pathlib.Path, topics: Dict[str, str],
                   use_sim_time: bool = True) -> None:
    """Start recorder_node (``python -m``) writing ``topics`` into the MCAP bag ``bag``."""
    params = {'bag': str(bag), 'topics': [f'{t}:{m}' for t, m in topics.items()],
              'use_sim_time': use_sim_time}
    sup.start('recorder_node', [sys.executable, '-m', 'piaug_nav.ros.recorder_node',
                                '--ros-args'] + [w for k, v in params.items()
                                                 for w in ('-p', f'{k}:={_param_text(v)}')],
              stop_last=True)  # hears the controller's last status (STOPPED) and /cmd


def wait_for_graph(sup: Supervisor, graph: GraphFile, names: Iterable[str],
                   timeout: float) -> bool:
    """Wait until every node of ``names`` is in the graph (raises if a child died)."""
    return sup.wait_until(lambda: graph.has_nodes(names), timeout)
