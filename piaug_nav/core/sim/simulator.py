"""The simulator loop: truth dynamics at the integration rate, sensors at their own rates.

``Simulator.step(cmd)`` holds the drive-by-wire command for one control period (zero-order
hold, like the Viking's actuators), integrates the truth model tick by tick (RK4 at
``integration_dt``), and returns the messages whose stamps fall inside the period, as plain
data (``piaug_nav.core.sim.messages``): the applied /cmd at the period's start, then every sensor
sample. Stamps are integer nanoseconds from ``start_time``; a sensor of period P samples at
start + k P, k >= 1 (a lidar sweep is emitted when it completes, stamped at its start).
The ground truth of every tick is kept (``truth()``).
"""

import collections
import math
from typing import Dict, List, NamedTuple, Optional, Sequence

import numpy as np

from piaug_nav.core.sim import kinematics
from piaug_nav.core.sim.camera import Camera
from piaug_nav.core.sim.config import SimConfig
from piaug_nav.core.sim.lidar import Lidar
from piaug_nav.core.sim.messages import CmdData, Message
from piaug_nav.core.sim.sensors import Imu, Odometry, SteerFeedback, WheelEncoders
from piaug_nav.core.sim.vehicle import Contact, DELTA, PEDAL, STATE_SIZE, TruthModel, VX, VY
from piaug_nav.core.sim.world import World

TRUTH_FIELDS = ('t', 'x', 'y', 'z', 'roll', 'pitch', 'yaw', 'vx', 'vy', 'vz', 'wx', 'wy', 'wz',
                'delta', 'delta_target', 'throttle_cmd', 'steer_cmd', 'throttle_applied',
                'pedal', 'brake', 'vx_cg', 'vy_cg', 'mu_front', 'mu_rear', 'surface_front',
                'surface_rear', 'collision')
STREAMS = {'odom': 1, 'imu': 2, 'steer': 3, 'rpm': 4, 'lidar': 5, 'camera': 6, 'imu_bias': 7}
FOOTPRINT = ((0.0, 0.8), (1.05, 0.8), (2.1, 0.8), (2.8, 0.6))  # (x, radius) along the body


class StepResult(NamedTuple):
    """What one control period produced: the stamp at its end and the messages due."""

    stamp_ns: int
    messages: List[Message]


class Simulator:
    """The vehicle in its world with its sensors; see the module docstring."""

    def __init__(self, config: SimConfig = SimConfig(), world: Optional[World] = None,
                 start: Sequence[float] = (0.0, 0.0, 0.0), sensors: bool = True) -> None:
        self.config = config
        self.world = world if world is not None else World.from_config(config)
        self.model = TruthModel(config.vehicle)
        self.dt_ns = int(round(config.integration_dt * 1e9))
        self.ticks_per_step = int(round(1.0 / (config.control_rate_hz * config.integration_dt)))
        self.start_ns = int(round(config.start_time * 1e9))
        self.now_ns = self.start_ns
        self.state = [0.0] * STATE_SIZE
        self.state[0], self.state[1], self.state[2] = (float(v) for v in start)
        self.contact = self._contact(self.state)
        delay = int(round(config.vehicle.throttle_delay / config.integration_dt))
        self.delay = collections.deque([0.0] * delay)
        self.sensors = self._make_sensors() if sensors else []
        self.rngs = {name: np.random.default_rng(np.random.SeedSequence([config.seed, sid]))
                     for name, sid in STREAMS.items()}
        self.due = {name: self.start_ns + s.period_ns for name, s in self.sensors}
        self.track = kinematics.PoseTrack(capacity=4 * self._lidar_ticks() + 4)
        snap = self.snapshot()
        self.track.append(self.now_ns, snap.position, snap.euler)
        self.collision = False
        self.brake = 0.0
        self._truth: List[tuple] = []

    def _make_sensors(self):
        c = self.config
        imu_rng = np.random.default_rng(np.random.SeedSequence([c.seed, STREAMS['imu_bias']]))
        made = [('odom', c.odom.enabled, lambda: Odometry(c.odom)),
                ('imu', c.imu.enabled, lambda: Imu(c.imu, c.vehicle, c.camera_rig, imu_rng)),
                ('steer', c.steer_feedback.enabled, lambda: SteerFeedback(c.steer_feedback)),
                ('rpm', c.wheel_rpm.enabled, lambda: WheelEncoders(c.wheel_rpm, c.vehicle)),
                ('lidar', c.lidar.enabled, lambda: Lidar(c.lidar, c.lidar_rig, self.world)),
                ('camera', c.camera.enabled,
                 lambda: Camera(c.camera, c.camera_rig, self.world))]
        return [(name, make()) for name, enabled, make in made if enabled]

    def _lidar_ticks(self) -> int:
        return int(math.ceil(1.0 / (self.config.lidar_rig.rate_hz * self.config.integration_dt)))

    def _contact(self, s: Sequence[float]) -> Contact:
        return kinematics.sample_contact(self.world, self.config.vehicle, s[0], s[1], s[2])

    def snapshot(self) -> kinematics.Snapshot:
        """Return the vehicle's current Snapshot (what a driver or a node may observe)."""
        return kinematics.snapshot(self.now_ns, self.state, self.contact, (0.0, 0.0),
                                   self.config.vehicle)

    def step(self, throttle: float, steer: float, brake: float = 0.0) -> StepResult:
        """Apply (throttle, steer) for one control period; return the messages due in it.

        Commands are clipped to their ranges (the actuators saturate); ``brake`` is the human
        driver's pedal in [0, 1], never part of /cmd.
        """
        if not all(math.isfinite(v) for v in (throttle, steer, brake)):
            raise ValueError(f'non-finite command throttle={throttle} steer={steer}')
        throttle, steer = min(max(throttle, 0.0), 1.0), min(max(steer, -1.0), 1.0)
        self.brake = min(max(brake, 0.0), 1.0)
        p = self.config.vehicle
        delta_target = min(max(p.steer_gain * steer, -p.max_steer), p.max_steer)
        messages = [Message(self.config.cmd_topic, self.now_ns, CmdData(throttle, steer))]
        for _ in range(self.ticks_per_step):
            self._tick(throttle, steer, delta_target, messages)
        return StepResult(self.now_ns, messages)

    def _tick(self, throttle: float, steer: float, delta_target: float,
              messages: List[Message]) -> None:
        self.delay.append(throttle)
        applied = self.delay.popleft()
        s0, c0, t0 = self.state, self.contact, self.now_ns
        s1 = self.model.step(s0, applied, delta_target, c0, self.config.integration_dt,
                             self.brake)
        c1 = self._contact(s1)
        self.state, self.contact, self.now_ns = s1, c1, t0 + self.dt_ns
        rates = ((c1.roll - c0.roll) / self.config.integration_dt,
                 (c0.pitch_up - c1.pitch_up) / self.config.integration_dt)
        end = kinematics.snapshot(self.now_ns, s1, c1, rates, self.config.vehicle)
        self.track.append(self.now_ns, end.position, end.euler)
        if (self.now_ns - self.start_ns) // self.dt_ns % 10 == 0:
            self.collision = self._collides(end)
        self._log(end, delta_target, throttle, steer, applied)
        for name, sensor in self.sensors:
            while self.due[name] <= self.now_ns:
                stamp = self.due[name]
                self.due[name] += sensor.period_ns
                messages.append(self._measure(name, sensor, stamp, s0, c0, t0, end, rates,
                                              applied, delta_target))

    def _measure(self, name, sensor, stamp, s0, c0, t0, end, rates, applied, delta_target):
        rng = self.rngs[name]
        if name == 'lidar':
            start = stamp - sensor.period_ns
            return Message(sensor.topic, start, sensor.sweep(start, self.track, rng))
        if stamp == end.stamp_ns:
            snap = end
        else:  # between ticks (the 200 Hz IMU): interpolate the state and the contact
            f = (stamp - t0) / self.dt_ns
            s = [a + f * (b - a) for a, b in zip(s0, end.state)]
            c = c0._replace(z=c0.z + f * (end.contact.z - c0.z),
                            pitch_up=c0.pitch_up + f * (end.contact.pitch_up - c0.pitch_up),
                            roll=c0.roll + f * (end.contact.roll - c0.roll))
            snap = kinematics.snapshot(stamp, s, c, rates, self.config.vehicle)
        forces = None
        if sensor.needs_forces:
            _, forces = self.model.evaluate(list(snap.state), applied, delta_target,
                                            snap.contact, self.brake)
        if name == 'camera':
            return Message(sensor.topic, stamp, sensor.render(snap, rng))
        return Message(sensor.topic, stamp, sensor.measure(snap, forces, rng))

    def _collides(self, snap: kinematics.Snapshot) -> bool:
        yaw = snap.euler[2]
        centres = np.array([[snap.position[0] + x * math.cos(yaw),
                             snap.position[1] + x * math.sin(yaw)] for x, _ in FOOTPRINT])
        radii = np.array([r for _, r in FOOTPRINT])
        return bool((self.world.obstacle_distance(centres) < radii).any())

    def _log(self, snap, delta_target, throttle, steer, applied) -> None:
        s, c = snap.state, snap.contact
        self._truth.append((
            (snap.stamp_ns - self.start_ns) * 1e-9, *snap.position, *snap.euler,
            *snap.linear, *snap.angular, s[DELTA], delta_target, throttle, steer, applied,
            s[PEDAL], self.brake, s[VX], s[VY], c.mu_front, c.mu_rear, c.surface_front,
            c.surface_rear, float(self.collision)))

    def truth(self) -> Dict[str, np.ndarray]:
        """Return the ground truth of every tick so far: {field: (N,) array}, t from start."""
        rows = np.asarray(self._truth, dtype=np.float64).reshape(-1, len(TRUTH_FIELDS))
        return {name: rows[:, i] for i, name in enumerate(TRUTH_FIELDS)}
