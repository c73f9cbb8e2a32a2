"""The piaug CLI: subcommands listed, honest about what is not implemented, exit codes."""

import subprocess
import sys

import pytest

from piaug_nav.tools import cli

DESIGN_COMMANDS = ['simulate', 'extract', 'fit-kbm', 'train', 'evaluate', 'bench', 'figure8',
                   'replay']


def run(*args):
    return subprocess.run([sys.executable, '-m', 'piaug_nav', *args], capture_output=True,
                          text=True, timeout=120)


def test_help_lists_every_design_command():
    result = run('--help')
    assert result.returncode == 0
    for name in DESIGN_COMMANDS:
        assert name in result.stdout


def test_console_script_is_installed():
    exe = [sys.executable.replace('/python', '/piaug')]
    result = subprocess.run(exe + ['--version'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and 'piaug_nav' in result.stdout


@pytest.mark.parametrize('name', [n for n, module, _, _ in cli.COMMANDS if not module])
def test_unimplemented_commands_say_so(name, capsys):
    assert cli.main([name, '--anything']) == 1
    assert 'not implemented yet' in capsys.readouterr().err


def test_unknown_command_is_a_usage_error():
    result = run('fly')
    assert result.returncode == 2
    assert 'invalid choice' in result.stderr and 'Traceback' not in result.stderr


def test_bench_lists_its_benchmarks_and_is_honest_about_missing_ones(capsys):
    result = run('bench', '--help')
    assert result.returncode == 0
    for name in ('rollout', 'sim', 'mapping', 'mppi'):
        assert name in result.stdout
    from piaug_nav.tools.commands import bench
    missing = [name for name, _, _ in bench.BENCHES if not bench._available(name)]
    for name in missing:
        assert cli.main(['bench', name]) == 1
        assert 'not implemented yet' in capsys.readouterr().err
