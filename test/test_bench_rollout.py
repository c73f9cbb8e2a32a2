"""``piaug bench rollout`` and the shared bench helpers (no timed assertions)."""

import json

import torch

from piaug_nav.tools import cli
from piaug_nav.tools.bench import common
from piaug_nav.tools.bench.rollout import MODELS


def test_peak_memory_counts_a_known_cpu_allocation():
    def fn():
        a = torch.empty(2_000_000)  # 8 MB
        b = torch.empty(1_000_000)  # 4 MB, while a is alive
        del a
        c = torch.empty(500_000)
        return b.sum() + c.sum()
    peak = common.peak_memory(fn)
    assert 12_000_000 <= peak < 12_000_000 + 2 ** 20


def test_median_times_calls_warmup_plus_repeats_round_robin():
    calls = []
    timings = common.median_times({'a': lambda: calls.append('a'), 'b': lambda: calls.append('b')},
                                  repeats=3, warmup=2)
    assert calls == ['a', 'b'] * 5
    assert len(timings['a'].samples_s) == 3 and timings['a'].median_s in timings['a'].samples_s


def test_markdown_table_and_atomic_json(tmp_path):
    table = common.markdown_table(['m', 't'], [['KBM', '0.1']])
    assert table == '| m | t |\n|---|---|\n| KBM | 0.1 |'
    common.write_json(tmp_path / 'x.json', {'b': 1, 'a': [1.5]})
    assert json.loads((tmp_path / 'x.json').read_text()) == {'a': [1.5], 'b': 1}


def test_quick_bench_writes_json_with_all_rows(tmp_path, capsys):
    out = tmp_path / 'bench' / 'rollout.json'
    assert cli.main(['bench', 'rollout', '--quick', '--device', 'cpu', '--json', str(out)]) == 0
    data = json.loads(out.read_text())
    rows = {(r['model'], r['K']): r for r in data['rows']}
    assert set(rows) == {(m, k) for m in MODELS for k in (32, 64)}
    for row in data['rows']:
        assert row['device'] == 'cpu' and row['T'] == 10 and row['time_s'] > 0
        assert row['peak_mem_bytes'] >= 0 and len(row['time_samples_s']) >= 1
    # NN encodes K copies of the image: at least K * 3 * 128 * 128 float32 bytes
    assert rows[('NN', 64)]['peak_mem_bytes'] >= 64 * 3 * 128 * 128 * 4
    assert rows[('NN_OPT', 64)]['peak_mem_bytes'] < rows[('NN', 64)]['peak_mem_bytes'] / 4
    assert [t['name'] for t in data['targets']] == [
        'NN_OPT time / GEMM floor time', 'NN_OPT memory / NN memory', 'KBM time / NN_OPT time']
    assert all(t['K'] == 64 and isinstance(t['met'], bool) for t in data['targets'])
    assert data['environment']['threads'] >= 1
    printed = capsys.readouterr().out
    assert 'NN_OPT (cpu)' in printed and 'NN_OPT int8 (cpu)' in printed
    assert 'GEMM floor (cpu)' in printed and 'target' in printed


def test_bad_arguments_exit_2(capsys):
    assert cli.main(['bench', 'rollout', '--K', '0']) == 2
    assert 'error' in capsys.readouterr().err
    if not torch.cuda.is_available():
        assert cli.main(['bench', 'rollout', '--quick', '--device', 'cuda']) == 2
        assert 'no CUDA device' in capsys.readouterr().err
