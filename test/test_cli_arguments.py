"""Command-line arguments no command can use are one usage line and exit 2, before any work.

The outside audit of 2026-12-24 (NaN, inf, negative seeds, huge counts, an unwritable --json)
found these accepted: some failed minutes later with a traceback, some not at all.
"""

import argparse

import pytest

from piaug_nav.tools import cli
from piaug_nav.tools.commands import argtypes
from piaug_nav.tools.experiments import figure8 as f8


@pytest.mark.parametrize('argv,needle', [
    (['figure8', '--goal-radius', 'nan'], '--goal-radius: must be a finite number > 0'),
    (['figure8', '--goal-radius', '4', 'inf'], '--goal-radius: must be a finite number > 0'),
    (['figure8', '--max-speed', 'nan'], '--max-speed: must be a finite number > 0'),
    (['figure8', '--time-limit', 'nan'], '--time-limit: must be a finite number > 0'),
    (['figure8', '--samples', '999999999999'], '--samples: must be an integer from 0 to 1048576'),
    (['figure8', '--seed', '-1'], '--seed: must be an integer from 0'),
    (['figure8', '--runs', '0'], '--runs: must be an integer from 1 to 1000'),
    (['replay', 'x.bag', '--rate', 'inf'], '--rate: must be a finite number > 0'),
    (['replay', 'x.bag', '--start', 'nan'], '--start: must be a finite number >= 0'),
    (['replay', 'x.bag', '--duration', 'inf'], '--duration: must be a finite number >= 0'),
    (['bench', 'sim', '--duration', '1e308'], '--duration: must be a finite number > 0 and <='),
    (['bench', 'sim', '--seed', '-1'], '--seed: must be an integer from 0'),
    (['bench', 'mapping', '--speed', 'nan'], '--speed: must be a finite number > 0'),
    (['bench', 'mppi', '--K', '4'], '--K: must be an integer from 18 to'),  # room for primitives
    (['bench', 'mppi', '--fit-ms', 'nan'], '--fit-ms: must be a finite number >= 0'),
    (['bench', 'rollout', '--K', '99999999999999999999'], '--K: must be an integer from 1 to'),
    (['export', 'network', '--out', 'x.pt', '--seed', '1e23'], '--seed: an integer is needed'),
])
def test_unusable_numbers_are_a_usage_error(argv, needle, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and needle in err and 'Traceback' not in err, err


def test_the_argument_types_accept_their_bounds_and_refuse_beyond():
    assert argtypes.positive('1e-9') == 1e-9 and argtypes.nonnegative('0') == 0.0
    assert argtypes.seed('0') == 0 and argtypes.seed(str(2 ** 63 - 1)) == 2 ** 63 - 1
    assert argtypes.real(0.0, 1.0)('1') == 1.0 and argtypes.integer(2, 3)('3') == 3
    for parse, text in ((argtypes.positive, '0'), (argtypes.positive, '-inf'),
                        (argtypes.finite, 'nan'), (argtypes.seed, str(2 ** 63)),
                        (argtypes.real(0.0, 1.0), '1.0000001'), (argtypes.count, '0'),
                        (argtypes.samples, str(2 ** 20 + 1)), (argtypes.count, '1.5')):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(text)


def test_an_unwritable_json_path_is_refused_before_the_benchmark_runs(tmp_path, capsys):
    folder = tmp_path / 'out.json'
    folder.mkdir()
    for path, needle in (('/proc/x.json', 'cannot write there'), (str(folder), 'directory')):
        assert cli.main(['bench', 'mppi', '--quick', '--json', path]) == 2
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and needle in err and 'Traceback' not in err, err
        assert err.startswith('piaug bench mppi: error: --json'), err  # which benchmark


def test_bench_mppi_names_its_own_option_for_a_kbm_file(capsys):
    """The export helper it shares used to say --from, an option bench mppi does not have."""
    argv = ['bench', 'mppi', '--quick', '--no-fused', '--fit-ms', '0', '--model',
            'models/kbm.pt']
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert '--model models/kbm.pt: not a network model file' in err and '--from' not in err


def test_an_os_error_reaching_the_cli_is_one_line_and_exit_2(monkeypatch, capsys):
    from piaug_nav.tools.commands import coverage

    def fails(args):
        raise PermissionError(13, 'Permission denied', '/somewhere/report.md')
    monkeypatch.setattr(coverage, 'run', fails)
    assert cli.main(['coverage', '--train', 'a', '--eval', 'b', '--out', 'c']) == 2
    assert capsys.readouterr().err == (
        'piaug coverage: error: Permission denied: /somewhere/report.md\n')


@pytest.mark.parametrize('change', [{'goal_radius': float('nan')}, {'max_speed': float('inf')},
                                    {'time_limit': float('nan')}, {'corridor': float('nan')},
                                    {'num_samples': 2 ** 20 + 1}, {'seed': -1},
                                    {'runs': 0}])
def test_figure8_config_refuses_what_would_fail_in_the_nodes(change):
    with pytest.raises(ValueError):
        f8.Figure8Config(**change)


@pytest.mark.parametrize('argv,needle', [
    (['replay', 'x.bag', '--model', 'models'], 'model file models is a directory, not a file'),
    (['figure8', '--params', 'params'], 'params file params is a directory, not a file'),
    (['replay', 'x.bag', '--model', 'models/none.pt'], 'model file models/none.pt does not exist'),
])
def test_a_directory_given_for_a_file_is_called_one(argv, needle, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and needle in err, err


@pytest.mark.parametrize('argv', [
    ['simulate', '--out', '', '--duration', '1', '--profile', 'low'],
    ['extract', 'x.bag', '--out', ''],
    ['evaluate', '--data', '', '--models', 'm.pt', '--out', 'r'],
    ['replay', ''], ['replay', 'x.bag', '--model', ''],
])
def test_an_empty_path_is_refused_not_taken_for_the_current_folder(argv, capsys, tmp_path,
                                                                   monkeypatch):
    monkeypatch.chdir(tmp_path)  # simulate --out '' wrote its bag here
    assert cli.main(argv) == 2
    assert 'must not be empty' in capsys.readouterr().err and not list(tmp_path.iterdir())


def test_a_fifo_for_a_params_file_or_a_bag_is_refused_without_blocking(tmp_path, capsys):
    import os
    fifo = tmp_path / 'params.yaml'
    os.mkfifo(fifo)  # reading it would wait for a writer forever
    assert cli.main(['export', 'kbm', '--out', str(tmp_path / 'k.pt'), '--params',
                     str(fifo)]) == 2
    assert 'is not a regular file' in capsys.readouterr().err
    assert cli.main(['replay', str(fifo)]) == 2
    assert 'bag' in capsys.readouterr().err
