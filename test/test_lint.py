"""Lint with the ament conventions (flake8 settings of ament_flake8 in setup.cfg)."""

import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parent.parent


def test_flake8_ament_conventions():
    result = subprocess.run(
        [sys.executable, '-m', 'flake8', 'piaug_nav', 'test', 'tools', 'launch', 'setup.py'],
        cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_flake8_catches_a_violation(tmp_path):
    bad = tmp_path / 'bad.py'
    bad.write_text('x = "double quotes"\n' + "y = '" + 'a' * 100 + "'\n")
    result = subprocess.run([sys.executable, '-m', 'flake8', '--config', str(REPO / 'setup.cfg'),
                             str(bad)], capture_output=True, text=True)
    assert 'Q000' in result.stdout and 'E501' in result.stdout, result.stdout
