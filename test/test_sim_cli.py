"""``piaug simulate``: files written, progress on stderr, one-line errors with exit code 2."""

import subprocess
import sys

import pytest

from piaug_nav.core.sim.config import SimConfig, WorldConfig
from piaug_nav.core.sim.metadata import load_sim_config, params_yaml
from piaug_nav.tools import cli


@pytest.fixture
def small_params(tmp_path):
    path = tmp_path / 'sim.yaml'
    path.write_text(params_yaml(SimConfig(world=WorldConfig(size=60.0, clear_radius=8.0))))
    return path


def test_simulate_writes_bag_truth_and_metadata(tmp_path, small_params, capsys):
    out = tmp_path / 'out'
    code = cli.main(['simulate', '--out', str(out), '--duration', '0.5', '--profile', 'figure8',
                     '--seed', '7', '--params', str(small_params)])
    assert code == 0
    printed = capsys.readouterr()
    names = sorted(p.name for p in out.iterdir())
    assert names == ['figure8_seed7.bag', 'figure8_seed7.yaml', 'figure8_seed7_truth.npz']
    assert sorted(line.rsplit('/', 1)[-1] for line in printed.out.split()) == names
    assert 'simulate figure8' in printed.err  # the progress bar
    config = load_sim_config(out / 'figure8_seed7.yaml')
    assert config.seed == 7 and config.driver.profile == 'figure8'
    assert config.world.size == 60.0


@pytest.mark.parametrize('argv, message', [
    (['--duration', '0'], '--duration'),
    (['--duration', '1', '--seed', '-3'], '--seed'),
    (['--duration', '1', '--params', 'no/such/file.yaml'], 'no/such/file.yaml'),
    (['--duration', '1', '--name', '../escape'], '--name'),
])
def test_bad_arguments_are_one_line_errors_with_exit_code_2(tmp_path, capsys, argv, message):
    code = cli.main(['simulate', '--out', str(tmp_path / 'o'), '--profile', 'low', *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and len(err.splitlines()) == 1
    assert not (tmp_path / 'o').exists() or not any((tmp_path / 'o').iterdir())


def test_bad_parameter_value_and_out_that_is_a_file(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('sim_node:\n  ros__parameters:\n    world: {size: -5.0}\n')
    assert cli.main(['simulate', '--out', str(tmp_path), '--duration', '1', '--profile',
                     'low', '--params', str(bad)]) == 2
    assert 'world size' in capsys.readouterr().err
    afile = tmp_path / 'file'
    afile.write_text('x')
    assert cli.main(['simulate', '--out', str(afile), '--duration', '1', '--profile',
                     'low']) == 2
    assert 'not a directory' in capsys.readouterr().err


def test_the_real_command_line_rejects_an_unknown_profile(tmp_path):
    result = subprocess.run([sys.executable, '-m', 'piaug_nav', 'simulate', '--out',
                             str(tmp_path), '--duration', '1', '--profile', 'fast'],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert 'invalid choice' in result.stderr and 'Traceback' not in result.stderr
