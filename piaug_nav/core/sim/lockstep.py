"""sim_node's configuration and its lockstep gates, without ROS.

In lockstep the simulated clock advances one simulator step at a time and only when the
graph has answered for the current time, so a closed-loop result does not depend on how fast
the CPU is:
1. step the simulator (the latest /cmd held for one period), publish the sensors;
2. wait until every *barrier* topic (e.g. ``local_costmap``, ``local_maps``) carries a stamp
   at or after the newest lidar sweep just published;
3. publish ``/clock`` at the new time; if it is a controller tick (a multiple of
   1 / ``controller_rate``), wait for the controller's status stamped at that tick, and when
   that status says a command was sent, for the ``/cmd`` of that tick.
Each wait is a ``Gate`` with a wall-clock safety timeout. A party that misses
``absent_after`` waits in a row is taken as absent (killed, restarted) and not waited for
until it publishes again, so a dead node slows the run only briefly.
"""

import dataclasses
from typing import Optional, Tuple


@dataclasses.dataclass(frozen=True)
class SimNodeConfig:
    """sim_node parameters beyond the simulator's own (``params/sim.yaml``)."""

    mode: str = 'lockstep'  # lockstep | realtime
    controller_rate: float = 10.0  # Hz; lockstep waits for the controller at these ticks
    controller_timeout: float = 10.0  # s (wall) for the controller's status at a tick
    startup_timeout: float = 180.0  # s (wall): first status (lockstep) or /clock listener
    # s (wall) lockstep waits, once the graph's nodes exist, for every node's matched endpoint
    # counts to equal the graph (core.discovery); then it starts anyway with one warning
    discovery_timeout: float = 20.0
    barriers: Tuple[str, ...] = ('local_costmap:nav_msgs/msg/OccupancyGrid',
                                 'local_maps:piaug_msgs/msg/LocalMaps')  # [''] = none
    barrier_timeout: float = 3.0  # s (wall) for a barrier topic (10x for its first message)
    cmd_grace: float = 1.0  # s (wall) for the /cmd a status announces
    absent_after: int = 3  # missed waits in a row -> absent until it publishes again
    cmd_timeout: float = 1.0  # s (sim) without /cmd -> throttle 0 (drive-by-wire watchdog)
    command_topic: str = 'cmd'  # in: the controller's command (TwistStamped)
    status_topic: str = 'mppi/status'
    start_pose: Tuple[float, float, float] = (0.0, 0.0, 0.0)  # x, y, yaw
    duration: float = 0.0  # s (sim) to run; 0 = until stopped
    stop_when_done: bool = False  # stop ``done_hold`` s after the controller reports DONE
    done_hold: float = 3.0  # s (sim) of the deceleration phase kept after DONE
    stop_on_collision: bool = False
    truth_file: str = ''  # ground truth (npz) written at exit; '' = none
    publish_ground_truth: bool = True  # ~/ground_truth (Odometry) every step
    truth_frame: str = 'vehicle_truth'  # the same truth on /tf: odom -> this frame (tf2_msgs)
    republish_clock: float = 0.2  # s (wall) between /clock repeats while waiting
    # s (wall) between lockstep polls for timeouts and the start; every barrier, status and
    # /cmd message advances the loop at once (at 5 ms sim_node used 30.7 s of CPU in the
    # faults experiment's run against 14.2 s at 50 ms: docs/results/faults.md)
    poll_period: float = 0.05
    # Fault injection: no odometry published in this window (s of sim time from the start).
    odometry_outage: Tuple[float, float] = (0.0, 0.0)
    # Fault injection: at this time (s of sim time from the start; 0 = never) the clock stops
    # until the node named ``hold_for`` is heard on /diagnostics (every node of the stack
    # publishes there at 1 Hz from start-up), at most ``startup_timeout``; then every barrier
    # party taken as absent is awaited again as for its first message. A node restarted there
    # rejoins the lockstep, so how much simulated time passes during its start-up does not
    # depend on the CPU's speed.
    hold_at: float = 0.0
    hold_for: str = ''

    def __post_init__(self) -> None:
        if self.mode not in ('lockstep', 'realtime'):
            raise ValueError(f'mode must be lockstep or realtime, got {self.mode!r}')
        if min(self.controller_rate, self.controller_timeout, self.barrier_timeout,
               self.startup_timeout, self.discovery_timeout, self.cmd_timeout,
               self.poll_period) <= 0 or self.absent_after < 1:
            raise ValueError('rates and timeouts must be positive, absent_after >= 1')
        if self.duration < 0 or self.done_hold < 0 or self.cmd_grace < 0:
            raise ValueError('duration, done_hold and cmd_grace must be >= 0')
        if self.hold_at < 0 or (self.hold_at > 0 and not self.hold_for):
            raise ValueError('hold_at must be >= 0, and hold_for name a node when it is > 0')


class Gate:
    """Wait for a stamp at or after a target, with a wall timeout and absence detection."""

    def __init__(self, name: str, timeout: float, absent_after: int) -> None:
        self.name, self.timeout, self.absent_after = name, timeout, absent_after
        self.target: Optional[int] = None  # ns; None = nothing to wait for
        self.since = 0.0
        self.last = -1  # newest stamp seen, ns
        self.misses = 0  # consecutive timeouts
        self.absent = False
        self.timeouts = 0  # all timeouts so far
        self.waited = 0.0  # s (wall) spent waiting in total
        self.limit = timeout

    def expect(self, target_ns: int, wall: float, timeout: Optional[float] = None) -> None:
        """Wait from ``wall`` for a stamp >= ``target_ns`` (``timeout`` overrides once)."""
        self.target, self.since = target_ns, wall
        self.limit = self.timeout if timeout is None else timeout

    def seen(self, stamp_ns: int) -> None:
        """Record a stamp; a party that publishes again is no longer absent."""
        self.last = max(self.last, stamp_ns)
        self.absent = False

    def released(self, wall: float) -> bool:
        """Return True when nothing is awaited any more (answered, absent or timed out)."""
        if self.target is None:
            return True
        if self.last >= self.target:
            self.misses = 0
            return self._release(wall)
        if self.absent:
            return self._release(wall)
        if wall - self.since > self.limit:
            self.timeouts += 1
            self.misses += 1
            self.absent = self.misses >= self.absent_after
            return self._release(wall)
        return False

    def _release(self, wall: float) -> bool:
        self.waited += wall - self.since
        self.target = None
        return True

    def rejoin(self) -> None:
        """Wait for the party again as for a first message (a restarted node: its start-up)."""
        if self.absent:
            self.absent, self.misses, self.last = False, 0, -1

    def summary(self) -> dict:
        """Return the counters as plain data."""
        return {'timeouts': self.timeouts, 'waited_s': round(self.waited, 3),
                'absent': self.absent}


def tick_at_or_before(t_ns: int, period_ns: int) -> int:
    """Return the last controller tick (multiple of ``period_ns``) at or before ``t_ns``."""
    return t_ns - t_ns % period_ns


def status_announces_cmd(status: int, reason: str) -> bool:
    """Tell whether an MPPIStatus means a /cmd was published in the same step.

    mppi_node publishes no command while it waits for its first inputs (STALE_INPUT
    'waiting for ...') or during a human intervention (STOPPED); otherwise it does.
    """
    return not (status == 3 or (status == 1 and reason.startswith('waiting for')))


class SimLoop:
    """Drive a ``Simulator`` in lockstep (``poll``) or on a timer (``step``); no ROS.

    The node converts and publishes through ``publish_step(StepResult)`` and
    ``publish_clock(t_ns)`` and feeds back what it receives (``on_status``, ``on_cmd``,
    ``on_barrier``). ``finished`` is the reason the run ended ('' while it runs).
    """

    def __init__(self, sim, cfg: SimNodeConfig, barriers, publish_step, publish_clock,
                 lidar_topic: str) -> None:
        self.sim, self.cfg = sim, cfg
        self.publish_step, self.publish_clock = publish_step, publish_clock
        self.lidar_topic = lidar_topic
        self.period_ns = int(round(1e9 / cfg.controller_rate))
        self.barriers = {name: Gate(name, cfg.barrier_timeout, cfg.absent_after)
                         for name in barriers}
        self.controller = Gate('controller', cfg.controller_timeout, cfg.absent_after)
        self.command = Gate('cmd', cfg.cmd_grace, cfg.absent_after)
        self.cmd, self.cmd_ns = (0.0, 0.0), None
        self.announced = {}  # status stamp -> whether it announces a /cmd
        self.done_ns: Optional[int] = None
        self.steps, self.finished = 0, ''
        self.phase, self.last_tick, self.clock_wall = 'start', None, -1e9

    @property
    def now_ns(self) -> int:
        return self.sim.now_ns

    def on_status(self, stamp_ns: int, status: int, reason: str) -> None:
        """Take a controller status: it answers a tick; DONE starts the deceleration hold."""
        self.announced[stamp_ns] = status_announces_cmd(status, reason)
        while len(self.announced) > 20:
            self.announced.pop(next(iter(self.announced)))
        self.controller.seen(stamp_ns)
        if status == 4 and self.done_ns is None:
            self.done_ns = self.now_ns

    def on_cmd(self, stamp_ns: int, throttle: float, steer: float) -> None:
        """Take a /cmd from the controller; it is held from the next step on."""
        self.cmd, self.cmd_ns = (throttle, steer), self.now_ns
        self.command.seen(stamp_ns)

    def waiting(self, wall: float) -> Tuple[str, float]:
        """Return (what the clock waits for, for how many wall seconds), or ('', 0.0)."""
        gates = [*self.barriers.values(), self.controller, self.command]
        waits = [(g.name, wall - g.since) for g in gates if g.target is not None]
        return max(waits, key=lambda w: w[1], default=('', 0.0))

    def held(self, seconds: float) -> None:
        """Go on after ``seconds`` of wall time spent holding the clock (``hold_at``).

        The hold is no party's delay: it is taken out of every running wait (else a hold
        longer than a timeout would count one, and with ``absent_after`` 1 mark the
        controller absent), and every barrier party taken as absent is awaited again as for
        its first message (a node restarted during the hold: its first output takes a while).
        """
        for gate in (*self.barriers.values(), self.controller, self.command):
            gate.since += seconds
        for gate in self.barriers.values():
            gate.rejoin()

    def on_barrier(self, name: str, stamp_ns: int) -> None:
        """Take the header stamp of a barrier topic's message."""
        self.barriers[name].seen(stamp_ns)

    def applied(self) -> Tuple[float, float]:
        """Return the command for the next step: throttle 0 once /cmd is older than cmd_timeout."""
        fresh = (self.cmd_ns is not None
                 and self.now_ns - self.cmd_ns <= self.cfg.cmd_timeout * 1e9)
        return self.cmd if fresh else (0.0, self.cmd[1])

    def stop_reason(self) -> str:
        """Return why the run should end now ('' = go on)."""
        elapsed = (self.now_ns - self.sim.start_ns) * 1e-9
        if self.cfg.duration and elapsed >= self.cfg.duration - 1e-9:
            return f'time limit {self.cfg.duration:g} s'
        if (self.cfg.stop_when_done and self.done_ns is not None
                and (self.now_ns - self.done_ns) * 1e-9 >= self.cfg.done_hold - 1e-9):
            return 'mission done'
        if self.cfg.stop_on_collision and self.sim.collision:
            return 'collision'
        return ''

    def step(self):
        """Advance one simulator step and publish it; return its StepResult (None: finished)."""
        self.finished = self.finished or self.stop_reason()
        if self.finished:
            return None
        result = self.sim.step(*self.applied())
        self.steps += 1
        self.publish_step(result)
        return result

    def poll(self, wall: float) -> None:
        """Run lockstep phases until one has to wait (or the run is finished)."""
        for _ in range(50):  # bounded, so the node's executor gets back control
            if not self._advance(wall):
                return

    def _advance(self, wall: float) -> bool:
        if self.finished:
            return False
        if self.phase == 'start':
            self._clock(wall)
            self.controller.expect(tick_at_or_before(self.now_ns, self.period_ns), wall,
                                   self.cfg.startup_timeout)
            self.phase = 'controller'
            return True
        if self.phase == 'barriers':
            if not all([g.released(wall) for g in self.barriers.values()]):  # noqa: C419
                return False
            self._clock(wall)
            tick = tick_at_or_before(self.now_ns, self.period_ns)
            self.phase = 'step'
            if tick != self.last_tick:
                self.last_tick = tick
                self.controller.expect(tick, wall)
                self.phase = 'controller'
            return True
        if self.phase == 'controller':
            if not self.controller.released(wall):
                self._repeat_clock(wall)
                return False
            answered = self.controller.last >= tick_at_or_before(self.now_ns, self.period_ns)
            self.phase = 'step'
            if answered and self.announced.get(self.controller.last, False):
                self.command.expect(self.controller.last, wall)
                self.phase = 'cmd'
            return True
        if self.phase == 'cmd':
            if not self.command.released(wall):
                return False
            self.phase = 'step'
            return True
        return self._step_phase(wall)

    def _step_phase(self, wall: float) -> bool:
        result = self.step()
        if result is None:
            return False
        sweeps = [m.stamp_ns for m in result.messages if m.topic == self.lidar_topic]
        if sweeps:
            for gate in self.barriers.values():  # a node's first sweep may take long (start-up)
                first = None if gate.last >= 0 else min(self.cfg.startup_timeout,
                                                        10 * self.cfg.barrier_timeout)
                gate.expect(max(sweeps), wall, first)
        self.phase = 'barriers'
        return True

    def _clock(self, wall: float) -> None:
        self.publish_clock(self.now_ns)
        self.clock_wall = wall

    def _repeat_clock(self, wall: float) -> None:
        if wall - self.clock_wall >= self.cfg.republish_clock:
            self._clock(wall)

    def in_outage(self, stamp_ns: int) -> bool:
        """Tell whether ``stamp_ns`` falls in the configured odometry outage."""
        t = (stamp_ns - self.sim.start_ns) * 1e-9
        start, end = self.cfg.odometry_outage
        return start < end and start <= t < end

    def summary(self) -> dict:
        """Return the gates' counters and the run's facts as plain data."""
        return {'steps': self.steps, 'finished': self.finished,
                'sim_seconds': (self.now_ns - self.sim.start_ns) * 1e-9,
                'done_at': (None if self.done_ns is None
                            else (self.done_ns - self.sim.start_ns) * 1e-9),
                'gates': {g.name: g.summary() for g in
                          [self.controller, self.command, *self.barriers.values()]}}
