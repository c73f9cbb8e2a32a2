"""The nodes' console scripts (piaug_nav/ros/entry.py): Ctrl-C while a node module imports."""

import ast
import importlib
import os
import pathlib
import signal
import time

from helpers.launch_files import literal
import pytest

from piaug_nav.ros import entry

NODES = literal(ast.parse((pathlib.Path(__file__).resolve().parent.parent / 'setup.py')
                          .read_text()), 'NODES')


_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1,
            signal.SIGUSR2)


@pytest.fixture(autouse=True)
def _handlers_back():
    """Put pytest's handlers back: the scripts leave the stop signals ignored (they end)."""
    saved = {s: signal.getsignal(s) for s in _SIGNALS}
    yield
    for s, handler in saved.items():
        signal.signal(s, handler)


def test_ctrl_c_during_the_import_is_one_line_and_exit_130(monkeypatch, capsys):
    def interrupted(name):
        raise KeyboardInterrupt
    monkeypatch.setattr(importlib, 'import_module', interrupted)
    with pytest.raises(SystemExit) as exit_:
        entry.mppi_node()
    assert exit_.value.code == 130
    err = capsys.readouterr().err.splitlines()
    assert err == ['[FATAL] mppi_node: interrupted while starting']


@pytest.mark.parametrize('phase', ['import', 'main'])
def test_sigterm_before_the_node_took_over_is_one_line_and_exit_143(monkeypatch, capsys, phase):
    """SIGTERM while the node module imports (or before run_node's handlers): one line.

    Before: the default action, exit 143 and no output at all (outside audit, 2026-12-24:
    SIGTERM 0.6 s after the start).
    """
    class Module:
        def main(self):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the handler raises before this ends

    def load(name):
        if phase == 'import':
            Module().main()
        return Module()
    monkeypatch.setattr(importlib, 'import_module', load)
    with pytest.raises(SystemExit) as exit_:
        entry.mppi_node()
    assert exit_.value.code == 143
    when = ' while starting' if phase == 'import' else ''
    assert capsys.readouterr().err.splitlines() == [
        f'[FATAL] mppi_node: interrupted by SIGTERM{when}']
    # the script is ending: a late signal is ignored, not the end of the teardown
    assert all(signal.getsignal(s) == signal.SIG_IGN for s in _SIGNALS)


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
