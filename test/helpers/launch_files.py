"""Read launch files and setup.py without running them (no launch system here)."""

import ast


def literal(tree: ast.AST, name: str):
    """Return the literal value assigned to ``name`` at any level of a parsed module."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', None) == name
                                                for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f'{name} not found')
