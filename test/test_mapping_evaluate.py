"""The accuracy report: one table per (world, pose source), targets judged per run."""

from piaug_nav.tools.harness import mapping_evaluate as ev


def _run(seed, source, world='default', **values):
    run = {key: 1.0 for key, _, _ in ev.TARGETS}
    run.update(dict.fromkeys(('distance_m', 'sweeps', 'skipped', 'fallbacks', 'ins_rejected',
                              'points_per_sweep', 'final_error_m', 'obstacle_cells',
                              'obstacle_cells_observed', 'free_cells_observed',
                              'local_map_cells'), 0))
    run.update(seed=seed, pose_source=source, world=world, **values)
    return run


def test_report_groups_runs_and_judges_each_target():
    runs = [_run(0, 'ins', drift_final_pct=0.5, obstacle_recall_observed_pct=95.0),
            _run(1, 'ins', drift_final_pct=1.0, obstacle_recall_observed_pct=94.99),
            _run(0, 'kiss', world='features', free_lethal_pct=2.0, ground_rms_m=0.1)]
    text = ev.report(runs, 'python -m piaug_nav.tools.harness.mapping_evaluate --seed 0 1')
    assert '`python -m piaug_nav.tools.harness.mapping_evaluate --seed 0 1`' in text
    ins, kiss = text.split('## world default, pose_source ins')[1].split('## world features')
    assert '| seed 0 | seed 1 |' in ins and 'obstacles from 10.0 m), pose_source kiss' in kiss
    assert '| drift_final_pct | < 1.0 | 0.5 met | 1.0 MISSED |' in ins
    assert '| obstacle_recall_observed_pct | >= 95.0 | 95.0 met | 94.99 MISSED |' in ins
    assert '| free_lethal_pct | <= 2.0 | 2.0 met |' in kiss
    assert '| ground_rms_m | < 0.1 | 0.1 MISSED |' in kiss
    assert '| ins_rejected | | 0 | 0 |' in ins
