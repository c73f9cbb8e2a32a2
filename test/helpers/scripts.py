"""Load a development script of ``tools/`` (not a package) as a module for its tests."""

import importlib.util
import pathlib
import types

TOOLS = pathlib.Path(__file__).resolve().parents[2] / 'tools'


def load_tool(name: str) -> types.ModuleType:
    """Return ``tools/<name>.py`` imported as the module ``name``."""
    spec = importlib.util.spec_from_file_location(name, TOOLS / f'{name}.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
