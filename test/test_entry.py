"""The nodes' console scripts (piaug_nav/ros/entry.py): Ctrl-C while a node module imports."""

import ast
import importlib
import pathlib

from helpers.launch_files import literal
import pytest

from piaug_nav.ros import entry

NODES = literal(ast.parse((pathlib.Path(__file__).resolve().parent.parent / 'setup.py')
                          .read_text()), 'NODES')


def test_ctrl_c_during_the_import_is_one_line_and_exit_130(monkeypatch, capsys):
    def interrupted(name):
        raise KeyboardInterrupt
    monkeypatch.setattr(importlib, 'import_module', interrupted)
    with pytest.raises(SystemExit) as exit_:
        entry.mppi_node()
    assert exit_.value.code == 130
    err = capsys.readouterr().err.splitlines()
    assert err == ['[FATAL] mppi_node: interrupted while starting']


def test_every_node_has_its_console_script_and_each_runs_its_module(monkeypatch):
    ran = []

    class Module:
        def __init__(self, name):
            self.name = name

        def main(self):
            ran.append(self.name)
    monkeypatch.setattr(importlib, 'import_module', Module)
    for name in NODES:
        getattr(entry, name)()
    assert ran == [f'piaug_nav.ros.{name}' for name in NODES]
