"""Evaluation groups and tables on hand-made sequences: Table I boundaries, means, counts."""

import math

import numpy as np
import pytest
import torch

from piaug_nav.core.data.dataset import Windows
from piaug_nav.core.data.groups import window_groups, window_stats
from piaug_nav.core.evaluation import tables
from piaug_nav.core.evaluation.evaluate import HorizonResult, ModelErrors
from piaug_nav.core.evaluation.metrics import heading_change, turn_ratio
from piaug_nav.tools.experiments import turning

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


def _turning(yaw0, yaw_end):
    """(B, 16) starts and (B, 2, 16) rollouts with rotation columns for the given yaws."""
    def states(yaw):
        s = torch.zeros(len(yaw), 16)
        s[:, 3], s[:, 5] = torch.cos(torch.tensor(yaw)), torch.sin(torch.tensor(yaw))
        return s
    return states(yaw0), torch.stack([states(yaw0), states(yaw_end)], dim=1)


def test_heading_change_wraps_across_pi():
    start, rollout = _turning([3.0, 0.0, -3.0], [-3.0, 0.5, 3.0])
    change = heading_change(start, rollout)
    assert change.tolist() == pytest.approx([2 * math.pi - 6.0, 0.5, 6.0 - 2 * math.pi],
                                            abs=1e-6)


def test_turn_ratio_is_tighter_above_one_and_ignores_small_turns():
    truth = torch.tensor([0.5, -0.4, 0.05, 0.0])
    # turns 20 % more on both turning sequences, whatever it does on the straight ones
    tighter = torch.tensor([0.6, -0.48, 1.0, -1.0])
    assert turn_ratio(tighter, truth, min_turn=0.2) == pytest.approx(1.2)
    # a turn the wrong way counts against the ratio: (0.5 - 0.4) / 0.9
    assert turn_ratio(torch.tensor([0.5, 0.4, 0.0, 0.0]), truth, 0.2) == pytest.approx(0.1 / 0.9)
    assert math.isnan(turn_ratio(tighter, truth, min_turn=1.0))


def test_turning_table_splits_by_the_table_i_v_levels():
    values = {'V': np.array([0, 0, 1, 1, 2, 3], np.int8),  # 3: beyond, in no domain
              'truth': np.array([0.4, -0.4, 0.5, 0.5, 0.3, 1.0]),
              'm': np.array([0.8, -0.4, 0.5, 0.25, 0.3, 9.0])}
    rows = turning.table(values, ['m'], min_turn=0.2)
    assert rows['V_low'] == pytest.approx({'n': 2, 'true_change': 0.4, 'm': 1.5})
    assert rows['V_med'] == pytest.approx({'n': 2, 'true_change': 0.5, 'm': 0.75})
    assert rows['V_high'] == pytest.approx({'n': 1, 'true_change': 0.3, 'm': 1.0})
