"""Where the vehicle is: terrain contact, 3-D pose and velocities, and a short pose history.

The body rests on the ground at its four wheel contact points (no suspension travel): pitch
from the front/rear height difference over the wheelbase, roll from the left/right difference
over the track, origin height from the rear axle (conventions.md: origin at the rear-axle
centre on the ground). Rotation R_wb = Rz(yaw) Ry(pitch) Rx(roll) (REP 103, ZYX).
"""

import math
from typing import NamedTuple, Sequence

import numpy as np

from piaug_nav.core.sim.config import VehicleParams
from piaug_nav.core.sim.vehicle import Contact, DELTA, R, VX, VY, YAW
from piaug_nav.core.sim.world import World


def sample_contact(world: World, params: VehicleParams, x: float, y: float,
                   yaw: float) -> Contact:
    """Return the ground under the four wheels of a vehicle at (x, y, yaw)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    half, wb = 0.5 * params.track, params.wheelbase
    fx, fy = x + wb * cy, y + wb * sy
    lx, ly = -sy * half, cy * half
    rl, s_rl = world.scalar_contact(x + lx, y + ly)
    rr, s_rr = world.scalar_contact(x - lx, y - ly)
    fl, s_fl = world.scalar_contact(fx + lx, fy + ly)
    fr, s_fr = world.scalar_contact(fx - lx, fy - ly)
    mu, crr = world.config.friction, world.config.rolling_resistance
    front, rear = 0.5 * (fl + fr), 0.5 * (rl + rr)
    return Contact(
        z=rear, pitch_up=math.atan2(front - rear, wb),
        roll=math.atan2(0.5 * (fl + rl) - 0.5 * (fr + rr), params.track),
        mu_front=0.5 * (mu[s_fl] + mu[s_fr]), mu_rear=0.5 * (mu[s_rl] + mu[s_rr]),
        crr_front=0.5 * (crr[s_fl] + crr[s_fr]), crr_rear=0.5 * (crr[s_rl] + crr[s_rr]),
        surface_front=s_fl, surface_rear=s_rl)


def rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Return R = Rz(yaw) Ry(pitch) Rx(roll) (body -> world), REP 103 angles."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Return the (x, y, z, w) quaternion of the REP 103 ZYX angles."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


class Snapshot(NamedTuple):
    """The vehicle at one instant, in the conventions of conventions.md."""

    stamp_ns: int
    position: np.ndarray  # (3,) vehicle origin, world
    euler: np.ndarray  # (3,) roll, pitch, yaw (REP 103)
    rotation: np.ndarray  # (3, 3) R_wb
    linear: np.ndarray  # (3,) origin velocity, body frame
    angular: np.ndarray  # (3,) body rates
    delta: float  # front wheel angle, rad
    state: tuple  # the raw 9-d model state
    contact: Contact


def snapshot(stamp_ns: int, state: Sequence[float], contact: Contact,
             euler_rates: Sequence[float], params: VehicleParams) -> Snapshot:
    """Return the Snapshot of a model state on its contact; euler_rates = (d roll, d pitch)."""
    roll, pitch, yaw = contact.roll, -contact.pitch_up, state[YAW]
    d_roll, d_pitch = euler_rates
    r = state[R]
    d_yaw = r * math.cos(roll) / math.cos(pitch)
    angular = np.array([d_roll - d_yaw * math.sin(pitch),
                        d_pitch * math.cos(roll) + d_yaw * math.cos(pitch) * math.sin(roll),
                        r])
    linear = np.array([state[VX], state[VY] - params.cg_to_rear * r, 0.0])
    position = np.array([state[0], state[1], contact.z])
    return Snapshot(stamp_ns, position, np.array([roll, pitch, yaw]),
                    rotation(roll, pitch, yaw), linear, angular, state[DELTA], tuple(state),
                    contact)


class PoseTrack:
    """Recent poses (at integration ticks) for sensors that sweep over time (the lidar)."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.times, self.positions, self.eulers = [], [], []

    def append(self, stamp_ns: int, position: np.ndarray, euler: np.ndarray) -> None:
        """Record a pose; the oldest ones beyond the capacity are dropped."""
        self.times.append(stamp_ns)
        self.positions.append(position)
        self.eulers.append(euler)
        if len(self.times) > self.capacity:
            del self.times[0], self.positions[0], self.eulers[0]

    def interpolate(self, stamps_ns: np.ndarray):
        """Return positions (N, 3) and rotations (N, 3, 3) at the given stamps (clamped)."""
        t = np.asarray(self.times, dtype=np.float64)
        q = np.asarray(stamps_ns, dtype=np.float64)
        pos = np.stack([np.interp(q, t, c) for c in np.asarray(self.positions).T], axis=1)
        e = np.asarray(self.eulers)
        e[:, 2] = np.unwrap(e[:, 2])
        roll, pitch, yaw = (np.interp(q, t, e[:, i]) for i in range(3))
        cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
        cy, sy = np.cos(yaw), np.sin(yaw)
        rot = np.stack([
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
            np.stack([-sp, cp * sr, cp * cr], -1)], axis=1)
        return pos, rot
