"""The core never imports rclpy: only piaug_nav/ros/ may (STYLE.md principle 1)."""

import ast
import pathlib

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / 'piaug_nav'


def rclpy_imports(path: pathlib.Path):
    """Yield the line numbers of imports of rclpy (or its submodules) in a file."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or '']
        else:
            continue
        if any(n == 'rclpy' or n.startswith('rclpy.') for n in names):
            yield node.lineno


def test_rclpy_only_under_nodes():
    offenders = [f'{p.relative_to(PACKAGE.parent)}:{line}'
                 for p in sorted(PACKAGE.rglob('*.py'))
                 if 'nodes' not in p.relative_to(PACKAGE).parts[:1]
                 for line in rclpy_imports(p)]
    assert not offenders, f'rclpy imported outside piaug_nav/ros/: {offenders}'


def test_checker_finds_an_import(tmp_path):
    f = tmp_path / 'x.py'
    f.write_text('import os\nfrom rclpy.node import Node\nimport rclpy.qos as q\n')
    assert list(rclpy_imports(f)) == [2, 3]
