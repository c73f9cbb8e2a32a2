"""mppi_node as a real process, fed by a real client: commands, watchdog, mission end."""

import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped
from helpers.checks import assert_one_error_line
from nav_msgs.msg import OccupancyGrid, Odometry, Path
import numpy as np
from piaug_msgs.msg import MPPIStatus
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
import ros_harness
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float32

from piaug_nav.core.sim.lockstep import status_announces_cmd
from piaug_nav.ros import msgs

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
PARAMS = 'test/params/mppi_test.yaml'
WAYPOINTS = np.array([[15.0, 0.0], [30.0, 5.0]])


class Feeder:
    """Publishes odometry + steering at 20 Hz, a free costmap at 5 Hz and latched waypoints."""

    def __init__(self, client, xy=(0.0, 0.0), waypoints=WAYPOINTS) -> None:
        node = client.node
        self.xy = xy
        self.odom = node.create_publisher(Odometry, 'odometry/filtered_odom', 10)
        self.steer = node.create_publisher(Float32, 'ros_talon/current_position', 10)
        self.costmap = node.create_publisher(OccupancyGrid, 'local_costmap', 10)
        self.waypoints = node.create_publisher(Path, 'waypoints', LATCHED)
        self.waypoints.publish(msgs.numpy_to_path(waypoints, header=msgs.make_header(0, 'odom')))
        self.timers = [node.create_timer(0.05, self.send_odom),
                       node.create_timer(0.2, self.send_costmap)]

    def stop_odometry(self) -> None:
        """Withhold odometry (and the steering feedback sent with it)."""
        self.timers[0].cancel()

    def resume_odometry(self) -> None:
        self.timers[0].reset()  # a cancelled rclpy timer starts again

    def send_odom(self) -> None:
        data = msgs.OdometryData(time.time(), np.array([*self.xy, 0.0]),
                                 np.array([0.0, 0.0, 0.0, 1.0]), np.array([1.0, 0, 0]),
                                 np.zeros(3), 'odom', 'vehicle')
        self.odom.publish(msgs.numpy_to_odometry(data))
        self.steer.publish(Float32(data=0.0))

    def send_costmap(self) -> None:
        grid = msgs.GridData(np.zeros((200, 200), np.int8), 0.5, np.array([-50.0, -50, 0]),
                             np.array([0.0, 0, 0, 1]), 'odom', time.time())
        self.costmap.publish(msgs.numpy_to_occupancy_grid(grid))


class SimClock:
    """The test is the clock source (``use_sim_time``), so nothing depends on the CPU's speed.

    /clock moves in 50 ms steps and every control tick (a multiple of 100 ms) is waited for:
    its status and, when the status announces one, its command.

    Feeds odometry + steering every step and the costmap every 4th while ``odometry`` /
    ``inputs`` are on; records each tick's status and the commands by their stamps (ns).
    """

    STEP_NS, TICK_NS = 50_000_000, 100_000_000

    def __init__(self, client) -> None:
        self.client, node = client, client.node
        self.clock = node.create_publisher(Clock, '/clock', 10)
        self.odom = node.create_publisher(Odometry, 'odometry/filtered_odom', 10)
        self.steer = node.create_publisher(Float32, 'ros_talon/current_position', 10)
        self.costmap = node.create_publisher(OccupancyGrid, 'local_costmap', 10)
        self.waypoints = node.create_publisher(Path, 'waypoints', LATCHED)
        self.statuses = {}  # stamp ns -> MPPIStatus
        self.cmds = {}  # stamp ns -> TwistStamped
        node.create_subscription(MPPIStatus, 'mppi/status', lambda m: self.statuses.setdefault(
            _ns(m.header.stamp), m), 50)
        node.create_subscription(TwistStamped, 'cmd', lambda m: self.cmds.setdefault(
            _ns(m.header.stamp), m), 50)
        self.t_ns, self.inputs, self.odometry, self.last_odom_ns = 100 * 10**9, False, False, None
        self.repeat_clock = False

    def start_inputs(self) -> None:
        self.waypoints.publish(msgs.numpy_to_path(WAYPOINTS, header=msgs.make_header(0, 'odom')))
        self.inputs = self.odometry = True

    def step(self) -> int:
        """Advance the clock by one step, publish the inputs; at a tick wait for its status."""
        self.t_ns += self.STEP_NS
        t = self.t_ns * 1e-9
        self.clock.publish(Clock(clock=Time(sec=self.t_ns // 10**9, nanosec=self.t_ns % 10**9)))
        if self.inputs:
            if self.odometry:
                data = msgs.OdometryData(t, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]),
                                         np.array([1.0, 0, 0]), np.zeros(3), 'odom', 'vehicle')
                self.odom.publish(msgs.numpy_to_odometry(data))
                self.last_odom_ns = self.t_ns
            self.steer.publish(Float32(data=0.0))
            if self.t_ns % (4 * self.STEP_NS) == 0:
                grid = msgs.GridData(np.zeros((200, 200), np.int8), 0.5,
                                     np.array([-50.0, -50, 0]), np.array([0.0, 0, 0, 1]), 'odom',
                                     t)
                self.costmap.publish(msgs.numpy_to_occupancy_grid(grid))
        if self.t_ns % self.TICK_NS == 0:
            assert self._answered(), f'no status for the tick at {t:.2f} s'
            status = self.statuses[self.t_ns]
            if status_announces_cmd(status.status, status.reason):
                assert self.client.spin_until(lambda: self.t_ns in self.cmds, 30), \
                    f'no command for the tick at {t:.2f} s'
        else:
            self.client.spin_for(0.01)
        return self.t_ns

    def _answered(self) -> bool:
        """Wait for the status of the tick now.

        With ``repeat_clock``, /clock is repeated every 0.2 s of wall time while waiting, as
        sim_node's lockstep does.
        """
        if not self.repeat_clock:
            return self.client.spin_until(lambda: self.t_ns in self.statuses, 30)
        clock = Clock(clock=Time(sec=self.t_ns // 10**9, nanosec=self.t_ns % 10**9))
        for _ in range(150):
            if self.client.spin_until(lambda: self.t_ns in self.statuses, 0.2):
                return True
            self.clock.publish(clock)
        return False

    def ticks(self, n: int):
        """Step through ``n`` ticks; return their times (ns)."""
        out = []
        while len(out) < n:
            if self.step() % self.TICK_NS == 0:
                out.append(self.t_ns)
        return out

    def ticks_until_ok(self, limit: int):
        """Step through ticks until one's status is OK, at most ``limit``; return their times."""
        out = []
        while len(out) < limit and (not out or self.statuses[out[-1]].status != MPPIStatus.OK):
            out += self.ticks(1)
        return out


def _ns(stamp) -> int:
    return stamp.sec * 10**9 + stamp.nanosec


def test_commands_at_rate_then_stale_input_then_resume(launch, ros_client):
    node = launch('mppi_node', 'mppi_node', params=PARAMS, ros_args=['-p', 'use_sim_time:=true'])
    sim = SimClock(ros_client)
    waiting = sim.ticks(5)
    assert not sim.cmds, 'a command before all required inputs arrived'
    last = sim.statuses[waiting[-1]]
    assert last.status == MPPIStatus.STALE_INPUT and 'waiting for' in last.reason

    sim.start_inputs()
    sim.ticks_until_ok(100)  # the waypoints and the first inputs arrive (later when loaded)
    ticks = sim.ticks(30)  # 3 s of simulated time
    assert all(sim.statuses[t].status == MPPIStatus.OK for t in ticks), node.output()
    # the configured 10 Hz on the node's own clock: one command per tick, stamped at the tick
    assert [t for t in sim.cmds if ticks[0] <= t <= ticks[-1]] == ticks
    values = np.array([(sim.cmds[t].twist.linear.x, sim.cmds[t].twist.angular.z)
                       for t in ticks])
    assert np.isfinite(values).all()
    assert values[:, 0].min() >= 0 and values[:, 0].max() <= 1 and np.abs(values[:, 1]).max() <= 1
    assert values[-5:, 0].max() > 0, 'never asked for throttle towards a waypoint 15 m ahead'
    assert sim.statuses[ticks[-1]].num_samples == 128

    sim.odometry = False  # odometry stops; odom_timeout is 0.5 s (test/params/mppi_test.yaml)
    stopped_ns = sim.last_odom_ns
    after = sim.ticks(10)
    stale = [t for t in after if sim.statuses[t].status == MPPIStatus.STALE_INPUT]
    assert stale and 'stale' in sim.statuses[stale[0]].reason, node.output()
    assert all(sim.statuses[t].status == MPPIStatus.OK for t in after if t < stale[0])
    # the first tick past the timeout, in simulated time: age > 0.5 s at most one tick plus
    # one clock step (the last odometry may be read before its clock step) later
    age = (stale[0] - stopped_ns) * 1e-9
    assert 0.5 < age <= 0.5 + 0.1 + 0.05 + 1e-9, f'STALE_INPUT {age:.2f} s after odometry stopped'
    assert all(sim.cmds[t].twist.linear.x == 0.0 for t in stale), 'throttle 0 while stale'

    sim.odometry = True  # odometry comes back: the controller resumes on the next tick
    back = sim.ticks(3)
    assert sim.statuses[back[-1]].status == MPPIStatus.OK, sim.statuses[back[-1]].reason
    assert node.alive()


def test_done_at_the_last_waypoint(launch, ros_client):
    launch('mppi_node', 'mppi_node', params=PARAMS)
    cmds = ros_client.subscribe(TwistStamped, 'cmd')
    statuses = ros_client.subscribe(MPPIStatus, 'mppi/status')
    Feeder(ros_client, xy=(29.0, 5.0), waypoints=WAYPOINTS[1:])  # 1 m from the only waypoint
    assert ros_client.spin_until(
        lambda: statuses and statuses[-1].status == MPPIStatus.DONE and len(cmds) >= 3, 20)
    assert statuses[-1].waypoint_index == 1 and 'last waypoint' in statuses[-1].reason
    assert all(c.twist.linear.x == 0.0 for c in cmds[-3:])


def _truncated_model() -> bytes:
    data = (ros_harness.REPO / 'models/kbm_lab.pt').read_bytes()
    return data[:len(data) // 2]


@pytest.mark.parametrize('content,match', [
    (None, 'does not exist'),
    (b'not a model', 'is not a TorchScript model file'),
    (_truncated_model, 'is not a TorchScript model file'),  # a corrupt (cut) model file
])
def test_bad_model_file_stops_at_start_up_with_one_line(tmp_path, ros_client, content, match):
    path = tmp_path / 'model.pt'
    if content is not None:
        path.write_bytes(content() if callable(content) else content)
    proc = ros_harness.start_node(ros_client, tmp_path, 'mppi_node', 'mppi_node', wait=False,
                                  params=PARAMS, ros_args=['-p', f'model_path:={path}'])
    code = proc.wait(timeout=60)
    line = assert_one_error_line(code, proc.output(), match)
    assert line.startswith('[FATAL]') and 'Traceback' not in line


def test_model_dt_that_disagrees_with_control_rate_stops_at_start_up(tmp_path, ros_client):
    proc = ros_harness.start_node(ros_client, tmp_path, 'mppi_node', 'mppi_node', wait=False,
                                  params=PARAMS, ros_args=['-p', 'control_rate:=20.0'])
    code = proc.wait(timeout=60)
    line = assert_one_error_line(code, proc.output(), 'has dt 0.1 s but control_rate is 20.0 Hz')
    assert line.startswith('[FATAL]') and 'Traceback' not in line


def _slow_ticks(sim, n_steps: int, odometry: bool) -> None:
    """Advance the clock ``n_steps`` steps at once, not waiting for any answer (a solve runs)."""
    for _ in range(n_steps):
        sim.t_ns += sim.STEP_NS
        t = sim.t_ns * 1e-9
        sim.clock.publish(Clock(clock=Time(sec=sim.t_ns // 10**9, nanosec=sim.t_ns % 10**9)))
        if odometry:
            data = msgs.OdometryData(t, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]),
                                     np.array([1.0, 0, 0]), np.zeros(3), 'odom', 'vehicle')
            sim.odom.publish(msgs.numpy_to_odometry(data))
            sim.last_odom_ns = sim.t_ns
        sim.steer.publish(Float32(data=0.0))
        sim.client.spin_for(0.002)  # the node takes each step in turn: 16 steps in ~50 ms


# the solve of the tick at 104.0 s takes 2 s more of wall time (test/helpers/faulty_mppi.py),
# far longer than the ~50 ms in which the test moves the simulated clock 0.7 s on from the
# tick: it runs meanwhile, on any machine. 40 ticks after the start: the set-up drives by
# then even where its inputs arrive late (a loaded machine)
SLOW_TICK = 100 * 10**9 + 40 * SimClock.TICK_NS


def _driving_before_the_slow_tick(sim, node) -> int:
    """Tick until the controller drives, then up to the tick before SLOW_TICK; return it."""
    sim.start_inputs()
    ticks = sim.ticks_until_ok(30)
    assert sim.statuses[ticks[-1]].status == MPPIStatus.OK, node.output()
    while sim.t_ns + sim.TICK_NS < SLOW_TICK:
        sim.ticks(1)
    assert sim.statuses[sim.t_ns].status == MPPIStatus.OK, node.output()
    return sim.t_ns


def _past_the_slow_tick(sim, node, odometry: bool) -> None:
    """Move the clock to SLOW_TICK, wait for its slow solve to start, then 0.7 s further on.

    Waited for, not assumed: on a loaded machine (CI beside a training run) the control timer
    fired for the slow tick only after the clock had moved past it, so no solve was slow.
    """
    _slow_ticks(sim, 2, odometry)
    assert sim.t_ns == SLOW_TICK
    assert sim.client.spin_until(lambda: 'slow solve at' in node.output(), 30), node.output()
    _slow_ticks(sim, 14, odometry)


def _slow(launch, ros_args=()):
    cmd = ros_harness.executable('test/helpers/faulty_mppi.py') + [
        '--slow-solve-at', str(SLOW_TICK)]
    return launch('test/helpers/faulty_mppi.py', 'mppi_node', params=PARAMS, cmd=cmd,
                  ros_args=['-p', 'use_sim_time:=true', *ros_args])


def test_the_watchdog_stops_a_solve_that_runs_past_its_budget(launch, ros_client):
    """Inputs fresh, the solve still running 0.5 s (simulated) on: NO_PLAN, throttle 0."""
    node = _slow(launch)
    sim = SimClock(ros_client)
    # every status, not one per stamp: the watchdog's stop may share the last stamp with the
    # dropped result when the executor reads the clock after it moved on (a loaded machine)
    every = ros_client.subscribe(MPPIStatus, 'mppi/status', 200)
    start = _driving_before_the_slow_tick(sim, node)  # the next tick's solve is the slow one
    assert sim.cmds[start].twist.linear.x > 0, 'the set-up must be driving'
    _past_the_slow_tick(sim, node, odometry=True)  # ... and the clock runs 0.8 s on meanwhile
    assert ros_client.spin_until(lambda: any(
        'solve running' in s.reason for t, s in sim.statuses.items() if t > start), 30), \
        node.output()
    stop = min(t for t, s in sim.statuses.items() if t > start and 'solve running' in s.reason)
    assert sim.statuses[stop].status == MPPIStatus.NO_PLAN
    assert 'over the 500 ms budget: stopped' in sim.statuses[stop].reason
    assert sim.cmds[stop].twist.linear.x == 0.0
    assert (stop - start) * 1e-9 > 0.5 - 1e-9, 'not before the budget was spent'
    assert ros_client.spin_until(lambda: any(  # the late result is dropped, not driven
        'result dropped' in s.reason for s in every if _ns(s.header.stamp) > start), 30), \
        node.output()[-3000:]
    assert all(c.twist.linear.x == 0.0 for t, c in sim.cmds.items() if t > start)
    assert node.alive()


def test_inputs_gone_stale_during_a_solve_stop_its_result(launch, ros_client):
    """The odometry stops while a solve runs: its plan is not published as OK."""
    node = _slow(launch, ['-p', 'solve_budget:=30.0'])  # no budget stop
    sim = SimClock(ros_client)
    every = ros_client.subscribe(MPPIStatus, 'mppi/status', 200)  # all, not one per stamp
    start = _driving_before_the_slow_tick(sim, node)
    seen = len(every)
    _past_the_slow_tick(sim, node, odometry=False)  # 0.8 s without odometry (timeout 0.5 s)
    sim.odometry = False
    sim.ticks(2)  # answered only once the solve has ended (a tick during it waits for it)
    after = [s for s in every[seen:] if _ns(s.header.stamp) > start]
    assert after and not any(s.status == MPPIStatus.OK for s in after), \
        [(_ns(s.header.stamp), s.status, s.reason) for s in after]
    assert all(s.status == MPPIStatus.STALE_INPUT and 'odometry' in s.reason for s in after)
    assert all(c.twist.linear.x == 0.0 for t, c in sim.cmds.items() if t > start)
    assert node.alive()


def test_a_repeated_clock_gets_the_answer_again(launch, ros_client):
    """sim_node repeats /clock while it waits for a tick's status: the status goes again."""
    node = launch('mppi_node', 'mppi_node', params=PARAMS, ros_args=['-p', 'use_sim_time:=true'])
    sim = SimClock(ros_client)
    every = ros_client.subscribe(MPPIStatus, 'mppi/status', 200)
    sim.start_inputs()
    tick = sim.ticks_until_ok(100)[-1]  # the inputs arrived (later on a loaded machine)
    assert sim.statuses[tick].status == MPPIStatus.OK, node.output()
    assert ros_client.spin_until(lambda: any(_ns(s.header.stamp) == tick for s in every), 10)
    before = [s for s in every if _ns(s.header.stamp) == tick]

    def answered_again():
        return len([s for s in every if _ns(s.header.stamp) == tick]) > len(before)
    for _ in range(50):  # repeated every 0.2 s, as sim_node does (the solve may still be ending)
        sim.clock.publish(Clock(clock=Time(sec=tick // 10**9, nanosec=tick % 10**9)))
        if ros_client.spin_until(answered_again, 0.2):
            break
    assert answered_again(), node.output()
    again = [s for s in every if _ns(s.header.stamp) == tick][-1]
    assert again.status == MPPIStatus.OK and again.solve_time_ms == before[0].solve_time_ms
    assert ros_client.spin_until(lambda: 'status sent again' in node.output(), 10)  # logged
    sim.ticks(2)  # and the loop goes on as before
    assert node.alive()


def test_a_tick_the_control_timer_missed_is_decided_on_the_repeated_clock(launch, ros_client):
    """A tick the control timer did not fire for is decided when the clock repeats it.

    The lockstep stall of 2026-12-24: the timer did not fire for a tick, and the simulator
    waited for its status for ever. sim_node repeats /clock while it waits; the repeated
    tick is decided then (test/helpers/faulty_mppi.py makes the timer skip one).
    """
    sim = SimClock(ros_client)
    sim.repeat_clock = True
    skip = sim.t_ns + 10 * SimClock.TICK_NS  # 101.0 s: after the inputs have arrived
    node = launch('test/helpers/faulty_mppi.py', 'mppi_node', params=PARAMS,
                  cmd=ros_harness.executable('test/helpers/faulty_mppi.py')
                  + ['--skip-tick', str(skip)], ros_args=['-p', 'use_sim_time:=true'])
    sim.start_inputs()
    ticks = sim.ticks(15)  # each waited for, the clock repeated while it waits
    assert skip in ticks and f'skipped {skip} ns' in node.output(), node.output()
    assert sim.statuses[skip].status == MPPIStatus.OK, sim.statuses[skip].reason
    assert skip in sim.cmds and 0.0 <= sim.cmds[skip].twist.linear.x <= 1.0
    assert 'the control timer did not fire for: decided now' in node.output()
    assert all(sim.statuses[t].status == MPPIStatus.OK for t in ticks[ticks.index(skip):])
    assert node.alive()
