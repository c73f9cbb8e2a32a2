"""Outputs that cannot be written, or must not be, are refused in one line before any work.

The outside CLI audit of 2026-12-24 (/tmp/cli_audit/report.md: D4-D6, D8, D10-D12, D14-D16,
D18, D28, M3, M7, M9): a directory where a bag goes, an unrelated directory a ROS 2 bag would
replace, an --out in /proc or under a file, --out equal to the input KBM file, a params file
that does not exist, a study re-run with other settings, an evaluation interrupted while it
writes its report. Each case: exit code 2, one line, no traceback, nothing lost, nothing left
half-written.
"""

import json
import shutil

from helpers import tiny_bag
from helpers.checks import assert_one_error_line
import pytest

from piaug_nav.core.sim.config import SimConfig, WorldConfig
from piaug_nav.core.sim.metadata import params_yaml
from piaug_nav.tools import cli

PROC = '/proc/piaug_no_such_dir'  # mkdir there fails, also for root


def main(capsys, *argv):
    """Run the CLI in this process; return (exit code, stderr)."""
    code = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert 'Traceback' not in err
    return code, err


@pytest.fixture
def sim_params(tmp_path):
    path = tmp_path / 'sim.yaml'
    path.write_text(params_yaml(SimConfig(world=WorldConfig(size=60.0, clear_radius=8.0))))
    return path


@pytest.fixture(scope='module')
def tiny(tmp_path_factory):
    """Return a tiny dataset, its extract params, two KBM model files and a train config."""
    root = tmp_path_factory.mktemp('hostile')
    data = tiny_bag.tiny_dataset(root)
    for name in ('kbm', 'lab'):  # two KBM model files (a model is named after its file)
        assert cli.main(['export', 'kbm', '--out', str(root / f'{name}.pt'), '--no-card']) == 0
    config = tiny_bag.train_params(root / 'train.yaml', epochs=1)
    with open(config, 'a') as f:  # the fit of the same file (node fit_kbm), for the study
        f.write('fit_kbm:\n  ros__parameters:\n    horizon: 5\n    stride: 2\n'
                '    iterations: 3\n    init_params: ""\n')
    held_out = shutil.copytree(data, root / 'held_out')  # --val-data: other worlds, here
    return {'root': root, 'data': data, 'held_out': held_out, 'kbm': root / 'kbm.pt',
            'lab': root / 'lab.pt', 'config': config,
            'bag': root / 'a.bag', 'extract': root / 'extract.yaml'}


def _simulate(capsys, out, params, *extra):
    return main(capsys, 'simulate', '--out', out, '--duration', '0.2', '--profile', 'low',
                '--params', params, '--quiet', *extra)


# D4: a directory where the ROS 1 bag goes failed after the drive and left the truth file
def test_simulate_refuses_a_directory_where_its_bag_goes(tmp_path, sim_params, capsys):
    out = tmp_path / 'out'
    (out / 'low_seed0.bag').mkdir(parents=True)
    code, err = _simulate(capsys, out, sim_params)
    assert_one_error_line(code, err, 'low_seed0.bag exists and is not a file')
    assert sorted(p.name for p in out.iterdir()) == ['low_seed0.bag']  # no truth, no partial


# D5: --format ros2 deleted an unrelated directory of the bag's name (data loss)
def test_simulate_ros2_keeps_a_directory_that_is_not_its_bag(tmp_path, sim_params, capsys):
    out = tmp_path / 'out'
    (out / 'low_seed0').mkdir(parents=True)
    (out / 'low_seed0' / 'important.txt').write_text('keep me')
    code, err = _simulate(capsys, out, sim_params, '--format', 'ros2')
    assert_one_error_line(code, err, 'is not a ROS 2 bag directory')
    assert (out / 'low_seed0' / 'important.txt').read_text() == 'keep me'
    assert sorted(p.name for p in out.iterdir()) == ['low_seed0']
    other = tmp_path / 'other'  # a previous bag of the tool is replaced, as before
    assert _simulate(capsys, other, sim_params, '--format', 'ros2')[0] == 0
    assert _simulate(capsys, other, sim_params, '--format', 'ros2')[0] == 0
    assert sorted(p.name for p in (other / 'low_seed0').iterdir()) == [
        'low_seed0.db3', 'metadata.yaml']


# D6: an --out that cannot be created was a traceback (then: the bare OSError)
@pytest.mark.parametrize('where', ['proc', 'under_a_file'])
def test_extract_out_that_cannot_be_created(tiny, tmp_path, capsys, where):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    out = PROC if where == 'proc' else blocker / 'ds'
    code, err = main(capsys, 'extract', tiny['bag'], '--out', out, '--params', tiny['extract'],
                     '--quiet')
    assert_one_error_line(code, err, f'cannot create the dataset --out {out}')
    assert blocker.read_text() == 'x'


# M3: every bag failing left an empty <out>/bags/, and the line said the bag's path twice
def test_extract_with_no_good_bag_leaves_no_folder(tiny, tmp_path, capsys):
    bag = tmp_path / 'nothing.bag'
    code, err = main(capsys, 'extract', bag, '--out', tmp_path / 'new' / 'ds', '--params',
                     tiny['extract'], '--quiet')
    line = assert_one_error_line(code, err, 'does not exist')
    assert line.count('nothing.bag') == 1, line
    assert not (tmp_path / 'new').exists()


# D8 (argparse side), D11, D16, M5, M9: numbers no command can use are one usage line
@pytest.mark.parametrize('argv, flag', [
    (['fit-kbm', '--data', 'd', '--minutes', 'nan'], '--minutes'),
    (['fit-kbm', '--data', 'd', '--minutes', 'inf'], '--minutes'),
    (['train', '--method', 'vanilla', '--data', 'd', '--minutes', 'nan'], '--minutes'),
    (['train', '--method', 'vanilla', '--data', 'd', '--minutes', 'inf'], '--minutes'),
    (['train', '--method', 'vanilla', '--data', 'd', '--seed', '-1'], '--seed'),
    (['train', '--method', 'vanilla', '--data', 'd', '--seed', str(2 ** 64)], '--seed'),
    (['train', '--method', 'vanilla', '--data', 'd', '--epochs', '99999999999999999999'],
     '--epochs'),
    (['train', '--method', 'vanilla', '--data', 'd', '--nproc', '0'], '--nproc'),
    (['train', '--method', 'vanilla', '--data', 'd', '--patience', '-1'], '--patience'),
    (['train', '--method', 'piaug', '--data', 'd', '--lambda-pi', '-1'], '--lambda-pi'),
    (['train', '--method', 'pinn', '--data', 'd', '--lambda-pi', 'nan'], '--lambda-pi'),
    (['evaluate', '--data', 'd', '--models', 'm.pt', '--out', 'o', '--horizon',
      '99999999999999999999'], '--horizon'),
    (['evaluate', '--data', 'd', '--models', 'm.pt', '--out', 'o', '--stride', '-1'],
     '--stride'),
    (['simulate', '--out', 'o', '--profile', 'low', '--duration', 'inf'], '--duration'),
    (['simulate', '--out', 'o', '--profile', 'low', '--duration', '1', '--seed',
      str(2 ** 63)], '--seed'),
    (['study', 'scaling', '--data', 'd', '--val-data', 'd', '--eval-data', 'd', '--out', 'o',
      '--minutes', 'nan'], '--minutes'),
    (['study', 'scaling', '--data', 'd', '--val-data', 'd', '--eval-data', 'd', '--out', 'o',
      '--minutes', '1', '--nproc', '0'], '--nproc'),
    (['study', 'scaling', '--data', 'd', '--val-data', 'd', '--eval-data', 'd', '--out', 'o',
      '--minutes', '1', '--epochs', '99999999999999999999'], '--epochs'),
    (['study', 'scaling', '--data', 'd', '--val-data', 'd', '--eval-data', 'd', '--out', 'o',
      '--minutes', '1', '--horizon', '0'], '--horizon'),
])
def test_unusable_numbers_are_a_usage_error(argv, flag, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, err = main(capsys, *argv)
    assert_one_error_line(code, err, f'argument {flag}: ')
    assert list(tmp_path.iterdir()) == []


# D10: an unwritable --out or --checkpoint failed after the training (the work was lost)
def test_train_checks_its_outputs_before_training(tiny, tmp_path, capsys):
    base = ['train', '--method', 'vanilla', '--data', tiny['data'], '--config',
            tiny['config'], '--quiet']
    code, err = main(capsys, *base, '--out', f'{PROC}/x.pt', '--checkpoint',
                     tmp_path / 'ck' / 'x.pt')
    assert_one_error_line(code, err, f'--out {PROC}/x.pt: cannot write into')
    assert not (tmp_path / 'ck').exists()  # nothing trained
    code, err = main(capsys, *base, '--out', tmp_path / 'x.pt', '--checkpoint',
                     f'{PROC}/ck.pt')
    assert_one_error_line(code, err, f'--checkpoint {PROC}/ck.pt: cannot write into')
    assert list(tmp_path.iterdir()) == []


# D12: --out equal to --kbm-model overwrote the input KBM file with the network
def test_train_refuses_to_overwrite_its_kbm_model(tiny, tmp_path, capsys):
    kbm = tmp_path / 'kbm.pt'
    kbm.write_bytes(tiny['kbm'].read_bytes())
    same = tmp_path / 'sub' / '..' / 'kbm.pt'  # another spelling of the same file
    for flag in ('--out', '--checkpoint'):
        paths = {'--out': tmp_path / 'net.pt', '--checkpoint': tmp_path / 'ck' / 'c.pt',
                 flag: same}
        code, err = main(capsys, 'train', '--method', 'pinn', '--data', tiny['data'],
                         '--config', tiny['config'], '--quiet', '--kbm-model', kbm,
                         '--out', paths['--out'], '--checkpoint', paths['--checkpoint'])
        assert_one_error_line(code, err, f'{flag} {same} is the same file as --kbm-model')
        assert kbm.read_bytes() == tiny['kbm'].read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ['kbm.pt']


# D14: a --params file that does not exist was silently replaced by the built-in settings
def test_evaluate_refuses_a_params_file_that_does_not_exist(tiny, tmp_path, capsys):
    code, err = main(capsys, 'evaluate', '--data', tiny['data'], '--models', tiny['kbm'],
                     '--out', tmp_path / 'r', '--params', tmp_path / 'none.yaml', '--quiet')
    assert_one_error_line(code, err, f'--params {tmp_path / "none.yaml"} does not exist')
    assert not (tmp_path / 'r').exists()


# D16: a horizon longer than every bag was a traceback (numpy: nothing to concatenate)
def test_evaluate_refuses_a_horizon_beyond_every_bag(tiny, tmp_path, capsys):
    code, err = main(capsys, 'evaluate', '--data', tiny['data'], '--models', tiny['kbm'],
                     '--out', tmp_path / 'r', '--horizon', '5', '1000', '--quiet')
    assert_one_error_line(code, err, 'has no sequence of 1000 steps')
    assert not (tmp_path / 'r').exists()


# D15: evaluate, coverage, study: an --out / --work in /proc failed after all the work
@pytest.mark.parametrize('command', ['evaluate', 'coverage', 'study-out', 'study-work'])
def test_report_folders_are_checked_before_the_work(tiny, tmp_path, capsys, command):
    data = tiny['data']
    study = ['study', 'scaling', '--data', data, '--val-data', tiny['held_out'], '--eval-data',
             data, '--config', tiny['config'], '--minutes', '0.04', '--horizon', '5']
    argv, flag = {
        'evaluate': (['evaluate', '--data', data, '--models', tiny['kbm'], '--horizon', '5',
                      '--quiet', '--out', PROC], '--out'),
        'coverage': (['coverage', '--train', data, '--eval', data, '--out', PROC], '--out'),
        'study-out': (study + ['--work', tmp_path / 'w', '--out', PROC], '--out'),
        'study-work': (study + ['--out', tmp_path / 'o', '--work', PROC], '--work'),
    }[command]
    code, err = main(capsys, *argv)
    assert_one_error_line(code, err, f'cannot create {flag} {PROC}')
    assert list(tmp_path.iterdir()) == []  # no work done, no folder left


def _study(tiny, tmp_path, *extra):
    data = tiny['data']
    return ['study', 'scaling', '--data', data, '--val-data', tiny['held_out'], '--eval-data',
            data, '--config', tiny['config'], '--minutes', '0.04', '--patience', '0',
            '--out', tmp_path / 'out', '--work', tmp_path / 'work', *extra]


# M9: --nproc was checked only after fit-kbm had run
def test_study_checks_every_argument_before_the_first_fit(tiny, tmp_path, capsys):
    code, err = main(capsys, *_study(tiny, tmp_path, '--nproc', '3'))  # batch_size 4
    assert_one_error_line(code, err, '--nproc 3 must divide batch_size 4')
    assert list(tmp_path.iterdir()) == []


# D18: a re-run with other epochs or horizon reused the old results under the new labels
def test_study_rerun_with_other_settings_is_refused_or_evaluated_again(
        tiny, tmp_path, capsys):
    point = tmp_path / 'work' / 'min0.04'
    assert main(capsys, *_study(tiny, tmp_path, '--epochs', '1', '--horizon', '5'))[0] == 0
    models = {p.name: p.read_bytes() for p in point.glob('*.pt')}
    assert sorted(models) == ['kbm.pt', 'piaug.pt', 'pinn.pt', 'vanilla.pt']
    code, err = main(capsys, *_study(tiny, tmp_path, '--epochs', '2', '--horizon', '5'))
    assert_one_error_line(code, err, '--epochs 1 there, 2 now')
    assert {p.name: p.read_bytes() for p in point.glob('*.pt')} == models
    assert main(capsys, *_study(tiny, tmp_path, '--epochs', '1', '--horizon', '10'))[0] == 0
    assert {p.name: p.read_bytes() for p in point.glob('*.pt')} == models  # kept
    report = json.loads((tmp_path / 'out' / 'scaling.json').read_text())
    assert report['points'][0]['settings']['evaluate']['--horizon'] == 10
    result = json.loads((point / 'result.json').read_text())
    assert result['settings']['evaluate']['--horizon'] == 10
    short = result['n']['V_low']  # fewer sequences of 10 steps than of 5
    assert main(capsys, *_study(tiny, tmp_path, '--epochs', '1', '--horizon', '5'))[0] == 0
    assert json.loads((point / 'result.json').read_text())['n']['V_low'] > short


# D28: an interrupted evaluate left new tables beside the old report.md and results.json
def test_an_interrupted_evaluate_leaves_the_old_report_whole(tiny, tmp_path, capsys,
                                                             monkeypatch):
    from piaug_nav.core.evaluation import figures
    other = tiny['lab']
    out = tmp_path / 'report'
    base = ['evaluate', '--data', tiny['data'], '--out', out, '--stride', '1', '--quiet']
    assert main(capsys, *base, '--models', tiny['kbm'], '--horizon', '5', '10')[0] == 0
    old = {p.name: p.read_bytes() for p in out.iterdir()}
    bars = figures.domain_bars

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(figures, 'domain_bars', interrupted)
    assert main(capsys, *base, '--models', tiny['kbm'], other, '--horizon', '5')[0] == 130
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old  # nothing new, no partial
    monkeypatch.setattr(figures, 'domain_bars', bars)
    assert main(capsys, *base, '--models', tiny['kbm'], other, '--horizon', '5')[0] == 0
    assert sorted(p.name for p in out.iterdir()) == [
        'domains_T5.csv', 'fig4_domains_T5.png', 'report.md', 'results.json',
        'subgroups_T5.csv']  # the T = 10 files of the old report are gone with it
    assert 'lab' in (out / 'domains_T5.csv').read_text() and 'lab' in (
        out / 'report.md').read_text()


# M7, D15: replay made --out before reading the bag, said "'utf-8' codec can't decode" for a
# file of other bytes, and an --out in /proc or that is a file was a traceback
def test_replay_checks_the_bag_and_out_before_making_anything(tmp_path, sim_params, capsys):
    junk, empty = tmp_path / 'junk.bag', tmp_path / 'emptydir'
    junk.write_bytes(bytes(range(227, 256)) * 40)  # a header that does not decode as UTF-8
    empty.mkdir()
    for bag, needle in ((tmp_path / 'none.bag', 'does not exist'),
                        (junk, 'not a ROS 1 bag or ROS 2 bag directory'),
                        (empty, 'is neither a ROS 1 .bag file nor a ROS 2 bag directory')):
        code, err = main(capsys, 'replay', bag, '--model', 'models/kbm_lab.pt', '--out',
                         tmp_path / 'out', '--quiet')
        assert_one_error_line(code, err, needle)
        assert 'codec' not in err and 'Expected metadata' not in err
        assert not (tmp_path / 'out').exists()
    assert _simulate(capsys, tmp_path / 'sim', sim_params)[0] == 0
    afile = tmp_path / 'afile'
    afile.write_text('x')
    for out, needle in ((PROC, f'cannot create --out {PROC}'),
                        (afile, f'--out {afile} exists and is not a directory')):
        code, err = main(capsys, 'replay', tmp_path / 'sim' / 'low_seed0.bag', '--model',
                         'models/kbm_lab.pt', '--out', out, '--quiet')
        assert_one_error_line(code, err, needle)
    assert afile.read_text() == 'x'


def test_an_out_folder_whose_dataset_json_is_a_list_is_not_a_dataset(tmp_path):
    from piaug_nav.core.data import extract
    from piaug_nav.core.errors import UserError
    (tmp_path / 'dataset.json').write_text('[1, 2]')  # valid JSON, not an index
    with pytest.raises(UserError, match='holds something else than a piaug dataset'):
        extract._load_index(tmp_path)
