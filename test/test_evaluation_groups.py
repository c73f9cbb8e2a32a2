"""Evaluation groups and tables on hand-made sequences: Table I boundaries, means, counts."""

import math

import numpy as np

from piaug_nav.core.data.dataset import Windows
from piaug_nav.core.data.groups import window_groups, window_stats
from piaug_nav.core.evaluation import tables
from piaug_nav.core.evaluation.evaluate import HorizonResult, ModelErrors

DT, T = 0.1, 20


def _sequence(speed, pitch, yaw_rate):
    """(T + 1, 16) states with constant body speed, pitch (nose up > 0) and yaw rate."""
    s = np.zeros((T + 1, 16))
    yaw = yaw_rate * DT * np.arange(T + 1)
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), math.cos(-pitch), math.sin(-pitch)
    s[:, 3], s[:, 4], s[:, 5], s[:, 6], s[:, 7] = cy * cp, -sy, sy * cp, cy, -sp
    s[:, 9] = speed
    return s


# (speed, pitch, yaw rate) and the (V, Theta, Psi) group Table I gives them
CASES = [
    ((0.0, 0.0, 0.0), (0, 0, 0)), ((3.0, 0.05, 0.05), (0, 0, 0)),
    ((3.001, 0.0501, 0.0501), (1, 1, 1)), ((5.0, 0.12, 0.12), (1, 1, 1)),
    ((5.001, 0.1201, 0.1201), (2, 2, 2)), ((7.0, 0.3, 0.5), (2, 2, 2)),
    ((-6.0, -0.06, -0.2), (2, 1, 2)), ((7.001, 0.0, 0.0), (3, 0, 0)),
]


def _result():
    windows = np.stack([_sequence(*c) for c, _ in CASES])
    stats = window_stats(windows, DT)
    stats = {k: np.round(v, 9) for k, v in stats.items()}  # float noise at the boundaries
    w = Windows(np.zeros(len(CASES), int), np.arange(len(CASES)), T, stats,
                window_groups(stats))
    index = np.arange(len(CASES), dtype=float)
    a = ModelErrors('kbm', 'kbm', {'position': index, 'yaw': index / 10, 'speed': index,
                                   'final_position': 2 * index}, 0.0)
    b = ModelErrors('net', 'piaug', {'position': 10 - index, 'yaw': index / 20,
                                     'speed': index, 'final_position': index}, 0.0)
    return HorizonResult(T, w, [a, b])


def test_sequences_fall_into_their_table_i_groups_at_the_boundaries():
    g = _result().windows.groups
    got = list(zip(g['V'].tolist(), g['Theta'].tolist(), g['Psi'].tolist()))
    assert got == [expected for _, expected in CASES]


def test_velocity_domains_average_the_right_sequences():
    rows = tables.domains(_result())
    assert [r['domain'] for r in rows] == ['V_low', 'V_med', 'V_high']
    assert [r['n'] for r in rows] == [2, 2, 3]  # 7.001 m/s is beyond V_high
    assert rows[0]['kbm']['position'] == 0.5 and rows[1]['kbm']['position'] == 2.5
    assert rows[2]['kbm']['position'] == 5.0 and rows[2]['net']['position'] == 5.0
    assert rows[1]['net']['yaw'] == (2 + 3) / 2 / 20
    assert tables.beyond(_result()) == 1


def test_subgroups_are_the_27_combinations_with_counts_and_empty_cells():
    rows = tables.subgroups(_result())
    assert len(rows) == 27 and sum(r['n'] for r in rows) == 7
    by_key = {(r['V'], r['Theta'], r['Psi']): r for r in rows}
    assert by_key[('low', 'low', 'low')]['n'] == 2
    assert by_key[('high', 'med', 'high')]['n'] == 1
    assert by_key[('high', 'med', 'high')]['kbm']['position'] == 6.0
    assert math.isnan(by_key[('low', 'high', 'low')]['kbm']['position'])
    won, filled = tables.wins(rows, 'net', 'kbm', 'position')
    assert filled == 4 and won == 1  # net = 10 - i beats kbm = i only where the mean i > 5


def test_tables_render_markdown_and_csv():
    result = _result()
    rows = tables.domains(result)
    text = tables.domain_markdown(rows, ['kbm', 'net'])
    assert '| V_low | 2 | **0.500** | 9.500 |' in text
    csv = tables.to_csv(tables.subgroups(result), ['V', 'Theta', 'Psi'], ['kbm', 'net'])
    assert csv.splitlines()[0].startswith('V,Theta,Psi,n,kbm_position,kbm_yaw')
    assert len(csv.splitlines()) == 28
    sub = tables.subgroup_markdown(tables.subgroups(result), 'kbm', 'net')
    assert len(sub.splitlines()) == 2 + 4  # header, separator, the 4 non-empty groups
    assert '| low | low | low | 2 | 0.500 | 9.500 |' in sub and '+1800 %' in sub
    assert tables.fmt(float('nan'), 'position') == '-'
