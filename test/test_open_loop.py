"""tools.experiments.open_loop: held commands on flat ground, models against the vehicle."""

import json
import shutil

from helpers.checks import assert_one_error_line
import pytest

from piaug_nav.tools.experiments import open_loop as ol, turning


def test_a_small_run_writes_both_tables_with_the_truth_and_every_model(tmp_path, monkeypatch):
    monkeypatch.setattr(ol, 'SPEED_THROTTLES', (0.0, 0.6))
    monkeypatch.setattr(ol, 'SPEED_TIMES', (1.0, 2.0))
    monkeypatch.setattr(ol, 'TURNS', ((0.45, 0.3, -0.8),))
    monkeypatch.setattr(ol, 'TURN_SECONDS', 1.0)
    monkeypatch.setattr(ol, 'PLAN_THROTTLES', (0.0, 0.6))
    monkeypatch.setattr(ol, 'PLAN_STEERS', (-1.0,))
    monkeypatch.chdir(tmp_path)
    repo = ol.paths.models_dir()
    assert ol.main(['--models', str(repo / 'kbm.pt'), '--out', 'out']) == 0
    result = json.loads((tmp_path / 'out/open_loop.json').read_text())
    idle, full = result['speed']
    assert idle['truth'] == [0.0, 0.0]  # throttle 0 from rest: the vehicle stands
    assert 0.1 < full['truth'][0] < full['truth'][1]  # throttle 0.6 accelerates it
    assert len(full['kbm']) == 2 and all(v > 0 for v in full['kbm'])
    turn, = result['turning']
    assert turn['start_speed'] > 0.5 and turn['truth'] > 0.2  # steer < 0: to the left
    assert turn['kbm'] > 0.0
    text = (tmp_path / 'out/open_loop.md').read_text()
    assert '| 0.6 | ' in text and f"({turn['kbm'] / turn['truth']:.2f})" in text
    stand, go = result['plans']
    # throttle 0: the vehicle and the KBM stand at the origin for the whole horizon; the cost
    # is the Dubins cost-to-go from there (4 m radius), the running distance (0.1 x 5 m) and
    # the speed term (0.01 x (0 - 5)^2) and the smoothness of the first step from the last
    # command sent, (0, 0), to (0, -1): 0.5 x 1^2
    zero = ol.torch.zeros(1)
    to_go = float(ol.critics.dubins_to_point(zero, zero, zero + 1, zero, zero - 4, zero + 3,
                                             4.0)[0])
    assert 8.0 < to_go < 20.0  # the goal is inside the left turning circle: a long way round
    assert stand['truth'] == pytest.approx(to_go + 0.5 + 0.25 + 0.5, abs=1e-3)
    assert stand['kbm'] == pytest.approx(stand['truth'], abs=0.05)
    assert go['truth'] != stand['truth'] and go['kbm'] != stand['kbm']
    assert '| 0.60 | -1.0 | ' in text
    assert result['command'].endswith('--out out') and str(tmp_path) not in result['command']


@pytest.mark.parametrize('tool', [ol, turning])
def test_two_files_of_one_model_name_are_refused_in_one_line(tool, tmp_path, capsys):
    """A copy of a model file under another path is refused in one line, exit 2.

    The tables' columns are the names stored in the files: a second file of one name would be
    a second column of the same model (found so: the shipped and a retrained piaug.pt).
    """
    shipped = ol.paths.models_dir() / 'kbm_lab.pt'
    (tmp_path / 'copy').mkdir()
    shutil.copy(shipped, tmp_path / 'copy' / 'kbm_lab.pt')
    data = ['--data', str(tmp_path)] if tool is turning else []
    code = tool.main([*data, '--models', str(shipped), str(tmp_path / 'copy' / 'kbm_lab.pt'),
                      '--out', str(tmp_path / 'out')])
    assert_one_error_line(code, capsys.readouterr().err,
                          'model names must differ, got kbm_lab, kbm_lab')
    assert not (tmp_path / 'out').exists()


def test_turning_on_a_folder_that_is_no_dataset_is_one_line(tmp_path, capsys):
    model = str(ol.paths.models_dir() / 'kbm_lab.pt')
    code = turning.main(['--data', str(tmp_path), '--models', model,
                         '--out', str(tmp_path / 'out')])
    assert_one_error_line(code, capsys.readouterr().err,
                          f'error: {tmp_path} is not a dataset (no dataset.json)')
    assert not (tmp_path / 'out').exists()
