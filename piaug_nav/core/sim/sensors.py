"""Low-rate and proprioceptive sensor models: GPS/INS odometry, IMU, steering, wheel speeds.

Each model has ``topic``, ``period_ns`` and ``measure(snap, forces, rng) -> data``; the
simulator calls it at every multiple of the period with the vehicle's ``Snapshot`` at that
instant (and the model's ``Forces`` when ``needs_forces``). Noise comes from the ``rng``
the simulator keeps per sensor, so enabling one sensor never changes another's noise.
"""

import math

import numpy as np

from piaug_nav.core.msgtypes import OdometryData
from piaug_nav.core.rig import CameraConfig
from piaug_nav.core.sim.config import (ImuSimConfig, OdomSimConfig, SteerFeedbackConfig,
                                       VehicleParams, WheelRpmConfig)
from piaug_nav.core.sim.kinematics import quaternion, Snapshot
from piaug_nav.core.sim.messages import ImuData, SteerPosition, WheelRpm
from piaug_nav.core.sim.vehicle import Forces

TALON_TO_RAD = (30.0 / 415.0) * (-math.pi / 180.0)  # conventions.md


def period_ns(rate_hz: float) -> int:
    """Return the sampling period of a rate in integer nanoseconds."""
    return int(round(1e9 / rate_hz))


def talon_to_delta(position: np.ndarray) -> np.ndarray:
    """Return the wheel angle (rad) of Talon feedback units (conventions.md)."""
    return np.asarray(position) * TALON_TO_RAD


def delta_to_talon(delta: np.ndarray) -> np.ndarray:
    """Return the Talon feedback units of a wheel angle (rad)."""
    return np.asarray(delta) / TALON_TO_RAD


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _quat_multiply(q: np.ndarray, r: np.ndarray) -> np.ndarray:
    x1, y1, z1, w1 = q
    x2, y2, z2, w2 = r
    return np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])


class Odometry:
    """GPS/INS odometry of the vehicle origin; optional TartanDrive heading offset."""

    needs_forces = False

    def __init__(self, config: OdomSimConfig) -> None:
        self.config, self.topic = config, config.topic
        self.period_ns = period_ns(config.rate_hz)
        self.drift = np.zeros(3)

    def measure(self, snap: Snapshot, forces: Forces, rng: np.random.Generator) -> OdometryData:
        """Return the noisy odometry at ``snap`` (twist in the child frame)."""
        c = self.config
        decay = math.exp(-self.period_ns * 1e-9 / c.drift_time)
        self.drift = decay * self.drift + c.position_drift * math.sqrt(1 - decay ** 2) \
            * rng.standard_normal(3)
        position = snap.position + self.drift + c.position_noise * rng.standard_normal(3)
        roll, pitch, yaw = snap.euler + c.attitude_noise * rng.standard_normal(3)
        # conventions.md: R_wb = R_wc Rz(h), v_b = Rz(h)^T v_c, so R_wc = R_wb Rz(-h).
        h = c.heading_offset
        q = _quat_multiply(quaternion(roll, pitch, yaw), quaternion(0.0, 0.0, -h))
        to_child = _rz(h)
        linear = to_child @ (snap.linear + c.velocity_noise * rng.standard_normal(3))
        angular = to_child @ (snap.angular + c.rate_noise * rng.standard_normal(3))
        return OdometryData(snap.stamp_ns * 1e-9, position, q, linear, angular,
                            c.frame_id, c.child_frame_id)


class Imu:
    """Specific force and body rates at the camera (MultiSense) in vehicle-frame axes."""

    needs_forces = True

    def __init__(self, config: ImuSimConfig, params: VehicleParams, camera: CameraConfig,
                 rng: np.random.Generator) -> None:
        self.config, self.params, self.topic = config, params, config.topic
        self.period_ns = period_ns(config.rate_hz)
        self.lever = np.array([camera.x - params.cg_to_rear, camera.y,
                               camera.z - params.cg_height])
        self.accel_bias = config.accel_bias * rng.standard_normal(3)
        self.gyro_bias = config.gyro_bias * rng.standard_normal(3)

    def measure(self, snap: Snapshot, forces: Forces, rng: np.random.Generator) -> ImuData:
        """Return the IMU sample at ``snap``."""
        c, m = self.config, self.params.mass
        w = snap.angular
        at_cg = np.array([forces.fx_body, forces.fy_body, forces.normal]) / m
        spin = np.cross([0.0, 0.0, forces.yaw_accel], self.lever) \
            + np.cross(w, np.cross(w, self.lever))
        accel = at_cg + spin + self.accel_bias + c.accel_noise * rng.standard_normal(3)
        gyro = w + self.gyro_bias + c.gyro_noise * rng.standard_normal(3)
        return ImuData(quaternion(*snap.euler), gyro, accel, c.frame_id)


class SteerFeedback:
    """Talon SRX position feedback of the front wheel angle."""

    needs_forces = False

    def __init__(self, config: SteerFeedbackConfig) -> None:
        self.config, self.topic = config, config.topic
        self.period_ns = period_ns(config.rate_hz)

    def measure(self, snap: Snapshot, forces: Forces, rng: np.random.Generator) -> SteerPosition:
        """Return the Talon units of the wheel angle plus noise."""
        noise = self.config.noise * rng.standard_normal()
        return SteerPosition(float(delta_to_talon(snap.delta) + noise))


class WheelEncoders:
    """Racepak wheel speeds from each wheel's rolling speed, with a slip estimate."""

    needs_forces = True

    def __init__(self, config: WheelRpmConfig, params: VehicleParams) -> None:
        self.config, self.params, self.topic = config, params, config.topic
        self.period_ns = period_ns(config.rate_hz)

    def measure(self, snap: Snapshot, forces: Forces, rng: np.random.Generator) -> WheelRpm:
        """Return the four wheel speeds (rpm)."""
        p, c = self.params, self.config
        vx, vy, r = snap.linear[0], snap.linear[1], snap.angular[2]
        half = 0.5 * p.track
        cd, sd = math.cos(snap.delta), math.sin(snap.delta)
        speeds = []
        for x, y, drive, load in ((p.wheelbase, half, forces.drive_front, forces.load_front),
                                  (p.wheelbase, -half, forces.drive_front, forces.load_front),
                                  (0.0, half, forces.drive_rear, forces.load_rear),
                                  (0.0, -half, forces.drive_rear, forces.load_rear)):
            ux, uy = vx - r * y, vy + r * x
            rolling = ux * cd + uy * sd if x > 0 else ux
            slip = min(max(drive / (c.longitudinal_stiffness * load), -0.3), 1.0)
            speeds.append(rolling * (1.0 + slip) * 60.0 / (2 * math.pi * p.wheel_radius))
        noisy = np.asarray(speeds) + c.noise * rng.standard_normal(4)
        return WheelRpm(*(float(v) for v in noisy))
