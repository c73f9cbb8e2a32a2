"""A run's metadata YAML: every simulator parameter (a valid params file) plus run facts.

Layout::

    sim_node:
      ros__parameters: {seed: 3, vehicle: {...}, world: {...}, ...}   # the whole SimConfig
    run:
      profile: balanced, duration: 60.0, format: ros1, bag: ..., truth: ...,
      topics: [{name, type, rate_hz, count}], custom_types: {...}, ...

``load_sim_config(path)`` rebuilds the ``SimConfig`` (so ``World.from_metadata`` rebuilds the
world); ``params/sim.yaml`` has the same ``sim_node`` section with what a user changes.
"""

import pathlib
from typing import Any, Dict, Union

import yaml

from piaug_nav.core import config as cfg
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import write_text_atomic
from piaug_nav.core.sim.config import SimConfig

NODE = 'sim_node'
PathLike = Union[str, pathlib.Path]


def config_to_params(config: SimConfig) -> Dict[str, Any]:
    """Return the nested {group: {field: value}} parameters of ``config``."""
    out: Dict[str, Any] = {}
    for dotted, value in cfg.flatten(config).items():
        node = out
        *groups, leaf = dotted.split('.')
        for group in groups:
            node = node.setdefault(group, {})
        node[leaf] = value
    return out


class _Dumper(yaml.SafeDumper):
    """Block mappings, one-line lists, literal blocks for multi-line strings."""


_Dumper.add_representer(list, lambda d, v: d.represent_sequence(
    'tag:yaml.org,2002:seq', v, flow_style=True))
_Dumper.add_representer(str, lambda d, v: d.represent_scalar(
    'tag:yaml.org,2002:str', v, style='|' if '\n' in v else None))


def params_yaml(config: SimConfig, run: Dict[str, Any] = None) -> str:
    """Return the YAML text of a params file (and, with ``run``, of a run's metadata)."""
    doc: Dict[str, Any] = {NODE: {'ros__parameters': config_to_params(config)}}
    if run is not None:
        doc['run'] = run
    return yaml.dump(doc, Dumper=_Dumper, sort_keys=False, default_flow_style=False, width=99)


def write_metadata(path: PathLike, config: SimConfig, run: Dict[str, Any]) -> None:
    """Write a run's metadata YAML atomically."""
    write_text_atomic(path, '# Simulated data (piaug simulate); see docs/simulator.md\n'
                      + params_yaml(config, run))


def load_sim_config(path: PathLike) -> SimConfig:
    """Return the SimConfig of a params file or of a run's metadata YAML."""
    return cfg.load_config(path, NODE, SimConfig)


def read_run(path: PathLike) -> Dict[str, Any]:
    """Return the ``run`` section of a metadata YAML."""
    try:
        data = yaml.safe_load(pathlib.Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise UserError(f'cannot read simulator metadata {path}: {exc}') from None
    if not isinstance(data, dict) or not isinstance(data.get('run'), dict):
        raise UserError(f'{path} has no "run:" section (not a simulator metadata file)')
    return data['run']
