"""Start-up errors of every node are one line on stderr and exit code 2, never a traceback.

Cases: a missing and a malformed parameter file (every node), a parameter of the wrong type
(int, float, bool, string, array), a NaN or infinite float, an unknown critic, a model path
that is a directory or not a model, a waypoint file that is a directory. The processes run
concurrently (bounded time).
"""

import concurrent.futures
import os
import subprocess

import pytest
import ros_harness

NODES = ['mppi_node', 'costmap_node', 'map_node', 'sim_node', 'bag_replay_node',
         'monitor_node', 'waypoint_publisher']


def _cases(tmp_path):
    bad_yaml = tmp_path / 'bad.yaml'
    bad_yaml.write_text('a: [1, b\n  - ]: {\n')
    garbage = tmp_path / 'garbage.pt'
    garbage.write_bytes(b'\x00not a model\xff' * 10)
    cases = {}
    for node in NODES:
        cases[f'{node} malformed params'] = (node, ['--params-file', str(bad_yaml)],
                                             'parameter file')
    for node in NODES[:3]:
        cases[f'{node} missing params'] = (node, ['--params-file', str(tmp_path / 'no.yaml')],
                                           'parameter file')
    mppi = [('int', 'mppi.num_samples:=abc'), ('float', 'control_rate:=abc'),
            ('bool', 'require_costmap:=maybe'), ('string', 'model_path:=5'),
            ('array', 'mppi.noise_sigma:=abc')]
    for kind, arg in mppi:
        cases[f'mppi_node wrong {kind}'] = ('mppi_node', ['-p', arg], arg.split(':=')[0])
    # NaN passed every 'must be positive' check (NaN <= 0 is false) and reached rclpy's timer
    cases['mppi_node NaN rate'] = ('mppi_node', ['-p', 'control_rate:=.nan'], 'control_rate')
    cases['costmap_node infinite float'] = ('costmap_node', ['-p', 'grid.resolution:=.inf'],
                                            'grid.resolution')
    cases['mppi_node unknown critic'] = ('mppi_node', ['-p', 'costs.critics:=[nope]'],
                                         'unknown critic')
    cases['costmap_node wrong int'] = ('costmap_node', ['-p', 'limits.max_points:=abc'],
                                       'limits.max_points')
    cases['map_node wrong int'] = ('map_node', ['-p', 'local_maps.width:=abc'],
                                   'local_maps.width')
    cases['model path a directory'] = ('mppi_node', ['-p', f'model_path:={tmp_path}'],
                                       'is a directory')
    cases['model file not a model'] = ('mppi_node', ['-p', f'model_path:={garbage}'],
                                       'not a TorchScript')
    cases['waypoint file a directory'] = ('mppi_node', ['-p', 'model_path:=models/kbm_lab.pt',
                                                        '-p', f'waypoint_file:={tmp_path}'],
                                          'waypoint file')
    # values no check caught once (outside audit, 2026-12-24): now a check, or the catch-all
    cases['sim_node zero control rate'] = ('sim_node', ['-p', 'control_rate_hz:=0.0'],
                                           'control_rate_hz must be > 0')
    cases['sim_node negative seed'] = ('sim_node', ['-p', 'seed:=-1'], 'seed must be >= 0')
    cases['sim_node barrier without a type'] = ('sim_node', ['-p', 'barriers:=[local_costmap]'],
                                                'cannot start: ValueError')
    cases['map_node zero fine resolution'] = ('map_node',
                                              ['-p', 'local_maps.fine_resolution:=0.0'],
                                              'resolution')
    cases['mppi_node zero lookahead'] = ('mppi_node', ['-p', 'costs.waypoints.lookahead:=0'],
                                         'lookahead must be >= 1')
    cases['mppi_node negative footprint'] = ('mppi_node',
                                             ['-p', 'costs.costmap.footprint_radius:=-1.0'],
                                             'footprint_radius must be >= 0')
    cases['mppi_node a billion samples'] = ('mppi_node', ['-p', 'mppi.num_samples:=1000000000'],
                                            'num_samples must be at most')
    cases['map_node zero camera width'] = ('map_node', ['-p', 'camera.width:=0'],
                                           'camera width, height')
    cases['monitor_node zero flush period'] = ('monitor_node', ['-p', 'flush_period:=0.0'],
                                               'flush_period')
    cases['bag_replay_node stats folder impossible'] = (
        'bag_replay_node', ['-p', 'bag:=/nonexistent.bag', '-p', 'stats_file:=/proc/no/x.json'],
        'stats_file')
    cases['bag_replay_node infinite duration'] = ('bag_replay_node',
                                                  ['-p', 'bag:=x.bag', '-p', 'duration:=1e308'],
                                                  'at most 1e9 s')
    # what rcl takes without a word (outside audit, 2026-12-24): a typo, a group given a value,
    # a later file that changes a parameter's type (rcl keeps the earlier value)
    cases['mppi_node unknown name'] = ('mppi_node', ['-p', 'mppi.num_sample:=4'],
                                       'did you mean mppi.num_samples?')
    group = tmp_path / 'group.yaml'
    group.write_text('costmap_node:\n  ros__parameters:\n    grid: 5\n')
    cases['costmap_node group given a value'] = ('costmap_node', ['--params-file', str(group)],
                                                 'grid of costmap_node is a group')
    first, later = tmp_path / 'first.yaml', tmp_path / 'later.yaml'
    first.write_text('mppi_node:\n  ros__parameters:\n    odom_timeout: 0.5\n')
    later.write_text('mppi_node:\n  ros__parameters:\n    odom_timeout: soon\n')
    cases['mppi_node later file of another type'] = (
        'mppi_node', ['--params-file', str(first), '--params-file', str(later)],
        "gives 'soon' (string) after an earlier file's 0.5")
    cases['mppi_node topic name'] = ('mppi_node', ['-p', 'topics.cmd:=bad name!'],
                                     "'bad name!'")  # the name, not only rclpy's first line
    cases['waypoint_publisher bad remap'] = ('waypoint_publisher', ['-r', '__node:=bad name'],
                                             'remap rule')  # rcl's own line silenced
    cases['mppi_node relative model path missing'] = (  # the path typed, not the share dir's
        'mppi_node', ['-p', 'model_path:=nowhere/model.pt'],
        'model file nowhere/model.pt does not exist (looked in the working directory')
    return cases


@pytest.fixture(scope='module')
def results(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp('startup')
    cases = _cases(tmp_path)

    def run(name):
        node, args, words = cases[name]
        cmd = ros_harness.executable(node) + ['--ros-args'] + args
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, cwd=ros_harness.REPO,
                                  env=dict(os.environ), timeout=240)
            return name, (done.returncode, done.stdout, done.stderr, words)
        except subprocess.TimeoutExpired as exc:  # a node that started instead of failing
            return name, (None, str(exc.stdout), str(exc.stderr), words)

    with concurrent.futures.ThreadPoolExecutor(max_workers=4) as pool:
        return dict(pool.map(run, cases))


@pytest.mark.timeout(900)
def test_every_startup_error_is_one_line_and_exit_2(results):
    bad = {}
    for name, (code, stdout, stderr, words) in results.items():
        # one error line: no traceback, no rcl '[ERROR] ... Failed to parse' before it (the
        # node's INFO / WARN lines of what it did before the error may precede it)
        errors = [line for line in (stderr + stdout).splitlines()
                  if line.startswith(('[ERROR]', '[FATAL]'))]
        if code != 2 or 'Traceback' in stderr + stdout or len(errors) != 1 \
                or not errors[0].startswith('[FATAL]') or words not in errors[0]:
            bad[name] = (code, (stderr + stdout)[-600:])
    assert not bad, bad
    assert len(results) == len(NODES) + 3 + 13 + 4 + 5 + 2 + 3 + 2 + 1


def test_a_misspelt_name_is_refused_before_the_model_loads(results):
    """mppi_node checks the names given before it loads its model.

    The README audit found "model ... from ..." INFO lines and the load's seconds before the
    one FATAL line.
    """
    for name in ('mppi_node unknown name', 'mppi_node later file of another type'):
        code, stdout, stderr, words = results[name]
        lines = [line for line in (stderr + stdout).splitlines() if line.strip()]
        assert code == 2 and len(lines) == 1 and words in lines[0], (name, lines)
