"""``piaug export``: writes a valid model file and card; user mistakes exit 2 in one line."""

import subprocess
import sys

import torch

from piaug_nav.core.dynamics.modelfile import load_model, portable
from piaug_nav.tools import cli


def test_export_kbm_writes_file_and_card(tmp_path, capsys):
    params = tmp_path / 'kbm.yaml'
    params.write_text('kbm:\n  ros__parameters:\n    wheelbase: 2.5\n    steer_gain: 0.4\n')
    out = tmp_path / 'models' / 'k.pt'
    assert cli.main(['export', 'kbm', '--params', str(params), '--out', str(out)]) == 0
    loaded = load_model(out)
    assert loaded.model_name == 'k' and loaded.metadata['constants']['wheelbase'] == 2.5
    card = out.with_suffix('.md').read_text()
    # the command as run, with no directory of this machine (<tmp>/...)
    assert portable(f'piaug export kbm --params {params} --out {out}') in card
    assert '<tmp>/' in card and 'steer_gain' in card
    assert 'wrote' in capsys.readouterr().out
    assert isinstance(torch.jit.load(str(out)).metadata, str)


def test_user_mistakes_exit_2_with_one_line(tmp_path, capsys):
    blocker = tmp_path / 'file.txt'
    blocker.write_text('x')
    bad_yaml = tmp_path / 'bad.yaml'
    bad_yaml.write_text('kbm:\n  ros__parameters:\n    wheel_base: 2.5\n')
    cases = [
        ['--out', str(tmp_path)],  # a directory
        ['--out', str(tmp_path / 'x.txt')],
        ['--params', str(tmp_path / 'missing.yaml'), '--out', str(tmp_path / 'x.pt')],
        ['--params', str(bad_yaml), '--out', str(tmp_path / 'x.pt')],  # unknown parameter
        ['--out', str(blocker / 'x.pt')],  # cannot create the directory
    ]
    for extra in cases:
        assert cli.main(['export', 'kbm', *extra]) == 2, extra
        err = capsys.readouterr().err
        assert err.startswith('piaug export: error:') and err.count('\n') == 1, err
    assert not (tmp_path / 'x.pt').exists()


def test_no_traceback_from_the_real_command(tmp_path):
    result = subprocess.run([sys.executable, '-m', 'piaug_nav', 'export', 'kbm', '--out',
                             str(tmp_path / 'x.txt')], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2 and 'Traceback' not in result.stderr
    assert result.stderr.count('\n') == 1
