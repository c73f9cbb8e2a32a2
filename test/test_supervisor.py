"""The process supervisor: environment of children, logs, deaths, clean stops, commands."""

import os
import signal
import sys

import pytest

from piaug_nav.core import paths
from piaug_nav.tools.supervisor import (child_environment, GraphFile, node_command, ProcessDied,
                                        Supervisor)

PY = sys.executable


def test_children_get_the_loopback_dds_environment_unless_the_user_set_one():
    env = child_environment(domain_id=42, base={'PATH': '/bin'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(paths.fastdds_profile())
    assert paths.fastdds_profile().is_file()
    assert env['ROS_DOMAIN_ID'] == '42' and env['OMP_NUM_THREADS'] == '1'
    own = child_environment(base={'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
                                  'FASTRTPS_DEFAULT_PROFILES_FILE': '/x.xml',
                                  'ROS_DOMAIN_ID': '7', 'OMP_NUM_THREADS': '4'})
    assert own['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert own['FASTRTPS_DEFAULT_PROFILES_FILE'] == '/x.xml'
    assert own['ROS_DOMAIN_ID'] == '7' and own['OMP_NUM_THREADS'] == '4'


def test_a_free_domain_id_is_claimed_when_none_is_set():
    env = child_environment(base={})
    assert 1 <= int(env['ROS_DOMAIN_ID']) <= 100


def test_start_logs_and_environment(tmp_path):
    with Supervisor(tmp_path, domain_id=13) as sup:
        sup.start('env', [PY, '-c', 'import os; print("DOMAIN", os.environ["ROS_DOMAIN_ID"], '
                          'os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"])'])
        assert sup.wait_exit('env', timeout=30) == 0
    log = (tmp_path / 'env.log').read_text()
    assert 'DOMAIN 13 LOCALHOST' in log and log.startswith('# ')


def test_a_death_is_detected_and_reported_with_the_output(tmp_path):
    with Supervisor(tmp_path, domain_id=13) as sup:
        sup.start('sleeper', [PY, '-c', 'import time; time.sleep(60)'])
        sup.start('crasher', [PY, '-c', 'print("bad things"); raise SystemExit(3)'])
        with pytest.raises(ProcessDied) as info:
            sup.wait_until(lambda: False, timeout=30)
        assert info.value.name == 'crasher' and info.value.returncode == 3
        assert 'bad things' in info.value.tail
        assert sup.alive('sleeper'), 'one death must not take the others down'


def test_stop_escalates_from_sigint_to_sigkill(tmp_path):
    stubborn = ('import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); '
                'signal.signal(signal.SIGTERM, signal.SIG_IGN); print("UP" * 2, flush=True); '
                'time.sleep(120)')
    sup = Supervisor(tmp_path, domain_id=13, stop_timeout=1.0)
    child = sup.start('stubborn', [PY, '-c', stubborn])
    assert sup.wait_until(lambda: 'UPUP' in child.tail(), timeout=30)
    assert sup.stop('stubborn') == -signal.SIGKILL
    polite = sup.start('polite', [PY, '-c', 'import time; time.sleep(120)'])
    sup.stop_all()
    assert polite.returncode in (-signal.SIGINT, 1), polite.returncode  # KeyboardInterrupt
    assert not sup.alive('polite')


def test_stop_all_stops_the_last_started_first_and_a_stop_last_child_after_all(tmp_path):
    code = 'import time; print("UP", flush=True); time.sleep(120)'
    with Supervisor(tmp_path, domain_id=13) as sup:
        for name, last in (('monitor', False), ('recorder', True), ('node', False)):
            sup.start(name, [PY, '-c', code], stop_last=last)
        assert sup.wait_until(lambda: all('UP' in c.tail() for c in sup.children.values()),
                              timeout=30)
        codes = sup.stop_all()
        assert list(codes) == ['node', 'monitor', 'recorder']
        assert not any(sup.alive(name) for name in codes)


def test_kill_is_a_stop_not_a_death_and_a_name_can_be_restarted(tmp_path):
    with Supervisor(tmp_path, domain_id=13) as sup:
        sup.start('node', [PY, '-c', 'import time; time.sleep(60)'])
        sup.kill('node')
        assert not sup.alive('node') and sup.deaths() == []
        sup.start('node', [PY, '-c', 'import time; time.sleep(60)'])
        assert sup.alive('node')
        with pytest.raises(RuntimeError):
            sup.start('node', [PY, '-c', 'pass'])


def test_cpu_seconds_of_a_running_child(tmp_path):
    with Supervisor(tmp_path, domain_id=13) as sup:
        child = sup.start('busy', [PY, '-c', 'import time\nt = time.time()\nwhile time.time() '
                                   '< t + 60: pass'])
        assert sup.wait_until(lambda: child.cpu_seconds() > 0.3, timeout=30)


def test_node_command_formats_params_files_and_remaps():
    cmd = node_command('mppi_node', ['params/mppi.yaml'],
                       {'use_sim_time': True, 'goal_radius': 1.0, 'model_path': 'models/x.pt',
                        'topics': ['/a:pkg/msg/A'], 'mppi.seed': 3},
                       {'cmd': '/other/cmd'})
    assert os.path.basename(cmd[0]) == 'mppi_node' and cmd[1] == '--ros-args'
    assert cmd[2:4] == ['--params-file', str(paths.share_dir() / 'params' / 'mppi.yaml')]
    assert ['-p', 'use_sim_time:=true'] == cmd[4:6]
    assert 'goal_radius:=1.0' in cmd and "model_path:='models/x.pt'" in cmd
    assert "topics:=['/a:pkg/msg/A']" in cmd and 'mppi.seed:=3' in cmd
    assert cmd[-2:] == ['-r', 'cmd:=/other/cmd']


def test_graph_file_reads_node_names(tmp_path):
    graph = GraphFile(tmp_path / 'graph.json')
    assert graph.read() == {} and not graph.has_nodes(['a'])
    (tmp_path / 'graph.json').write_text('{"nodes": ["/a", "/ns/b"]}')
    assert graph.has_nodes(['a', 'b']) and not graph.has_nodes(['c'])


@pytest.mark.parametrize('how', ['terminate', 'kill'])
def test_a_killed_supervisor_leaves_no_orphans(tmp_path, how):
    import subprocess
    import time
    script = (f'import sys, time; sys.path.insert(0, {str(paths.share_dir())!r})\n'
              'from piaug_nav.tools.supervisor import Supervisor\n'
              f'with Supervisor({str(tmp_path)!r}, domain_id=13) as sup:\n'
              f'    c = sup.start("child", [{PY!r}, "-c", "import time; time.sleep(120)"])\n'
              f'    print(c.popen.pid, flush=True)\n'
              '    time.sleep(120)\n')
    parent = subprocess.Popen([PY, '-c', script], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    # SIGTERM: the with-block unwinds and stops the child; SIGKILL: the kernel sends it SIGTERM
    getattr(parent, how)()
    parent.wait(30)
    end = time.monotonic() + 30
    while time.monotonic() < end and os.path.exists(f'/proc/{child}'):
        with open(f'/proc/{child}/stat') as f:
            if f.read().rsplit(')', 1)[1].split()[0] == 'Z':
                break
        time.sleep(0.1)
    assert not os.path.exists(f'/proc/{child}') or open(
        f'/proc/{child}/stat').read().rsplit(')', 1)[1].split()[0] == 'Z'
