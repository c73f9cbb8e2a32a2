"""tools/figure8_miss_replay.py on a hand-made run: the recorded statuses through MissWatch."""

import json

from helpers.scripts import load_tool
import numpy as np

from piaug_nav.core.records import VALUE_FIELDS

mr = load_tool('figure8_miss_replay')
STATUS = 'piaug_msgs/msg/MPPIStatus'


def _report(root, distances, index, status=None):
    """Write a figure8.json whose one run has /mppi/status rows of these distances, goals."""
    run = root / 'piaug_r1' / 'run1'
    run.mkdir(parents=True)
    n = len(distances)
    values = np.zeros((n, len(VALUE_FIELDS[STATUS])))
    fields = VALUE_FIELDS[STATUS]
    values[:, fields.index('status')] = 0 if status is None else status
    values[:, fields.index('waypoint_index')] = index
    values[:, fields.index('waypoint_distance')] = distances
    stamps = 0.1 * np.arange(n)
    np.savez(run / 'records.npz', __topics__=np.array(json.dumps({'/mppi/status': STATUS})),
             mppi_status__wall=stamps, mppi_status__clock=stamps, mppi_status__stamp=stamps,
             mppi_status__values=values)
    report = root / 'figure8.json'
    report.write_text(json.dumps({'runs': [{'model': 'piaug', 'goal_radius': 1.0, 'run': 1,
                                            'metrics': {'success': False},
                                            'dir': 'piaug_r1/run1'}]}))
    return report


def test_a_pass_outside_the_circle_is_found_where_the_controller_would_find_it(tmp_path):
    # closest 2.0 m at step 3, then 2.5, 3.2 (> 2 + 1: the miss, at 0.5 s), receding
    distances = [4.0, 3.0, 2.0, 2.5, 3.2, 4.0, 5.0]
    report = _report(tmp_path, distances, index=np.ones(7))
    out = mr.replay(report.parent / 'piaug_r1/run1/records.npz')
    assert out['fired'] == [(0.4, 1, 2.0)] and out['steps'] == 7
    assert out['max_rise'] == 0.5  # 2.5 - 2.0 before the miss
    rows = tmp_path / 'rows.json'
    assert mr.main([str(report), '--json', str(rows)]) == 0
    assert json.loads(rows.read_text())[0]['fired'] == [[0.4, 1, 2.0]]


def test_stale_steps_are_skipped_and_a_new_goal_starts_afresh(tmp_path):
    # the same pass, but the rising steps are STALE_INPUT (1): the watchdog never saw them;
    # then goal 2 (index 2) from 2.4 m away receding: never approached, no miss
    distances = [4.0, 3.0, 2.0, 2.5, 3.2, 2.4, 3.0, 4.0]
    status = [0, 0, 0, 1, 1, 0, 0, 0]
    index = [1, 1, 1, 1, 1, 2, 2, 2]
    report = _report(tmp_path, distances, np.array(index), np.array(status))
    out = mr.replay(report.parent / 'piaug_r1/run1/records.npz')
    assert out['fired'] == [] and out['steps'] == 6
