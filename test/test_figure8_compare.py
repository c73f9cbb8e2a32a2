"""tools/figure8_compare.py on hand-made reports: identical runs, a changed tick, a missing run."""

import json
import pathlib

from helpers.scripts import load_tool
import numpy as np

fc = load_tool('figure8_compare')


def _run(root: pathlib.Path, name: str, x_shift_at=None, cmd_shift=0.0, wall=1.0) -> None:
    d = root / name
    d.mkdir(parents=True)
    t = np.arange(0.0, 2.0, 0.01)
    x = 5.0 * t
    if x_shift_at is not None:
        x[t >= x_shift_at] += 1e-9  # one ulp-sized change is a difference
    np.savez(d / 'truth.npz', info=np.array(json.dumps({'wall_seconds': wall})), t=t, x=x,
             y=np.zeros_like(t))
    stamps = np.arange(0.0, 2.0, 0.1)
    values = np.stack([np.full(len(stamps), 0.5 + cmd_shift), np.zeros(len(stamps))], 1)
    np.savez(d / 'records.npz', __topics__=np.array(json.dumps(
        {'/cmd': 'geometry_msgs/msg/TwistStamped'})), cmd__wall=stamps + wall,
        cmd__clock=stamps, cmd__stamp=stamps, cmd__values=values)


def test_identical_runs_repeat_and_the_wall_clock_does_not_count(tmp_path, capsys):
    for report, wall in (('a', 1.0), ('b', 7.0)):
        _run(tmp_path / report, 'kbm_r1/run1', wall=wall)
    out = tmp_path / 'repeat.json'
    assert fc.main([str(tmp_path / 'a'), str(tmp_path / 'b'), '--json', str(out)]) == 0
    assert '1 of 1 runs repeat exactly' in capsys.readouterr().out
    result = json.loads(out.read_text())
    assert result['identical'] == 1 and result['runs']['kbm_r1/run1']['cmd_common'] == 20
    assert not pathlib.Path(result['a']).is_absolute()


def test_a_changed_tick_or_command_or_a_missing_run_is_reported(tmp_path, capsys):
    _run(tmp_path / 'a', 'piaug_r1/run1')
    _run(tmp_path / 'b', 'piaug_r1/run1', x_shift_at=1.5)
    _run(tmp_path / 'a', 'piaug_r1/run2')
    _run(tmp_path / 'b', 'piaug_r1/run2', cmd_shift=1e-7)
    _run(tmp_path / 'a', 'piaug_r4/run1')
    runs = fc.compare(tmp_path / 'a', tmp_path / 'b')
    assert runs['piaug_r1/run1']['truth_differs'] == ['x']
    assert runs['piaug_r1/run1']['first_difference_s'] == 1.5
    assert runs['piaug_r1/run1']['cmd_identical'] and not runs['piaug_r1/run1']['identical']
    assert runs['piaug_r1/run2']['truth_differs'] == [] and not runs['piaug_r1/run2']['identical']
    assert runs['piaug_r4/run1'] == {'identical': False, 'missing': True}
    assert fc.main([str(tmp_path / 'a'), str(tmp_path / 'b')]) == 1
    assert '0 of 3 runs repeat exactly' in capsys.readouterr().out
    assert fc.main([str(tmp_path / 'b' / 'piaug_r1'), str(tmp_path / 'a')]) == 2
