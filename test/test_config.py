"""Config dataclasses <-> flat ROS parameter names <-> params/*.yaml."""

import dataclasses
from typing import Tuple

import pytest

from piaug_nav.core import config as cfg
from piaug_nav.core.control import config as cc
from piaug_nav.core.control.controller import ControllerConfig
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


DECLARED = {'use_sim_time', 'temperature', 'num_samples', 'noise.seed', 'noise.sigma'}


def _args(*files, params=()):
    out = ['mppi_node', '--ros-args']
    for f in files:
        out += ['--params-file', str(f)]
    for p in params:
        out += ['-p', p]
    return out


def test_ros_arguments_reads_files_in_order_and_the_p_names():
    files, names = cfg.ros_arguments(['x', 'ignored', '--ros-args', '--params-file', 'a.yaml',
                                      '-p', 'noise.seed:=3', '--param', 'b:=1', '--',
                                      '-p', 'not_ros:=1', '--ros-args', '--params-file',
                                      'b.yaml'])
    assert files == ['a.yaml', 'b.yaml'] and names == {'noise.seed', 'b'}


def test_a_p_rule_that_names_its_node_is_checked_for_that_node_only():
    """The rcl rule ``-p node:name:=value``: mppi_node refused its own right name as unknown.

    Outside audit, 2026-12-24: ``-p mppi_node:mppi.num_samples:=64`` gave "unknown
    parameter(s) for mppi_node: mppi_node:mppi.num_samples", and a rule for another node
    (which rcl leaves to that node) was refused too.
    """
    argv = ['--ros-args', '-p', 'mppi_node:mppi.num_samples:=64', '-p', '/ns/mppi_node:a:=1',
            '-p', 'costmap_node:resolution:=0.5', '-p', '/**:b:=1', '-p', 'c:=x:y']
    assert cfg.ros_arguments(argv, 'mppi_node')[1] == {'mppi.num_samples', 'a', 'c'}
    cfg.check_ros_arguments('mppi_node', DECLARED, lambda n: None,
                            ['--ros-args', '-p', 'mppi_node:num_samples:=64',
                             '-p', 'costmap_node:bogus:=1'])
    with pytest.raises(cfg.ConfigError, match=r'unknown parameter\(s\) for mppi_node: '
                       r'num_sample \(did you mean num_samples\?\)'):
        cfg.check_ros_arguments('mppi_node', DECLARED, lambda n: None,
                                ['--ros-args', '-p', 'mppi_node:num_sample:=64'])


def test_unknown_names_of_the_own_section_or_a_p_are_refused_with_the_close_one(tmp_path):
    own = tmp_path / 'own.yaml'
    own.write_text('mppi_node:\n  ros__parameters:\n    temperatur: 0.1\n')
    with pytest.raises(ConfigError, match=r'temperatur \(did you mean temperature\?\)'):
        cfg.check_ros_arguments('mppi_node', DECLARED, lambda n: None, _args(own))
    with pytest.raises(ConfigError, match='unknown parameter.*num_sample '):
        cfg.check_ros_arguments('mppi_node', DECLARED, lambda n: None,
                                _args(params=['num_sample:=4']))
    group = tmp_path / 'group.yaml'
    group.write_text('mppi_node:\n  ros__parameters:\n    noise: 5\n')
    with pytest.raises(ConfigError, match=r'noise of mppi_node is a group of parameters'):
        cfg.check_ros_arguments('mppi_node', DECLARED, lambda n: None, _args(group))
    # a /** section is every node's: names this node lacks are other nodes', as in ROS; the
    # parameters rclpy owns are no typo
    wild = tmp_path / 'wild.yaml'
    wild.write_text('/**:\n  ros__parameters:\n    other_nodes_name: 1\n'
                    'mppi_node:\n  ros__parameters:\n    use_sim_time: true\n'
                    '    qos_overrides./cmd.publisher.depth: 5\n')
    cfg.check_ros_arguments('mppi_node', DECLARED, lambda n: None, _args(wild))


def test_a_later_file_of_another_type_that_rcl_dropped_is_refused(tmp_path):
    first, later = tmp_path / 'first.yaml', tmp_path / 'later.yaml'
    first.write_text('mppi_node:\n  ros__parameters:\n    temperature: 0.5\n'
                     '    num_samples: 1\n')
    later.write_text('mppi_node:\n  ros__parameters:\n    temperature: soon\n')
    in_force = {'temperature': 0.5, 'num_samples': 1}.get  # rcl kept the first file's value
    with pytest.raises(ConfigError, match=r"later.yaml gives 'soon' \(string\) after an earlier "
                       r"file's 0.5 \(double\)"):
        cfg.check_ros_arguments('mppi_node', DECLARED, in_force, _args(first, later))
    cfg.check_ros_arguments('mppi_node', DECLARED, in_force,  # a -p wins over every file
                            _args(first, later, params=['temperature:=0.2']))
    later.write_text('mppi_node:\n  ros__parameters:\n    num_samples: 2.5\n')
    with pytest.raises(ConfigError, match='num_samples'):  # int then double: 2.5 dropped
        cfg.check_ros_arguments('mppi_node', DECLARED, in_force, _args(first, later))
    later.write_text('mppi_node:\n  ros__parameters:\n    num_samples: 1.0\n')
    cfg.check_ros_arguments('mppi_node', DECLARED, in_force, _args(first, later))  # one number
    later.write_text('mppi_node:\n  ros__parameters:\n    temperature: 0.25\n')
    cfg.check_ros_arguments('mppi_node', DECLARED, {'temperature': 0.25}.get,
                            _args(first, later))  # the same type: rcl took the later one


def test_figure8_turn_params_add_to_the_experiment_params():
    from piaug_nav.core.paths import params_file
    got = cfg.load_config([params_file('mppi.yaml'), params_file('figure8_turn.yaml')],
                          'mppi_node', ControllerConfig)
    assert got.mppi.primitives and got.costs.waypoints.turning_radius == 4.0


@pytest.mark.parametrize('make, match', [
    (lambda: cc.CostmapCost(weight=-1.0), 'costs.costmap: power must be > 0 and weight'),
    (lambda: cc.CostmapCost(lethal_penalty=-1.0), 'lethal_penalty'),
    (lambda: cc.WaypointCost(power=0.0), 'costs.waypoints: power must be > 0'),
    (lambda: cc.SpeedCost(limit_weight=-10.0), 'costs.speed'),
    (lambda: cc.SmoothnessCost(steer=-0.5), 'costs.smoothness'),
    (lambda: cc.MPPIConfig(retry_limit=-5), 'retry_limit and control_cost must be >= 0'),
    (lambda: cc.MPPIConfig(control_cost=-0.1), 'retry_limit and control_cost'),
    (lambda: ControllerConfig(goal_radius=-1.0), 'goal_radius must be >= 0'),
    (lambda: ControllerConfig(default_goal_radius=0.0), 'default_goal_radius > 0'),
    (lambda: ControllerConfig(odom_timeout=1e300), 'at most 60 s'),
    (lambda: ControllerConfig(solve_budget=61.0), 'at most 60 s'),
])
def test_controller_values_that_would_drive_unsafely_are_refused(make, match):
    """Values the outside audit of 2026-12-24 saw accepted are refused.

    A negative critic weight rewards what it penalises; a timeout of 1e300 s never stops for
    stale input.
    """
    with pytest.raises(ValueError, match=match):
        make()
