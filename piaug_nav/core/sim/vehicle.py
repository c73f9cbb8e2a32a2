"""The truth vehicle model: a dynamic single-track model on 3-D terrain (not the KBM).

State (9), all floats: ``[x, y, yaw, vx, vy, r, delta, pedal, fx]``
  x, y    world position of the vehicle origin (rear-axle centre, conventions.md), m
  yaw     heading, rad; vx, vy: velocity of the centre of gravity in the body frame, m/s
  r       yaw rate about the body z axis, rad/s; delta: front wheel angle, rad
  pedal   throttle actuator position after its lag (the delay is a buffer outside the state)
  fx      longitudinal specific force seen by the suspension (lagged), m/s^2
Inputs held over a step: the delayed throttle command, the target wheel angle, the human's
brake pedal (data collection only: the drive-by-wire /cmd has no brake) and a
``Contact`` (pitch, roll, friction and rolling resistance under each axle), sampled from the
terrain at the start of every step (semi-implicit in the terrain; RK4 in the state).

Forces (Eq. numbers refer to docs/simulator.md): per-axle loads with longitudinal transfer
(Eq. S1), drive force from a power-limited CVT engine with engine braking (S2), rolling
resistance and aerodynamic drag (S3), Pacejka lateral forces on the slip angle (S4) reduced by
the friction ellipse when the axle also transmits drive force (S5), gravity along the slope
(S6) and the rigid-body equations in the rotating body frame (S7). Steering: first-order
servo with a rate limit (S8). Throttle: dead time then first-order lag (S9).
"""

import math
from typing import List, NamedTuple

from piaug_nav.core.sim.config import VehicleParams

G = 9.81
STATE_SIZE = 9
X, Y, YAW, VX, VY, R, DELTA, PEDAL, FX = range(STATE_SIZE)


class Contact(NamedTuple):
    """The ground under the vehicle: origin height, nose-up pitch, roll, per-axle surface."""

    z: float
    pitch_up: float  # rad, nose up positive (the KBM's theta; REP 103 pitch = -pitch_up)
    roll: float  # rad, REP 103 (left side up positive)
    mu_front: float
    mu_rear: float
    crr_front: float
    crr_rear: float
    surface_front: int
    surface_rear: int


class Forces(NamedTuple):
    """Diagnostics of one evaluation (for sensors and ground truth)."""

    fx_body: float  # N, total non-gravity force along body x
    fy_body: float  # N, along body y
    normal: float  # N, total normal load
    load_front: float
    load_rear: float
    slip_front: float  # rad
    slip_rear: float
    drive_front: float  # N, longitudinal force demanded at the front axle
    drive_rear: float
    yaw_accel: float  # rad/s^2


def flat_contact(mu: float = 0.7, crr: float = 0.05, pitch_up: float = 0.0,
                 roll: float = 0.0) -> Contact:
    """Return a uniform contact (tests and the dynamics-only benchmark)."""
    return Contact(0.0, pitch_up, roll, mu, mu, crr, crr, 0, 0)


class TruthModel:
    """Continuous dynamics f(state, u) and its RK4 step (see the module docstring)."""

    def __init__(self, params: VehicleParams = VehicleParams()) -> None:
        self.params = params

    def evaluate(self, s: List[float], throttle: float, delta_target: float,
                 c: Contact, brake: float = 0.0) -> tuple:
        """Return (state derivative (9,), Forces) at state ``s``.

        :param brake: the human's brake pedal in [0, 1] (the drive-by-wire has none)
        """
        p = self.params
        m, wb, b = p.mass, p.wheelbase, p.cg_to_rear
        a = wb - b
        vx, vy, r, delta, pedal, fx_lag = s[VX], s[VY], s[R], s[DELTA], s[PEDAL], s[FX]
        # S8, S9: actuators.
        d_delta = min(max((delta_target - delta) / p.steer_lag, -p.steer_rate), p.steer_rate)
        d_pedal = (throttle - pedal) / p.throttle_lag
        # S6: gravity in the body frame (REP 103 pitch beta = -pitch_up).
        cb, sb = math.cos(c.pitch_up), math.sin(c.pitch_up)
        cr, sr = math.cos(c.roll), math.sin(c.roll)
        gx, gy = -G * sb, -G * cb * sr
        normal = m * G * cb * cr
        # S1: loads with longitudinal transfer by the lagged specific force.
        load_f = max(normal * b / wb - m * p.cg_height * fx_lag / wb, 0.02 * normal)
        load_r = max(normal - load_f, 0.02 * normal)
        # S2: engine (power limited, with a traction-side cap) and engine braking.
        engaged = max(0.0, (pedal - p.throttle_engage) / (1.0 - p.throttle_engage))
        engine = engaged * min(p.max_drive_force, p.max_power / max(abs(vx), 0.5))
        drive = engine - p.engine_brake * vx
        # S3: rolling resistance and brakes oppose the rolling direction (smooth sign at rest).
        roll_dir = math.tanh(vx / p.rolling_sign_speed)
        brake_force = brake * p.max_brake_force
        resist_f = (c.crr_front * load_f + p.front_brake_split * brake_force) * roll_dir
        resist_r = (c.crr_rear * load_r + (1.0 - p.front_brake_split) * brake_force) * roll_dir
        fxf = p.front_drive_split * drive - resist_f
        fxr = (1.0 - p.front_drive_split) * drive - resist_r
        # S4: slip angles in each wheel's frame.
        cd, sd = math.cos(delta), math.sin(delta)
        vyf = vy + a * r
        uf, wf = vx * cd + vyf * sd, -vx * sd + vyf * cd
        alpha_f = math.atan(wf / max(abs(uf), p.slip_min_speed))
        alpha_r = math.atan((vy - b * r) / max(abs(vx), p.slip_min_speed))
        # S5: friction ellipse per axle.
        fxf, fyf = self._axle(fxf, alpha_f, c.mu_front, load_f, p.cornering_stiffness_front)
        fxr, fyr = self._axle(fxr, alpha_r, c.mu_rear, load_r, p.cornering_stiffness_rear)
        aero = 0.5 * p.air_density * p.drag_area * vx * abs(vx)
        # S7: rigid body in the rotating body frame.
        fx_body = fxf * cd - fyf * sd + fxr - aero
        fy_body = fxf * sd + fyf * cd + fyr
        yaw_accel = (a * (fxf * sd + fyf * cd) - b * fyr) / p.yaw_inertia
        d_vx = fx_body / m + gx + r * vy
        d_vy = fy_body / m + gy - r * vx
        # The origin (rear axle) moves with the body: v_o = (vx, vy - b r) in the tilted frame.
        vox, voy = vx, vy - b * r
        hx = cb * vox - sb * sr * voy  # horizontal components of R_y(beta) R_x(roll) v_o
        hy = cr * voy
        cy, sy = math.cos(s[YAW]), math.sin(s[YAW])
        deriv = [cy * hx - sy * hy, sy * hx + cy * hy, r * cr / cb, d_vx, d_vy, yaw_accel,
                 d_delta, d_pedal, (fx_body / m - fx_lag) / p.pitch_lag]
        forces = Forces(fx_body, fy_body, normal, load_f, load_r, alpha_f, alpha_r, fxf, fxr,
                        yaw_accel)
        return deriv, forces

    def _axle(self, fx: float, alpha: float, mu: float, load: float, stiffness: float):
        """Return (Fx, Fy) of an axle: Pacejka lateral force inside the friction ellipse.

        D = mu Fz and B C D = stiffness Fz (cornering stiffness per unit load), so B = k/(C mu).
        """
        p = self.params
        f_max = mu * load
        fx = min(max(fx, -0.99 * f_max), 0.99 * f_max)
        ba = stiffness / (p.pacejka_c * mu) * alpha
        lateral = math.sin(p.pacejka_c * math.atan(ba - p.pacejka_e * (ba - math.atan(ba))))
        return fx, -f_max * lateral * math.sqrt(1.0 - (fx / f_max) ** 2)

    def step(self, s: List[float], throttle: float, delta_target: float, c: Contact,
             dt: float, brake: float = 0.0) -> List[float]:
        """Advance ``s`` by ``dt`` with the classical fourth-order Runge-Kutta method."""
        k1, _ = self.evaluate(s, throttle, delta_target, c, brake)
        k2, _ = self.evaluate([x + 0.5 * dt * k for x, k in zip(s, k1)], throttle,
                              delta_target, c, brake)
        k3, _ = self.evaluate([x + 0.5 * dt * k for x, k in zip(s, k2)], throttle,
                              delta_target, c, brake)
        k4, _ = self.evaluate([x + dt * k for x, k in zip(s, k3)], throttle, delta_target, c,
                              brake)
        return [x + dt / 6.0 * (q1 + 2.0 * q2 + 2.0 * q3 + q4)
                for x, q1, q2, q3, q4 in zip(s, k1, k2, k3, k4)]
