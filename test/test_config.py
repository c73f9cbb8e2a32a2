"""Config dataclasses <-> flat ROS parameter names <-> params/*.yaml."""

import dataclasses
from typing import Tuple

import pytest

from piaug_nav.core import config as cfg
from piaug_nav.core.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Noise:
    sigma: Tuple[float, float] = (0.5, 0.25)
    seed: int = 0


@dataclasses.dataclass(frozen=True)
class Controller:
    num_samples: int = 2048
    temperature: float = 0.02
    model_path: str = 'models/kbm.pt'
    enabled: bool = True
    noise: Noise = Noise()

    def __post_init__(self):
        if self.num_samples <= 0:
            raise ValueError('num_samples must be positive')


def test_flatten_names_and_values():
    assert cfg.flatten(Controller()) == {
        'num_samples': 2048, 'temperature': 0.02, 'model_path': 'models/kbm.pt',
        'enabled': True, 'noise.sigma': [0.5, 0.25], 'noise.seed': 0}


def test_build_round_trip_and_coercion():
    assert cfg.build(Controller, cfg.flatten(Controller())) == Controller()
    got = cfg.build(Controller, {'temperature': 1, 'noise.sigma': [1, 2]})
    assert got.temperature == 1.0 and isinstance(got.temperature, float)
    assert got.noise.sigma == (1.0, 2.0) and got.num_samples == 2048


@pytest.mark.parametrize('values,match', [
    ({'num_samples': 'many'}, "'num_samples' must be int"),
    ({'num_samples': True}, "'num_samples' must be int"),
    ({'noise.sigma': [1.0]}, 'needs 2 values'),
    ({'num_samples': -1}, 'num_samples must be positive'),
])
def test_build_rejects_bad_values(values, match):
    with pytest.raises(ConfigError, match=match):
        cfg.build(Controller, values)


def test_load_config_from_ros_params_yaml(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('mppi_node:\n  ros__parameters:\n    use_sim_time: true\n'
                    '    temperature: 0.1\n    noise:\n      seed: 3\n')
    got = cfg.load_config(path, 'mppi_node', Controller)
    assert got == Controller(temperature=0.1, noise=Noise(seed=3))


def test_load_config_errors_name_the_problem(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('mppi_node:\n  ros__parameters:\n    temprature: 0.1\n')
    with pytest.raises(ConfigError, match='unknown parameter.*temprature'):
        cfg.load_config(path, 'mppi_node', Controller)
    with pytest.raises(ConfigError, match='no "other: ros__parameters:" section'):
        cfg.load_config(path, 'other', Controller)
    with pytest.raises(ConfigError, match='cannot read'):
        cfg.load_config(tmp_path / 'missing.yaml', 'mppi_node', Controller)
    path.write_text('a: [1,\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        cfg.load_config(path, 'mppi_node', Controller)


def test_load_config_from_several_files_later_ones_override(tmp_path):
    base, extra, other = tmp_path / 'base.yaml', tmp_path / 'extra.yaml', tmp_path / 'o.yaml'
    base.write_text('mppi_node:\n  ros__parameters:\n    temperature: 0.1\n'
                    '    noise:\n      seed: 3\n')
    extra.write_text('mppi_node:\n  ros__parameters:\n    noise:\n      seed: 7\n')
    other.write_text('sim_node:\n  ros__parameters:\n    seed: 1\n')  # no mppi_node section
    got = cfg.load_config([base, extra, other], 'mppi_node', Controller)
    assert got == Controller(temperature=0.1, noise=Noise(seed=7))
    with pytest.raises(ConfigError, match='no "mppi_node: ros__parameters:" section'):
        cfg.load_config([other, base], 'mppi_node', Controller)  # the first must have it


def test_figure8_turn_params_add_to_the_experiment_params():
    from piaug_nav.core.control.controller import ControllerConfig
    from piaug_nav.core.paths import params_file
    got = cfg.load_config([params_file('mppi.yaml'), params_file('figure8_turn.yaml')],
                          'mppi_node', ControllerConfig)
    assert got.mppi.primitives and got.costs.waypoints.turning_radius == 4.0
