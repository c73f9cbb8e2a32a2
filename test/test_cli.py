"""The piaug CLI: subcommands listed, exit codes, a user mistake in one line."""

import os
import pathlib
import signal
import subprocess
import sys
import time

from helpers.checks import assert_one_error_line
import pytest

from piaug_nav.core import paths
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


def test_unknown_command_is_a_usage_error():
    result = run('fly')
    assert result.returncode == 2
    assert 'invalid choice' in result.stderr and 'Traceback' not in result.stderr


def test_a_user_error_is_one_line_and_exit_2(tmp_path):
    result = run('evaluate', '--data', str(tmp_path / 'none'), '--models', 'models/kbm_lab.pt',
                 '--out', str(tmp_path / 'out'))
    line = assert_one_error_line(result.returncode, result.stderr, 'piaug evaluate: error:')
    assert 'Traceback' not in line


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


def run_in(cwd, *args):
    """Run the CLI with another working directory than the repository's."""
    return subprocess.run([sys.executable, '-m', 'piaug_nav', *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd)


def test_the_default_params_are_the_package_s_from_any_directory(tmp_path):
    """Run outside the repository, the defaults (params/...) are found in the package.

    The error is about the user's input, not 'params/extract.yaml does not exist'.
    """
    for args, words in (
            (['extract', 'none.bag', '--out', 'ds'], 'none.bag does not exist'),
            (['fit-kbm', '--data', 'none', '--out', 'k.pt'], 'none is not a dataset'),
            (['train', '--method', 'piaug', '--data', 'none'], 'none is not a dataset'),
            (['evaluate', '--data', 'none', '--models', 'k.pt', '--out', 'e'],
             'none is not a dataset')):
        result = run_in(tmp_path, *args)
        line = assert_one_error_line(result.returncode, result.stderr, f'piaug {args[0]}: error:')
        assert words in line and 'params/' not in line, line


def test_a_corrupt_model_file_is_refused_before_any_node_starts(tmp_path):
    (tmp_path / 'bad.pt').write_bytes(b'\x00garbage' * 100)
    (tmp_path / 'run.bag').write_bytes(b'#ROSBAG V2.0\n')  # replay checks the model first
    for args in (['figure8', '--model', 'bad.pt', '--goal-radius', '1', '--runs', '1',
                  '--out', 'f'],
                 ['replay', 'run.bag', '--model', 'bad.pt', '--out', 'r']):
        result = run_in(tmp_path, *args)
        line = assert_one_error_line(result.returncode, result.stderr, f'piaug {args[0]}: error:')
        assert 'bad.pt is not a TorchScript model file' in line, line
    (tmp_path / 'wp.yaml').write_text('not: [yaml')  # mppi_node died of it; replay said 0
    good = str(paths.models_dir() / 'kbm.pt')
    result = run_in(tmp_path, 'replay', 'run.bag', '--model', good, '--waypoints', 'wp.yaml',
                    '--out', 'r')
    line = assert_one_error_line(result.returncode, result.stderr, 'piaug replay: error:')
    assert 'waypoint file wp.yaml is not valid YAML' in line, line
    assert not (tmp_path / 'r').exists()


def test_replay_exits_1_when_the_run_failed(tmp_path, monkeypatch, capsys):
    """A node that died mid-run: the report is written and says so, and the exit code is 1."""
    import json
    from piaug_nav.tools.replay import run as replay_run

    def failed(spec, out, progress):
        out.mkdir(parents=True)
        (out / 'replay.json').write_text(json.dumps({'error': 'mppi_node died (exit 2): # cmd'
                                                     '\n[INFO] x\n[FATAL] out of luck\n'}))
        (out / 'replay.md').write_text('# Replay\n')
        return out / 'replay.md'
    monkeypatch.setattr(replay_run, 'run_replay', failed)
    good = str(paths.models_dir() / 'kbm.pt')
    assert cli.main(['replay', 'x.bag', '--model', good, '--out', str(tmp_path / 'r')]) == 1
    err = capsys.readouterr().err
    assert 'the run failed: mppi_node died (exit 2): [FATAL] out of luck' in err, err
    monkeypatch.setattr(replay_run, 'run_replay', lambda spec, out, progress: (
        failed(spec, out, progress), (out / 'replay.json').write_text('{"error": ""}'))[0])
    assert cli.main(['replay', 'x.bag', '--model', good, '--out', str(tmp_path / 's')]) == 0


@pytest.mark.parametrize('sig', ['SIGTERM', 'SIGHUP', 'SIGQUIT'])
def test_a_signal_ends_a_command_as_ctrl_c_does(sig, tmp_path):
    """``kill`` or a closed terminal: the command's cleanup runs, one line, exit 128 + N.

    Until 2026-12-24 SIGTERM ended ``piaug train`` at once: no finally block, no line (a
    figure-8 run's Supervisor stopped its nodes, exit 143 without a line). The command here
    is ``bench`` with its ``run`` replaced by one that signals itself, inside a Supervisor
    block with a child, and must be interrupted in its sleep.
    """
    script = (
        'import os, signal, sys, time\n'
        'from piaug_nav.tools import cli\n'
        'from piaug_nav.tools.commands import bench\n'
        'from piaug_nav.tools.supervisor import Supervisor\n'
        'def run(args):\n'
        f'    with Supervisor({str(tmp_path)!r}, domain_id=13) as sup:\n'
        '        child = sup.start("child", [sys.executable, "-c", "import time; '
        'time.sleep(120)"])\n'
        '        print(child.popen.pid, flush=True)\n'
        '        try:\n'
        f'            os.kill(os.getpid(), signal.{sig})\n'
        '            time.sleep(60)\n'
        '        finally:\n'
        '            print("cleanup ran", flush=True)\n'
        'bench.run = run\n'
        'sys.exit(cli.main(["bench", "rollout"]))\n')
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 128 + getattr(signal, sig), result.stderr
    pid, cleanup = result.stdout.splitlines()
    assert cleanup == 'cleanup ran'
    assert result.stderr == f'piaug bench rollout: interrupted by {sig}\n'
    assert not os.path.exists(f'/proc/{pid}')  # the Supervisor stopped its child (reaped)


@pytest.mark.parametrize('sig, line', [
    ('SIGINT', 'piaug: interrupted while starting'),
    ('SIGTERM', 'piaug: interrupted by SIGTERM while starting')])
def test_a_signal_while_the_commands_are_imported_is_one_line(sig, line, monkeypatch, capsys):
    """Building the parser imports every command (a second or two: kiss_icp, scipy, torch).

    A Ctrl-C then was a KeyboardInterrupt traceback and a SIGTERM a death without a word
    (outside audit, 2026-12-24: ``piaug train --nproc 2`` interrupted after 0.3 s).
    """
    def slow_parser():
        os.kill(os.getpid(), getattr(signal, sig))
        time.sleep(5)  # the signal's handler raises before this ends
        raise AssertionError(f'{sig} did not interrupt the import')
    monkeypatch.setattr(cli, 'build_parser', slow_parser)
    # Python's own SIGINT handler, as in a `piaug` process (a pytest-xdist worker ignores
    # SIGINT: the signal would never arrive)
    sigint = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        before = signal.getsignal(signal.SIGTERM)
        assert cli.main(['bench', 'rollout']) == 128 + getattr(signal, sig)
        assert capsys.readouterr().err.splitlines() == [line]
        assert signal.getsignal(signal.SIGTERM) == before  # put back
    finally:
        signal.signal(signal.SIGINT, sigint)


@pytest.mark.parametrize('argv', [['export', 'kbm'], ['figure8', '--model', 'models/kbm.pt'],
                                  ['extract', 'no.bag']])
def test_a_second_run_into_the_same_out_is_refused_before_it_starts(argv, tmp_path, capsys):
    """Two runs writing one report or model would interleave their files (each atomic)."""
    from piaug_nav.core.fileio import exclusive
    out = tmp_path / ('k.pt' if argv[0] == 'export' else 'report')
    with exclusive(out, 'the first run'):
        assert cli.main([*argv, '--out', str(out)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f'piaug {argv[0]}: error: another run (pid {os.getpid()}) is writing --out '
                   f'{out}: wait for it or give this run its own (lock file {out}.lock)'], err
    assert not out.exists() and not pathlib.Path(f'{out}.lock').exists()
    assert cli.main(['export', 'kbm', '--out', str(tmp_path / 'alone.pt')]) == 0  # alone: runs
    assert not (tmp_path / 'alone.pt.lock').exists()
