"""`piaug bench mapping`: runs on simulator sweeps, prints the table, writes atomic JSON."""

import argparse
import json

from piaug_nav.tools.bench import mapping


def test_bench_mapping_writes_table_and_json(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    mapping.add_arguments(parser)
    out = tmp_path / 'bench.json'
    args = parser.parse_args(['--scans', '3', '--warmup', '1', '--json', str(out)])
    assert mapping.run(args) == 0
    table = capsys.readouterr().out
    for stage in mapping.STAGES:
        assert f'| {stage} |' in table
    result = json.loads(out.read_text())
    assert result['sweeps'] == 3 and result['points_per_sweep'] > 20000
    assert set(result['median_ms']) == set(mapping.STAGES)
    assert all(v > 0 for v in result['median_ms'].values())
    path = result['median_ms']
    assert path['costmap_path'] >= path['registration']
    assert set(result['targets']) == {'costmap_path_over_kiss_icp', 'local_maps_ms'}
    assert result['pose_source'] == 'ins'  # params/costmap_node.yaml
    assert not list(tmp_path.glob('.bench.json.*'))  # no temporary file left


def test_bench_mapping_rejects_bad_counts(capsys):
    from piaug_nav.tools import cli
    assert cli.main(['bench', 'mapping', '--scans', '0']) == 2
    assert '--scans: must be an integer from 1' in capsys.readouterr().err
    parser = argparse.ArgumentParser()  # a Namespace made in code is checked by run itself
    mapping.add_arguments(parser)
    args = parser.parse_args([])
    args.scans = 0
    assert mapping.run(args) == 2
    assert '--scans must be >= 1' in capsys.readouterr().err


def test_bench_mapping_with_the_kiss_ins_prior(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    mapping.add_arguments(parser)
    out = tmp_path / 'bench.json'
    args = parser.parse_args(['--scans', '2', '--warmup', '1', '--json', str(out),
                              '--pose-source', 'kiss_ins_prior'])
    assert mapping.run(args) == 0
    assert 'pose_source kiss_ins_prior' in capsys.readouterr().out
    result = json.loads(out.read_text())
    assert result['pose_source'] == 'kiss_ins_prior' and result['sweeps'] == 2
