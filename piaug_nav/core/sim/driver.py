"""A human-like data-collection driver: pure pursuit along a path with a speed profile.

Steering is pure pursuit (lookahead grows with speed); the throttle is a feed-forward plus a
PI speed loop that looks ahead to slow down for curves and stops; the human also has a brake
pedal for overspeed and stops (the drive-by-wire /cmd has none, so braking appears only in
the ground truth). Ornstein-Uhlenbeck noise on throttle and steer makes the inputs human.
Profiles (DriverConfig.profile): ``low`` (the paper's training domain, <= 3 m/s: 0.5-2.8 m/s
targets, frequent stops and standing starts, creeping with the pedal held around the CVT's
engagement threshold, tight turns, slope- and surface-seeking; see ``course.LOW_*``),
``balanced`` (1-7 m/s, gentle to friction-limit turns, wherever the route leads: flat and
sloped ground) and ``figure8`` (the paper's course, at most ``figure8_speed``).
"""

import math
from typing import Tuple

import numpy as np

from piaug_nav.core.sim.config import DriverConfig, VehicleParams
from piaug_nav.core.sim.course import figure8_path, RouteGenerator, STEP
from piaug_nav.core.sim.kinematics import Snapshot
from piaug_nav.core.sim.world import World

DECEL = 0.6  # m/s^2 a driver plans to slow down with (about the coast-down)
PREVIEW = 60  # path points (30 m) searched for the speed limit ahead
LOST = 4.0  # m off the path at which the driver gives up the old line
OVERSPEED = 1.2  # m/s above the target before the driver brakes
STUCK = 5.0  # s without moving (while wanting to) before the driver tries another line


class OrnsteinUhlenbeck:
    """x' = -x / tau + noise, stationary std ``sigma``."""

    def __init__(self, sigma: float, tau: float, rng: np.random.Generator) -> None:
        self.sigma, self.tau, self.rng, self.x = sigma, tau, rng, 0.0

    def sample(self, dt: float) -> float:
        """Advance by ``dt`` and return the value."""
        a = math.exp(-dt / self.tau)
        self.x = a * self.x + self.sigma * math.sqrt(1 - a * a) * self.rng.standard_normal()
        return self.x


class Driver:
    """Drives the simulator: ``act(snapshot) -> (throttle, steer, brake)`` each period."""

    def __init__(self, config: DriverConfig, world: World, params: VehicleParams,
                 rng: np.random.Generator, dt: float,
                 start: Tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.config, self.params, self.dt = config, params, dt
        self.throttle_noise = OrnsteinUhlenbeck(config.throttle_noise, config.noise_time, rng)
        self.steer_noise = OrnsteinUhlenbeck(config.steer_noise, config.noise_time, rng)
        self.integral, self.index, self.waiting, self.recoveries = 0.0, 0, 0.0, 0
        self.stuck = 0.0  # seconds without progress although the driver wants to move
        if config.profile == 'figure8':
            path = figure8_path(10.0, config.figure8_speed, laps=200)
            self.points, self.speed, self.stop = (np.array(a) for a in path)
            self.pedal = np.zeros(len(self.points))
            self.routes = None
        else:
            self.routes = RouteGenerator(world, config.profile, rng, config.obstacle_clearance)
            self.points = np.array([start[:2]], dtype=float)
            self.speed, self.stop, self.pedal = np.zeros(1), np.zeros(1), np.zeros(1)
            self.end = tuple(float(v) for v in start)

    def _extend(self) -> None:
        while self.routes is not None and (len(self.points) - self.index) * STEP < 80.0:
            pts, v, stop, pedal = self.routes.extend(self.end)
            self.end = tuple(float(c) for c in pts[-1])
            stops = np.zeros(len(pts))
            stops[-1] = stop
            self.points = np.concatenate([self.points, pts[:, :2]])
            self.speed = np.concatenate([self.speed, np.full(len(pts), v)])
            self.stop = np.concatenate([self.stop, stops])
            self.pedal = np.concatenate([self.pedal, np.full(len(pts), pedal)])
            if self.index == 0:  # the start point takes the first primitive's speed
                self.speed[0], self.pedal[0] = self.speed[1], self.pedal[1]

    def _recover(self, x: float, y: float, yaw: float) -> None:
        """Off the path (slid wide) or stuck (a muddy slope): a human picks a new line."""
        self.recoveries += 1
        self.stuck = 0.0
        if self.routes is None:  # the course is fixed: find the nearest point of it again
            lap = self.points[self.index:self.index + 400]
            self.index += int(np.argmin(np.hypot(lap[:, 0] - x, lap[:, 1] - y)))
            return
        self.points, self.speed = np.array([[x, y]]), self.speed[self.index:self.index + 1]
        self.pedal = np.zeros(1)
        self.stop, self.index, self.end = np.zeros(1), 0, (x, y, yaw)
        self._extend()

    def act(self, snap: Snapshot) -> Tuple[float, float, float]:
        """Return (throttle, steer, brake) for the next control period."""
        self._extend()
        x, y, yaw = snap.position[0], snap.position[1], snap.euler[2]
        v = float(snap.linear[0])
        window = self.points[self.index:self.index + 80]
        gap = np.hypot(window[:, 0] - x, window[:, 1] - y)
        self.index += int(np.argmin(gap))
        if gap.min() > LOST or self.stuck > STUCK:
            self._recover(x, y, yaw)
        steer = self._steer(x, y, yaw, v) + self.steer_noise.sample(self.dt)
        target = self._target_speed(v)
        self.stuck = self.stuck + self.dt if target > 0.5 and abs(v) < 0.2 else 0.0
        throttle, brake = self._pedals(target, v, float(self.pedal[self.index]))
        throttle += self.throttle_noise.sample(self.dt)
        return min(max(throttle, 0.0), 1.0), min(max(steer, -1.0), 1.0), brake

    def _steer(self, x: float, y: float, yaw: float, v: float) -> float:
        c = self.config
        ahead = max(c.lookahead_min, abs(v) * c.lookahead_time)
        j = min(self.index + int(ahead / STEP), len(self.points) - 1)
        dx, dy = self.points[j, 0] - x, self.points[j, 1] - y
        lx = math.cos(yaw) * dx + math.sin(yaw) * dy
        ly = -math.sin(yaw) * dx + math.cos(yaw) * dy
        curvature = 2.0 * ly / max(lx * lx + ly * ly, 1e-6)
        delta = math.atan(curvature * self.params.wheelbase)
        return delta / self.params.steer_gain

    def _target_speed(self, v: float) -> float:
        i = self.index
        if self.waiting > 0:
            self.waiting -= self.dt
            return 0.0
        stops = np.nonzero(self.stop[i:i + 4])[0]
        if len(stops) and abs(v) < 0.3:  # arrived at a stop: wait there
            self.waiting = float(self.stop[i + stops[0]])
            self.stop[i + stops[0]] = 0.0
            return 0.0
        ahead = np.where(self.stop[i:i + PREVIEW] > 0, 0.0, self.speed[i:i + PREVIEW])
        distance = np.arange(len(ahead)) * STEP
        return float(np.min(np.sqrt(ahead ** 2 + 2 * DECEL * distance)))

    def _pedals(self, target: float, v: float, held: float = 0.0) -> Tuple[float, float]:
        c = self.config
        error = target - v
        self.integral = min(max(self.integral + error * self.dt, -6.0), 6.0)
        if target < 0.05 and abs(v) < 0.5:  # hold the vehicle at a stop
            self.integral = 0.0
            return 0.0, 0.6
        if held > 0 and target > 0.05:  # creeping: the pedal held open-loop (low profile)
            self.integral = 0.0
            if v > target + OVERSPEED or v < -0.5:  # rolling away (downhill, back): brake
                return 0.0, 0.4
            return held, 0.0
        feed_forward = 0.12 + 0.05 * target if target > 0.05 else 0.0
        throttle = feed_forward + c.speed_gain * error + c.speed_integral * self.integral
        brake = min(max(0.2 * (-error - OVERSPEED), 0.0), 1.0)  # coast first, then brake
        return (0.0 if brake > 0 else throttle), brake
