"""Paths for the data-collection driver: the figure-8 course and random drives.

A ``Path`` is a dense polyline with a target speed per point. ``figure8_course`` gives the
paper's figure-8 (Fig. 6) as lab-format waypoints spaced 10 m apart (Start, Goal 1..11,
Finish); the closed-loop experiment reuses it. Random drives are chains of straight and arc
primitives that stay inside the world and clear of obstacles.
"""

import math
from typing import NamedTuple, Sequence, Tuple

import numpy as np

from piaug_nav.core.sim.world import World
from piaug_nav.core.waypoints import Waypoints

STEP = 0.5  # m between path points
PACES = ((1.0, 3.0), (3.0, 5.0), (5.0, 7.0))  # balanced: low, medium, high speed bands
PACE_SHARE = (0.15, 0.3, 0.55)  # faster bands pass quicker: this evens the time in each
MAX_GRADE = 0.3  # steepest grade (rise over run) a slope-seeking driver picks on purpose
# The low profile (paper V-A training domain, <= 3 m/s): what a human collecting slow data
# does besides cruising: creeps with the pedal held near the CVT's engagement dead band
# (VehicleParams.throttle_engage), stops and starts again, turns tightly (radius 4-8 m, the
# Viking's lock is about 3.7 m) and seeks slopes and the least-driven surface.
LOW_SPEED = (0.5, 2.8)  # m/s, cruise targets
LOW_CREEP = 0.2  # share of primitives driven with the pedal held in LOW_CREEP_PEDAL
LOW_CREEP_PEDAL = (0.04, 0.25)  # held pedal: below, at and just above engagement (0.1)
LOW_TIGHT = 0.3  # share of tight primitives (on purpose, not only when boxed in)
LOW_STOP = (0.3, 1.0, 4.0)  # probability of a stop at a primitive's end, wait range s
LOW_SEEK = (0.45, 0.35)  # probability to seek the steepest / the least-driven surface


EDGE_MARGIN = 25.0  # m from the world's edge that drives (and random starts) keep
START_MARGIN = 10.0  # m beyond the flat disc where a random start may lie
START_CLEARANCE = 6.0  # m from the start to the nearest obstacle
START_TRIES = 500


def random_start(world: World, rng: np.random.Generator, flat_radius: float,
                 margin: float = EDGE_MARGIN) -> Tuple[float, float, float]:
    """Return a random clear start pose (x, y, yaw) outside the flat disc around the origin.

    Uniform over the world inside ``margin`` of its edge and beyond ``flat_radius +
    START_MARGIN`` from the origin, at least START_CLEARANCE from every obstacle, on ground
    no steeper than MAX_GRADE over +-2 m; the yaw is uniform. (0, 0, 0) when no draw of
    START_TRIES fits (a world that is all obstacles or cliffs).
    """
    ext = world.extent
    lo, hi = ext[:2] + margin, ext[2:] - margin
    for _ in range(START_TRIES):
        xy = rng.uniform(lo, hi)
        if np.hypot(*xy) < flat_radius + START_MARGIN:
            continue
        if world.obstacle_distance(xy[None])[0] < START_CLEARANCE:
            continue
        probe = xy + np.array([[-2.0, 0.0], [2.0, 0.0], [0.0, -2.0], [0.0, 2.0]])
        h = world.height_at(probe)
        if max(abs(h[1] - h[0]), abs(h[3] - h[2])) / 4.0 >= MAX_GRADE:
            continue
        return float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi))
    return 0.0, 0.0, 0.0


class Path(NamedTuple):
    """points (N, 2), target speed (N,) m/s, stop (N,) seconds to wait at a point (0 = none)."""

    points: np.ndarray
    speed: np.ndarray
    stop: np.ndarray


def figure8_course(radius: float = 10.0, spacing: float = 10.0,
                   centre: Sequence[float] = (0.0, 0.0), heading: float = 0.0,
                   goal_radius: float = 4.0, frame_id: str = 'odom') -> Waypoints:
    """Return the figure-8 waypoints: two tangent circles crossing at ``centre``.

    The course starts at the crossing heading ``heading``, goes once around the left circle
    (counter-clockwise), then once around the right one (clockwise), and finishes at the
    start. Waypoints are ``spacing`` apart (chord length), so radius 10 m and spacing 10 m
    give Start, Goal 1..11 and Finish (13 points) like the paper's Fig. 6.
    """
    if radius <= 0 or not 0 < spacing <= 2 * radius:
        raise ValueError('figure-8 needs radius > 0 and 0 < spacing <= 2 * radius')
    per_lobe = max(3, int(round(2 * math.pi / (2 * math.asin(spacing / (2 * radius))))))
    local = [(0.0, 0.0, 0.0)]
    for sign in (1.0, -1.0):  # left lobe centre (0, R), then right lobe centre (0, -R)
        for k in range(1, per_lobe + 1):
            phi = -sign * math.pi / 2 + sign * 2 * math.pi * k / per_lobe
            local.append((radius * math.cos(phi), sign * radius + radius * math.sin(phi),
                          phi + sign * math.pi / 2))
    c, s = math.cos(heading), math.sin(heading)
    xy = np.array([[centre[0] + c * x - s * y, centre[1] + s * x + c * y] for x, y, _ in local])
    yaw = np.array([math.remainder(h + heading, 2 * math.pi) for _, _, h in local])
    return Waypoints(positions=np.column_stack([xy, np.zeros(len(xy))]), yaw=yaw,
                     radius=np.full(len(xy), goal_radius), frame_id=frame_id)


def figure8_path(radius: float, speed: float, laps: int, lateral_accel: float = 3.0,
                 centre: Sequence[float] = (0.0, 0.0), heading: float = 0.0) -> Path:
    """Return the dense figure-8 the driver follows, ``laps`` times (curve-limited speed)."""
    n = int(math.ceil(2 * math.pi * radius / STEP))
    phi = 2 * math.pi * np.arange(n) / n
    left = np.column_stack([radius * np.sin(phi), radius - radius * np.cos(phi)])
    right = np.column_stack([radius * np.sin(phi), -radius + radius * np.cos(phi)])
    lap = np.concatenate([left, right])
    pts = np.concatenate([lap] * laps + [lap[:1]])
    c, s = math.cos(heading), math.sin(heading)
    pts = pts @ np.array([[c, s], [-s, c]]) + np.asarray(centre, dtype=float)
    v = min(speed, math.sqrt(lateral_accel * radius))
    return Path(pts, np.full(len(pts), v), np.zeros(len(pts)))


def _primitive(start: Tuple[float, float, float], length: float,
               curvature: float) -> np.ndarray:
    """Return (N, 3) points x, y, heading along a straight (curvature 0) or an arc."""
    x, y, h = start
    s = np.arange(1, max(2, int(length / STEP)) + 1) * STEP
    heading = h + curvature * s
    if abs(curvature) < 1e-9:
        px, py = x + s * math.cos(h), y + s * math.sin(h)
    else:
        px = x + (np.sin(heading) - math.sin(h)) / curvature
        py = y - (np.cos(heading) - math.cos(h)) / curvature
    return np.column_stack([px, py, heading])


class Primitive(NamedTuple):
    """What ``RouteGenerator.extend`` returns.

    Points (N, 3), target speed, stop seconds at the end (0 = none) and a held pedal (0 =
    speed control; > 0: open-loop creep at this pedal).
    """

    points: np.ndarray
    speed: float
    stop: float
    pedal: float


class RouteGenerator:
    """Random chains of primitives for the ``low`` and ``balanced`` profiles."""

    def __init__(self, world: World, profile: str, rng: np.random.Generator,
                 clearance: float) -> None:
        self.world, self.profile, self.rng, self.clearance = world, profile, rng, clearance
        ext = world.extent
        self.bounds = (ext[:2] + EDGE_MARGIN, ext[2:] - EDGE_MARGIN)
        self.pace = None
        self.driven = np.zeros(int(world.surface.max()) + 1 if world.surface.size else 1)

    def _pace(self) -> Tuple[float, float]:
        """Return (speed, lateral acceleration) the driver wants for the next primitive."""
        rng = self.rng
        if self.profile == 'low':
            return rng.uniform(*LOW_SPEED), 1.2
        if self.pace is None or rng.random() < 0.3:  # balanced: keep a pace band a while
            self.pace = PACES[int(rng.choice(len(PACES), p=PACE_SHARE))]
        return rng.uniform(*self.pace), rng.choice([3.0, 4.5, 6.0, 7.0])  # gentle to limit

    def _candidate(self, start, pace, tight: bool) -> Tuple[np.ndarray, float]:
        """Return a random straight or arc; ``tight``: short, sharp and slow (manoeuvring)."""
        rng = self.rng
        scale = 0.3 if tight else 1.0
        if rng.random() < 0.35:
            length, curvature = scale * rng.uniform(10.0, 40.0), 0.0
        elif tight and self.profile == 'low':  # on purpose: a full-lock-ish turn, up to 180 deg
            radius, angle = rng.uniform(4.0, 8.0), rng.uniform(0.8, 3.1)
            length, curvature = radius * angle, rng.choice([-1.0, 1.0]) / radius
        else:
            radius = rng.uniform(4.0, 10.0) if tight else rng.uniform(6.0, 35.0)
            angle = scale * rng.uniform(0.3, 2.5)
            length, curvature = radius * angle, rng.choice([-1.0, 1.0]) / radius
        speed = min(pace[0], 1.5 if tight else np.inf,
                    math.sqrt(pace[1] / max(abs(curvature), 1e-6)))
        return _primitive(start, length, curvature), float(speed)

    def _fits(self, pts: np.ndarray) -> float:
        """Clearance of a primitive and of 12 m straight on from its end (no dead ends)."""
        lo, hi = self.bounds
        end = pts[-1]
        ahead = end[:2] + np.outer(np.arange(1, 7) * 2.0, [math.cos(end[2]), math.sin(end[2])])
        xy = np.concatenate([pts[::4, :2], ahead])
        if (xy < lo).any() or (xy > hi).any():
            return -np.inf
        return float(self.world.obstacle_distance(xy).min())

    def _grade(self, pts: np.ndarray) -> float:
        """Mean |grade| along a primitive; 0 if it is steeper than a driver would try."""
        grade = np.abs(np.diff(self.world.height_at(pts[::4, :2]))) / (4 * STEP)
        if len(grade) == 0 or grade.max() >= MAX_GRADE:
            return 0.0
        return float(grade.mean())

    def _rarity(self, pts: np.ndarray) -> float:
        """Share of a primitive's points on the surface driven least so far."""
        ids = self.world.surface_at(pts[::2, :2])
        return float(np.mean(ids == int(np.argmin(self.driven))))

    def extend(self, start: Tuple[float, float, float]) -> Primitive:
        """Return the next :class:`Primitive` from ``start``.

        A primitive must keep ``clearance + 0.5 s * speed`` from every obstacle (the vehicle
        may slide off the path in a fast turn). Half of the time (``low``: LOW_SEEK[0]) the
        driver seeks slopes: of a few admissible candidates it takes the one with the steepest
        mean grade (so the data covers flat and sloped driving); the ``low`` driver otherwise
        often (LOW_SEEK[1]) takes the candidate most on the surface it has driven least.
        """
        rng, low = self.rng, self.profile == 'low'
        u = rng.random()
        seek = u < (LOW_SEEK[0] if low else 0.5)
        rare = low and not seek and u < LOW_SEEK[0] + LOW_SEEK[1]
        on_purpose = low and rng.random() < LOW_TIGHT
        pace = self._pace()
        best, best_score, valid = None, -np.inf, []
        for attempt in range(80):
            tight = on_purpose or attempt >= 40  # or nothing fits: manoeuvre slowly
            pts, speed = self._candidate(start, pace, tight)
            score = self._fits(pts) - 0.5 * speed
            if score > best_score:
                best, best_score = (pts, speed), score
            if score >= (0.5 if tight else 1.0) * self.clearance:
                valid.append((pts, speed))
                if not (seek or rare) or len(valid) == 6:
                    break
        if valid:
            if seek:
                best = valid[int(np.argmax([self._grade(p) for p, _ in valid]))]
            elif rare:
                best = valid[int(np.argmax([self._rarity(p) for p, _ in valid]))]
            else:
                best = valid[0]
        elif best_score == -np.inf:  # boxed in by the world's edge: turn towards the centre
            x, y, h = start
            turn = math.remainder(math.atan2(-y, -x) - h, 2 * math.pi)
            curvature = math.copysign(1.0 / 8.0, turn)
            best = (_primitive(start, 8.0 * max(abs(turn), 0.5), curvature), 2.0)
        pts, speed = best
        np.add.at(self.driven, self.world.surface_at(pts[:, :2]), 1.0)
        if low:
            stop = float(rng.uniform(*LOW_STOP[1:])) if rng.random() < LOW_STOP[0] else 0.0
            pedal = float(rng.uniform(*LOW_CREEP_PEDAL)) if rng.random() < LOW_CREEP else 0.0
            return Primitive(pts, min(speed, 1.0) if pedal else speed, stop, pedal)
        stop = float(rng.uniform(2.0, 5.0)) if rng.random() < 0.08 else 0.0
        return Primitive(pts, speed, stop, 0.0)
