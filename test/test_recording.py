"""--record: an MCAP ROS 2 bag of a short figure-8 run through the real graph, reopened."""

import pathlib

import numpy as np
import pytest
import yaml

from piaug_nav.core import recording
from piaug_nav.core.records import load_records
from piaug_nav.tools import recording_plot
from piaug_nav.tools.experiments import figure8 as f8

pytestmark = pytest.mark.ros  # runs a recorded figure-8 through the node graph

DEFS = recording.msg_definitions(pathlib.Path('piaug_msgs/msg'), 'piaug_msgs')


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    cfg = f8.Figure8Config(waypoints=2, goal_radius=4.0, time_limit=8.0, num_samples=128,
                           wall_limit=300.0, record=True)
    r = f8.run_once('models/kbm_lab.pt', cfg, tmp_path_factory.mktemp('f8rec'), 0,
                    'params/figure8.yaml', progress=print)
    return r, r.run_dir / recording.BAG_NAME


def messages(bag, topic):
    return [m for _, _, m in recording.read_messages(bag, [topic], DEFS)]


def test_the_bag_is_mcap_and_holds_every_topic(run):
    r, bag = run
    assert r.error == '', r.error
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap'
    assert not (bag.parent / '.recording.partial').exists()
    assert (bag / 'recording.mcap').is_file()
    counts = recording.read_counts(bag)
    assert set(counts) == set(recording.FIGURE8_TOPICS), set(recording.FIGURE8_TOPICS) ^ set(
        counts)
    empty = {t for t, n in counts.items() if n == 0}
    assert not empty - {'/odometry/filtered_odom'} or empty == set(), empty


def test_counts_match_the_monitor_and_the_controller_ticks(run):
    r, bag = run
    counts = recording.read_counts(bag)
    records = load_records(r.run_dir / 'records.npz')
    # two reliable subscribers of the same publishers, both up before the simulation started
    for topic in ('/mppi/status', '/cmd', '/local_costmap', '/local_maps'):
        assert abs(counts[topic] - len(records[topic])) <= 2, (topic, counts[topic],
                                                               len(records[topic]))
    assert counts['/mppi/status'] > 20
    # markers every control tick while watched (plan and rollouts on ticks with a plan),
    # a plan per tick with one, the height layers once per local map
    assert abs(counts['/mppi/markers'] - counts['/mppi/status']) <= 2
    with_plan = [a for a in messages(bag, '/mppi/markers')
                 if any(m.ns == 'plan' for m in a.markers)]
    assert abs(len(with_plan) - counts['/mppi/plan']) <= 2, (len(with_plan), counts)
    for layer in ('/local_maps/mean', '/local_maps/max', '/local_maps/rgb'):
        assert abs(counts[layer] - counts['/local_maps']) <= 2, (layer, counts)


def test_tf_holds_estimate_truth_and_static_mounts(run):
    _, bag = run
    pairs = {(t.header.frame_id, t.child_frame_id) for m in messages(bag, '/tf')
             for t in m.transforms}
    assert {('odom', 'vehicle'), ('odom', 'vehicle_truth')} <= pairs, pairs
    static = {(t.header.frame_id, t.child_frame_id) for m in messages(bag, '/tf_static')
              for t in m.transforms}
    assert static == {('vehicle', 'velodyne_1'),
                      ('vehicle', 'multisense/left_camera_optical_frame')}
    truth = messages(bag, '/sim_node/ground_truth')
    assert len(truth) > 50  # every simulator step


def test_markers_show_plan_rollouts_and_waypoints(run):
    _, bag = run
    arrays = messages(bag, '/mppi/markers')
    full = [a for a in arrays if any(m.ns == 'plan' for m in a.markers)]
    assert full
    last = full[-1]
    assert last.markers[0].action == 3  # DELETEALL first
    by_ns = {}
    for m in last.markers[1:]:
        by_ns.setdefault(m.ns, []).append(m)
    assert len(by_ns['plan']) == 1 and len(by_ns['rollouts']) == 20
    reds = [m.color.r for m in by_ns['rollouts']]
    assert reds[0] == 0.0 and reds[-1] == 1.0 and reds == sorted(reds)  # cheapest first
    assert len(by_ns['waypoints'][0].points) == 2 and len(by_ns['goal_circles']) == 2
    circle = np.array([(p.x, p.y) for p in by_ns['goal_circles'][0].points])
    wp = by_ns['waypoints'][0].points[0]
    np.testing.assert_allclose(np.hypot(circle[:, 0] - wp.x, circle[:, 1] - wp.y), 4.0,
                               atol=1e-6)


def test_diagnostics_from_every_node(run):
    _, bag = run
    names = {s.name for a in messages(bag, '/diagnostics') for s in a.status}
    assert {'sim_node', 'costmap_node', 'map_node', 'mppi_node', 'monitor_node',
            'recorder_node'} <= names, names


def test_the_project_plot_draws_the_recording(run, tmp_path):
    _, bag = run
    png = recording_plot.plot(bag, tmp_path / 'run.png')
    import matplotlib.image
    img = matplotlib.image.imread(png)
    assert img.shape[0] > 400 and img.shape[1] > 800
    assert recording_plot.main([str(tmp_path / 'nothing'), '--out', str(tmp_path / 'x.png')]) == 2


def test_writer_renames_only_when_closed(tmp_path):
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    Float32 = store.types['std_msgs/msg/Float32']
    w = recording.BagWriter(tmp_path / 'b', {'/x': 'std_msgs/msg/Float32'})
    for k in range(3):
        w.write('/x', 10 + k, store.serialize_cdr(Float32(data=float(k)), 'std_msgs/msg/Float32'))
    assert not (tmp_path / 'b').exists() and (tmp_path / '.b.partial' / 'b').is_dir()
    assert w.close() == tmp_path / 'b'
    assert (tmp_path / 'b' / 'b.mcap').is_file() and not (tmp_path / '.b.partial').exists()
    assert recording.read_counts(tmp_path / 'b') == {'/x': 3}
    got = [(t, m.data) for _, t, m in recording.read_messages(tmp_path / 'b', ['/x'])]
    assert got == [(10, 0.0), (11, 1.0), (12, 2.0)]
    assert list(recording.read_messages(tmp_path / 'b', ['/not/there'])) == []  # not all
    assert recording_plot.main([str(tmp_path / 'b'), '--out', str(tmp_path / 'x.png')]) == 2
    with pytest.raises(ValueError, match='no definition'):
        recording.BagWriter(tmp_path / 'c', {'/y': 'nope_msgs/msg/Nope'})


def test_parse_topics():
    assert recording.parse_topics(['/a:std_msgs/msg/Bool', '']) == {'/a': 'std_msgs/msg/Bool'}
    with pytest.raises(ValueError):
        recording.parse_topics(['/a:Bool'])


def test_the_foxglove_layout_is_whole_and_names_recorded_topics():
    import json
    import re
    layout = json.loads(pathlib.Path('config/foxglove_layout.json').read_text())

    def leaves(node):
        if isinstance(node, str):
            return [node]
        return leaves(node['first']) + leaves(node['second'])
    panels = leaves(layout['layout'])
    assert sorted(panels) == sorted(layout['configById'])
    assert {p.split('!')[0] for p in panels} >= {'3D', 'Plot', 'StateTransitions',
                                                 'DiagnosticSummary'}
    recorded = set(recording.FIGURE8_TOPICS) | set(recording.REPLAY_TOPICS)
    text = json.dumps(layout['configById'])
    tools = {'/clicked_point', '/initialpose', '/move_base_simple/goal'}  # 3D panel publish
    named = set(re.findall(r'"(/[a-z_/]+?)(?:\.[a-z_.]+)?"', text)) - tools
    assert named and named <= recorded, named - recorded
    assert layout['configById']['3D!piaug']['followTf'] == 'vehicle'


def test_record_flags_reach_the_runs():
    from piaug_nav.tools.cli import build_parser
    from piaug_nav.tools.commands import figure8 as f8_cmd
    args = build_parser().parse_args(['figure8', '--model', 'models/kbm_lab.pt', '--record'])
    cfg, _ = f8_cmd.config(args)
    assert cfg.record and f8_cmd.command_line(args, cfg, [4.0]).endswith('--record')
    assert not f8_cmd.config(build_parser().parse_args(['figure8']))[0].record
    args = build_parser().parse_args(['figure8', '--seed', '3'])
    cfg, _ = f8_cmd.config(args)
    assert cfg.seed == 3 and '--seed 3' in f8_cmd.command_line(args, cfg, [1.0])
    cfg, _ = f8_cmd.config(build_parser().parse_args(['figure8']))
    assert cfg.seed == 0 and '--seed' not in f8_cmd.command_line(args, cfg, [1.0])
    args = build_parser().parse_args(['replay', 'x.bag', '--record'])
    assert args.record is True
