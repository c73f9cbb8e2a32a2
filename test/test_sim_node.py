"""sim_node: the lockstep gates (no ROS) and the node as a real process with a fake controller."""

import json
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from piaug_msgs.msg import MPPIStatus
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, PointCloud2
from std_msgs.msg import Float32, Header

from piaug_nav.core.sim import lockstep as ls
from piaug_nav.ros import diagnostics, msgs

MS = 1_000_000


# ---------------------------------------------------------------- the gates, without ROS
def test_gate_waits_for_a_stamp_then_times_out_then_treats_the_party_as_absent():
    g = ls.Gate('x', timeout=1.0, absent_after=2)
    assert g.released(0.0)
    g.expect(100, wall=0.0)
    assert not g.released(0.5)
    g.seen(100)
    assert g.released(0.6) and g.misses == 0
    for k in range(2):  # nobody answers: two timeouts
        g.expect(200 + k, wall=10.0 * k)
        assert not g.released(10.0 * k + 0.9)
        assert g.released(10.0 * k + 1.1)
    assert g.absent and g.timeouts == 2
    g.expect(300, wall=50.0)
    assert g.released(50.0), 'an absent party is not waited for'
    g.seen(250)
    assert not g.absent, 'publishing again ends the absence'


def test_status_announces_a_command_except_while_waiting_or_stopped():
    assert ls.status_announces_cmd(0, '') and ls.status_announces_cmd(1, 'stale input: x')
    assert not ls.status_announces_cmd(1, 'waiting for odometry')
    assert not ls.status_announces_cmd(3, 'human intervention')
    assert ls.tick_at_or_before(1_700_000_000_150 * MS, 100 * MS) == 1_700_000_000_100 * MS


class FakeSim:
    """Steps of 50 ms; a lidar sweep completes every other step."""

    def __init__(self) -> None:
        from piaug_nav.core.sim.messages import Message
        self.Message = Message
        self.start_ns = self.now_ns = 1_000 * 1_000 * MS
        self.collision, self.commands = False, []

    def step(self, throttle, steer):
        from piaug_nav.core.sim.simulator import StepResult
        self.commands.append((throttle, steer))
        self.now_ns += 50 * MS
        sweep = (self.now_ns - self.start_ns) % (100 * MS) == 0
        messages = [self.Message('/lidar', self.now_ns - 100 * MS, None)] if sweep else []
        return StepResult(self.now_ns, messages)


def make_loop(**cfg):
    sim, clock, steps = FakeSim(), [], []
    loop = ls.SimLoop(sim, ls.SimNodeConfig(**cfg), ['costmap'], steps.append, clock.append,
                      '/lidar')
    return loop, sim, clock, steps


def test_lockstep_advances_only_when_the_graph_answered():
    loop, sim, clock, steps = make_loop()
    loop.poll(0.0)
    assert clock == [sim.start_ns] and not steps, 'first the controller must answer t0'
    loop.on_status(sim.start_ns, 1, 'waiting for odometry')  # no command announced
    loop.poll(0.1)  # step 1 is not a tick (clock goes on), step 2 completes a sweep
    assert clock[-1] == sim.start_ns + 50 * MS
    assert len(steps) == 2 and loop.phase == 'barriers', 'a sweep must be mapped first'
    loop.poll(0.2)
    assert len(steps) == 2
    loop.on_barrier('costmap', sim.now_ns - 100 * MS)
    loop.poll(0.3)
    tick = sim.start_ns + 100 * MS
    assert clock[-1] == tick and loop.phase == 'controller'
    loop.on_status(tick, 0, '')  # OK: a command was sent with it
    loop.poll(0.4)
    assert loop.phase == 'cmd' and len(steps) == 2
    loop.on_cmd(tick, 0.7, -0.2)
    loop.poll(0.5)
    assert sim.commands[2:] == [(0.7, -0.2)] * 2  # held until the next tick's answer
    assert len(steps) == 4 and loop.phase == 'barriers'


def test_waiting_names_the_party_the_clock_waits_for_and_since_when():
    loop, sim, clock, steps = make_loop()
    assert loop.waiting(0.0) == ('', 0.0)
    loop.poll(1.0)  # waits for the controller's answer to t0 from wall 1.0
    assert loop.waiting(3.5) == ('controller', 2.5)
    loop.on_status(sim.start_ns, 1, 'waiting for odometry')
    loop.poll(4.0)  # then for the sweep's barrier
    assert loop.waiting(4.0)[0] == 'costmap' and loop.waiting(9.0) == ('costmap', 5.0)
    loop.on_barrier('costmap', sim.now_ns)
    loop.poll(9.5)
    assert loop.waiting(9.5)[0] == 'controller'


def test_a_hold_is_no_partys_delay():
    loop, sim, clock, steps = make_loop(controller_timeout=10.0, startup_timeout=10.0,
                                        absent_after=1)  # the first answer: startup_timeout
    loop.poll(0.0)  # waits for the controller's answer at t0 from wall 0
    assert loop.phase == 'controller'
    loop.held(12.0)  # 12 s of wall spent holding the clock (sim_node's hold_at)
    loop.poll(12.5)
    assert loop.controller.timeouts == 0 and not loop.controller.absent
    loop.poll(22.1)  # 10.1 s of its own waiting: now it is late
    assert loop.controller.timeouts == 1 and loop.controller.absent


def test_a_silent_controller_only_delays_the_clock_by_its_timeouts():
    loop, sim, clock, steps = make_loop(controller_timeout=1.0, startup_timeout=1.0,
                                        absent_after=2, barriers=('',))
    loop.barriers.clear()
    wall = 0.0
    while len(steps) < 40 and wall < 100:
        loop.poll(wall)
        wall += 0.25
    assert len(steps) >= 40
    assert loop.controller.timeouts == 2 and loop.controller.absent
    assert wall < 5.0, 'after two timeouts the absent controller is not waited for'
    assert sim.commands[-1] == (0.0, 0.0)


def test_stale_command_is_throttle_zero_and_the_run_stops_when_done():
    loop, sim, clock, steps = make_loop(cmd_timeout=0.2, stop_when_done=True, done_hold=0.5)
    loop.barriers.clear()
    loop.on_cmd(sim.now_ns, 0.9, 0.3)
    assert loop.applied() == (0.9, 0.3)
    sim.now_ns += 300 * MS
    assert loop.applied() == (0.0, 0.3), 'older than cmd_timeout: no throttle'
    loop.on_status(sim.now_ns, 4, 'last waypoint reached')
    done_at = sim.now_ns
    for k in range(50):
        loop.on_status(ls.tick_at_or_before(sim.now_ns, 100 * MS), 4, '')
        loop.poll(float(k))
    assert loop.finished == 'mission done'
    assert (sim.now_ns - done_at) == pytest.approx(0.5e9, abs=0.05e9)


def test_time_limit():
    loop, sim, _, _ = make_loop(duration=1.0, mode='realtime')
    while loop.step() is not None:
        pass
    assert loop.finished.startswith('time limit') and sim.now_ns - sim.start_ns == 1000 * MS


# ---------------------------------------------------------------- the node, as a process
SIM_PARAMS = 'params/sim.yaml'


def sim_args(**params):
    base = {'world.size': 80.0, 'lidar.azimuth_steps': 450, 'imu.enabled': False,
            'barriers': "['']", 'controller_timeout': 30.0, 'startup_timeout': 60.0}
    base.update(params)
    out = ['--params-file', 'params/sim_node.yaml']
    for k, v in base.items():
        out += ['-p', f'{k}:={str(v).lower() if isinstance(v, bool) else v}']
    return out


def stamp_ns(header: Header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def test_lockstep_node_waits_for_the_controller_and_publishes_tartandrive_topics(
        launch, ros_client, tmp_path):
    node = ros_client.node
    clocks, answered, hold = [], [], {'tick': None}
    status_pub = node.create_publisher(MPPIStatus, 'mppi/status', 10)
    cmd_pub = node.create_publisher(TwistStamped, 'cmd', 10)

    def on_clock(msg: Clock) -> None:
        t = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        clocks.append((time.monotonic(), t))
        if t % (100 * MS) or t in answered or t == hold['tick']:
            return
        answered.append(t)
        header = Header(stamp=msg.clock, frame_id='odom')
        cmd = TwistStamped(header=header)
        cmd.twist.linear.x, cmd.twist.angular.z = 0.6, -0.5
        cmd_pub.publish(cmd)
        status_pub.publish(MPPIStatus(header=header, status=MPPIStatus.OK))
    node.create_subscription(Clock, '/clock', on_clock, 10)
    topics = {'/odometry/filtered_odom': Odometry, '/velodyne_1/velodyne_points': PointCloud2,
              '/multisense/left/image_rect_color': Image, '/ros_talon/current_position': Float32,
              '/sim_node/ground_truth': Odometry, '/sim_node/applied_cmd': TwistStamped}
    got = {t: ros_client.subscribe(tp, t, 50) for t, tp in topics.items()}
    diagnostics.attach(node)  # the controller reports its matched endpoints, as mppi_node does
    truth = tmp_path / 'truth.npz'
    proc = launch('sim_node', 'sim_node', params=SIM_PARAMS,
                  ros_args=sim_args(truth_file=truth, duration=3.0))
    assert ros_client.spin_until(lambda: len(answered) >= 10, 60), proc.output()
    # withhold the answer to the next tick: the clock must stop there
    hold['tick'] = answered[-1] + 100 * MS
    assert ros_client.spin_until(lambda: clocks[-1][1] >= hold['tick'], 30)
    ros_client.spin_for(1.5)
    assert max(t for _, t in clocks) == hold['tick'], 'the clock ran past an unanswered tick'
    hold['tick'] = None
    on_clock(Clock(clock=msgs.sec_to_stamp(clocks[-1][1] * 1e-9)))  # answer it now
    assert ros_client.spin_until(lambda: not proc.alive(), 90), proc.output()
    ros_client.spin_for(0.3)
    assert proc.wait(10) == 0
    for topic, received in got.items():
        assert received, f'nothing on {topic}'
    cloud = got['/velodyne_1/velodyne_points'][0]
    assert {f.name for f in cloud.fields} == {'x', 'y', 'z', 'intensity', 'ring', 'time'}
    assert got['/multisense/left/image_rect_color'][0].encoding == 'rgb8'
    applied = got['/sim_node/applied_cmd'][-1].twist
    assert (applied.linear.x, applied.angular.z) == pytest.approx((0.6, -0.5))
    with np.load(truth) as data:
        info = json.loads(str(data['info']))
        assert data['t'][-1] == pytest.approx(3.0) and data['vx'].max() > 0.5
        assert data['yaw'][-1] > 0.05, 'steer -0.5 turns left (steer_gain < 0)'
    assert info['finished'].startswith('time limit') and info['gates']['controller'][
        'timeouts'] == 0


def test_realtime_mode_runs_without_a_controller(launch, ros_client, tmp_path):
    clocks = []
    ros_client.node.create_subscription(Clock, '/clock', lambda m: clocks.append(
        msgs.stamp_to_sec(m.clock)), 50)
    truth = tmp_path / 'truth.npz'
    # commands far faster than the control rate: in real time they must not step the clock
    cmd_pub = ros_client.node.create_publisher(TwistStamped, '/cmd', 10)

    def send_cmd():
        msg = TwistStamped()
        msg.twist.linear.x = 0.3
        cmd_pub.publish(msg)
    sender = ros_client.node.create_timer(0.005, send_cmd)
    proc = launch('sim_node', 'sim_node', params=SIM_PARAMS, wait=False,  # may end first
                  ros_args=sim_args(mode='realtime', duration=3.0, truth_file=truth,
                                    **{'lidar.enabled': False, 'camera.enabled': False}))
    try:
        assert ros_client.spin_until(lambda: not proc.alive(), 60), proc.output()
    finally:
        ros_client.node.destroy_timer(sender)
        ros_client.node.destroy_publisher(cmd_pub)
    ros_client.spin_for(0.5)
    assert proc.wait(10) == 0 and clocks, proc.output()
    assert clocks[-1] == pytest.approx(1.7e9 + 3.0, abs=1e-6), 'ran for its duration'
    assert clocks == sorted(clocks) and clocks[-1] - clocks[0] > 2.0, \
        'real time starts once /clock has a subscriber; the clock never goes back'
    with np.load(truth) as data:
        info = json.loads(str(data['info']))
    # The node's own accounting, not the client's receipt times: a step is taken at most once
    # per control period of wall time, so however slow the machine, wall >= simulated time
    # (a machine that is too slow only makes the wall time longer: this cannot fail of load).
    assert info['mode'] == 'realtime' and info['sim_seconds'] == pytest.approx(3.0, abs=1e-6)
    assert info['wall_seconds'] >= info['sim_seconds'], info


def diagnostics_report(name: str, values) -> DiagnosticArray:
    return DiagnosticArray(status=[DiagnosticStatus(
        name=name, values=[KeyValue(key=k, value=v) for k, v in values])])


@pytest.mark.parametrize('settles', [True, False])
def test_lockstep_starts_only_once_every_reported_endpoint_matched_the_graph(
        launch, ros_client, tmp_path, settles):
    """A node whose subscription is in the graph but not yet matched holds the start.

    The client reports its /clock subscription as unmatched (what a node whose reader its
    publisher has not yet discovered would say); sim_node must not start the clock until the
    report agrees with the graph, or until ``discovery_timeout`` has passed (then it says
    which endpoint it gave up on).
    """
    node = ros_client.node
    node.create_publisher(MPPIStatus, 'mppi/status', 10)  # the controller's status exists
    # never matched by sim_node's reliable reader (incompatible QoS), so not waited for
    node.create_publisher(TwistStamped, 'cmd', QoSProfile(
        depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    clocks = ros_client.subscribe(Clock, '/clock')
    diag_pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
    matched = {'count': '0'}
    node.create_timer(0.2, lambda: diag_pub.publish(diagnostics_report(
        node.get_name(), [('/clock publishers matched', matched['count'])])))
    timeout = 60.0 if settles else 3.0
    proc = launch('sim_node', 'sim_node', params=SIM_PARAMS, wait=False,
                  ros_args=sim_args(duration=1.0, discovery_timeout=timeout))
    assert ros_client.spin_until(lambda: ros_client.node.count_publishers('/clock') > 0, 30)
    if settles:
        ros_client.spin_for(4.0)
        assert not clocks, 'the clock started while a reported endpoint was unmatched'
        matched['count'] = '1'
        assert ros_client.spin_until(lambda: clocks, 30), proc.output()
        assert 'discovery settled' in proc.output()
    else:
        assert ros_client.spin_until(lambda: clocks, 30), proc.output()
        assert ('discovery not settled in 3 s, the clock starts: test_client subscribes '
                '/clock: 0 of 1 publishers matched') in proc.output()
    proc.stop()
