"""Read launch files and setup.py without running them (no launch system here)."""

import ast


def literal(tree: ast.AST, name: str):
    """Return the literal value assigned to ``name`` at any level of a parsed module."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', None) == name
                                                for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f'{name} not found')


def launch_graph(tree: ast.AST):
    """Return (nodes, {node: params files}) of a launch file that reads ``core.graph``."""
    from piaug_nav.core.graph import GRAPHS, params_files
    assert any(isinstance(n, ast.ImportFrom) and n.module == 'piaug_nav.core.graph'
               for n in ast.walk(tree)), 'the launch file does not read piaug_nav.core.graph'
    nodes = GRAPHS[literal(tree, 'GRAPH')]
    return nodes, {n: params_files(n) for n in nodes}
