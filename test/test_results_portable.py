"""Committed results name no path of the machine that made them (only repository paths)."""

import json
import pathlib

from helpers.checks import strings_where
import pytest

RESULTS = pathlib.Path(__file__).resolve().parent.parent / 'docs' / 'results'
# the leading directories of machine paths; ROS topic names ('/cmd') also start with '/'
MACHINE = ('/tmp/', '/home/', '/root/', '/work/', '/opt/', '/usr/', '/var/', '/mnt/')


def _machine_paths(value):
    return strings_where(value, lambda s: s.startswith(MACHINE))


def test_machine_path_finder_on_a_hand_made_record():
    record = {'bag': '/tmp/x/a.bag', 'topics': {'/cmd': 1}, 'runs': [{'dir': 'kbm_r1/run1'},
                                                                     '/home/me/nav/models/k.pt']}
    assert _machine_paths(record) == ['/tmp/x/a.bag', '/home/me/nav/models/k.pt']


@pytest.mark.parametrize('path', sorted(RESULTS.rglob('*.json')),
                         ids=lambda p: str(p.relative_to(RESULTS)))
def test_committed_result_holds_no_machine_path(path: pathlib.Path):
    assert _machine_paths(json.loads(path.read_text())) == []
