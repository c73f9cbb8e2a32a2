"""Vectorised ray casting of fans of rays against the terrain and the obstacles.

Both sensors cast *fans*: rays that share an origin ``o`` and lie in one plane spanned by a
unit ``forward`` vector a and a unit ``up`` vector k (a lidar column: the column's azimuth
and the sensor z axis; a camera column: the column's central ray and the image up axis).
A ray of in-plane elevation tangent tau is ``o + s (a + tau k)``, s >= 0.

Terrain: per fan the terrain's in-plane profile w(s) is sampled at distances s_k growing
geometrically (Eq. A: o + s a + w k lies on the ground). A ray hits the ground at the first
sample where the running maximum of w_k / s_k reaches tau (a monotone array, so one batched
``searchsorted`` finds it for all rays); the crossing is interpolated linearly between the
bracketing samples and refined with one secant step on the exact terrain height.
Obstacles: analytic ray-cylinder (tree trunks) and ray-sphere (canopies, rocks) tests, only
for the fan/obstacle pairs whose plane passes near the obstacle. The nearest hit wins.
"""

import functools
from typing import NamedTuple

import numpy as np

from piaug_nav.core.sim.world import ROCK, ROCK_SINK, TREE, World

MISS, GROUND, TRUNK, CANOPY, STONE = 0, 1, 2, 3, 4


class Fans(NamedTuple):
    """F fans of R rays: origins (F, 3), forward and up (F, 3), orthonormal; tau (R,) or (F, R)."""

    origins: np.ndarray
    forward: np.ndarray
    up: np.ndarray
    tau: np.ndarray


class Hits(NamedTuple):
    """Per ray (F, R): the nearest hit.

    distance (m, inf = miss), kind (MISS..STONE), obstacle index (-1 = none), unit direction
    (F, R, 3), hit point (F, R, 3) and unit surface normal (F, R, 3), all in the world frame.
    """

    distance: np.ndarray
    kind: np.ndarray
    index: np.ndarray
    direction: np.ndarray
    point: np.ndarray
    normal: np.ndarray


@functools.lru_cache(maxsize=8)
def sample_distances(max_range: float, first: float = 0.5, ratio: float = 0.05,
                     min_step: float = 0.25) -> np.ndarray:
    """Return the profile sample distances: steps of max(ratio * s, min_step) up to range."""
    out, s = [], first
    while s < max_range:
        out.append(s)
        s += max(ratio * s, min_step)
    out.append(max_range)
    return np.asarray(out)


def _terrain(world: World, fans: Fans, tau: np.ndarray, s: np.ndarray):
    """Return the bracket of each ray's first ground crossing.

    :return: s_lo, s_hi (along a), the ray's height above the profile there
        (g_lo > 0 >= g_hi) and whether the ray hits the ground at all; each (F, R)
    """
    # float32 is plenty for the profile (the exact refinement below is float64).
    (ox, oy, oz), (ax, ay, az), (kx, ky, kz) = (v.T[:, :, None].astype(np.float32)
                                                for v in fans[:3])
    s = s.astype(np.float32)
    ground = world.interpolate(world.heights, ox, oy)
    # Eq. A by fixed-point steps from "flat ground at the sensor's ground height".
    lift = oz + s * az
    w = (ground - lift) / kz
    for _ in range(2):  # contraction |grad h| |k_xy| / k_z: small unless steep and tilted
        z = world.interpolate(world.heights, ox + s * ax + w * kx, oy + s * ay + w * ky)
        w = (z - lift) / kz
    horizon = np.maximum.accumulate(np.clip(w / s, -50.0, 50.0), axis=1).astype(np.float64)
    nf, ns = horizon.shape
    rows = np.arange(nf)[:, None]
    offset = 200.0 * rows  # rows apart, so one sorted array holds every fan's profile
    idx = np.searchsorted((horizon + offset).ravel(), (np.clip(tau, -49.0, 49.0) + offset).ravel())
    idx = idx.reshape(tau.shape) - rows * ns
    hi = np.clip(idx, 1, ns - 1)
    # In-plane heights of the ray above the profile at the bracket ends (~ vertical, x k_z).
    g_lo = np.where(idx == 0, 1.0, (s[hi - 1] * tau - w[rows, hi - 1]) * kz)
    g_hi = (s[hi] * tau - w[rows, hi]) * kz
    s = s.astype(np.float64)
    return np.where(idx == 0, 0.0, s[hi - 1]), s[hi], g_lo, g_hi, idx < ns


def _refine(world: World, o: np.ndarray, d: np.ndarray, t_lo: np.ndarray,
            t_hi: np.ndarray, r_lo: np.ndarray, r_hi: np.ndarray, iterations: int = 3):
    """Regula falsi on the exact height of each ray above the ground inside its bracket.

    :return: range (N,) and the terrain height gradient (gx, gy) at the hit
    """
    r_lo, r_hi = np.maximum(r_lo, 1e-6), np.minimum(r_hi, 0.0)
    for _ in range(iterations):
        t_mid = t_lo + (t_hi - t_lo) * r_lo / (r_lo - r_hi - 1e-12)
        p = o + t_mid[:, None] * d
        r_mid = p[:, 2] - world.interpolate(world.heights, p[:, 0], p[:, 1])
        above = r_mid > 0
        t_lo, r_lo = np.where(above, t_mid, t_lo), np.where(above, r_mid, r_lo)
        t_hi, r_hi = np.where(above, t_hi, t_mid), np.where(above, r_hi, r_mid)
    t = t_lo + (t_hi - t_lo) * r_lo / (r_lo - r_hi - 1e-12)
    p = o + t[:, None] * d
    _, gx, gy = world.height_and_gradient(p[:, 0], p[:, 1])
    return t, gx, gy


def _obstacles(world: World, fans: Fans, d: np.ndarray, max_range: float, best: np.ndarray,
               kind: np.ndarray, index: np.ndarray, normal: np.ndarray) -> None:
    """Intersect obstacles with the rays of fans whose plane passes near them (in place)."""
    o = fans.origins
    ob = world.obstacles
    centre = o.mean(axis=0)
    spread = np.linalg.norm(o - centre, axis=1).max()
    near_sensor = np.hypot(ob.x - centre[0], ob.y - centre[1]) < max_range + spread + 10.0
    plane_n = np.cross(fans.forward, fans.up)
    plane_n /= np.linalg.norm(plane_n, axis=1, keepdims=True)
    found = []
    for code in (TRUNK, CANOPY, STONE):
        ids = np.nonzero(near_sensor & (ob.kind == (ROCK if code == STONE else TREE)))[0]
        if len(ids) == 0:
            continue
        if code == TRUNK:  # a vertical segment from 1 m below the ground to the trunk top
            c = np.stack([ob.x[ids], ob.y[ids], ob.z[ids] - 1.0], axis=1)
            rad, rise = ob.radius[ids], ob.height[ids] + 1.0
        else:
            z = ob.z[ids] + (ob.height[ids] if code == CANOPY else -ROCK_SINK * ob.radius[ids])
            c = np.stack([ob.x[ids], ob.y[ids], z], axis=1)
            rad, rise = (ob.canopy[ids] if code == CANOPY else ob.radius[ids]), 0.0
        rx, ry, rz = c[:, 0] - o[:, :1], c[:, 1] - o[:, 1:2], c[:, 2] - o[:, 2:]  # (F, N)
        d0 = rx * plane_n[:, :1] + ry * plane_n[:, 1:2] + rz * plane_n[:, 2:]
        d1 = d0 + rise * plane_n[:, 2:]
        near = (np.minimum(d0, d1) <= rad) & (np.maximum(d0, d1) >= -rad)
        near &= rx * fans.forward[:, :1] + ry * fans.forward[:, 1:2] > -rad - 1.0
        f, n = np.nonzero(near)
        if len(f) == 0:
            continue
        n = ids[n]
        if code == TRUNK:
            t, nrm = _cylinder(o[f][:, None, :], d[f], ob, n)
        else:
            t, nrm = _sphere(o[f][:, None, :], d[f], c[np.searchsorted(ids, n)][:, None, :],
                             rad[np.searchsorted(ids, n)][:, None])
        found.append((t, nrm, f, n, np.full(len(f), code, dtype=np.int8)))
    if found:
        _keep_nearest(*(np.concatenate(parts) for parts in zip(*found)),
                      best, kind, index, normal)


def _cylinder(o: np.ndarray, d: np.ndarray, ob, n: np.ndarray):
    c = np.stack([ob.x[n], ob.y[n]], axis=1)[:, None, :]
    r = ob.radius[n][:, None]
    oc = o[..., :2] - c
    a2 = np.maximum((d[..., :2] ** 2).sum(-1), 1e-12)
    b = (oc * d[..., :2]).sum(-1)
    disc = b * b - a2 * ((oc ** 2).sum(-1) - r * r)
    t = (-b - np.sqrt(np.maximum(disc, 0.0))) / a2
    z = o[..., 2] + t * d[..., 2]
    ok = (disc >= 0) & (t > 0) & (z >= ob.z[n][:, None] - 1.0)
    ok &= z <= (ob.z[n] + ob.height[n])[:, None]
    nrm = np.concatenate([(oc + t[..., None] * d[..., :2]) / r[..., None],
                          np.zeros(t.shape + (1,))], axis=-1)
    return np.where(ok, t, np.inf), nrm


def _sphere(o: np.ndarray, d: np.ndarray, centre: np.ndarray, r: np.ndarray):
    oc = o - centre
    b = (oc * d).sum(-1)
    disc = b * b - ((oc ** 2).sum(-1) - r * r)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    ok = (disc >= 0) & (t > 0)
    nrm = (oc + t[..., None] * d) / r[..., None]
    return np.where(ok, t, np.inf), nrm


def _keep_nearest(t, nrm, f, n, code, best, kind, index, normal) -> None:
    """Scatter the nearest of possibly several candidate hits per ray into the outputs."""
    nr = best.shape[1]
    ray = (f[:, None] * nr + np.arange(nr)).ravel()
    t = t.ravel()
    hit = np.isfinite(t)
    ray, t, nrm = ray[hit], t[hit], nrm.reshape(-1, 3)[hit]
    obj = np.repeat(n, nr)[hit]
    code = np.repeat(code, nr)[hit]
    order = np.lexsort((t, ray))
    ray, first = np.unique(ray[order], return_index=True)
    pick = order[first]
    closer = t[pick] < best.reshape(-1)[ray]
    ray, pick = ray[closer], pick[closer]
    best.reshape(-1)[ray] = t[pick]
    kind.reshape(-1)[ray] = code[pick]
    index.reshape(-1)[ray] = obj[pick]
    normal.reshape(-1, 3)[ray] = nrm[pick]


def cast(world: World, fans: Fans, max_range: float, ratio: float = 0.08) -> Hits:
    """Cast every ray of ``fans``; return the nearest hit of each (see module doc).

    :param ratio: profile sample spacing as a fraction of the distance
    """
    nf = len(fans.origins)
    tau = np.broadcast_to(fans.tau, (nf, np.shape(fans.tau)[-1]))
    norm = np.sqrt(1.0 + tau * tau)  # forward and up are orthonormal
    d = (fans.forward[:, None, :] + tau[..., None] * fans.up[:, None, :]) / norm[..., None]
    s_lo, s_hi, g_lo, g_hi, valid = _terrain(world, fans, tau,
                                             sample_distances(max_range, ratio=ratio))
    rows, cols = np.nonzero(valid)
    t_hit, gx, gy = _refine(world, fans.origins[rows], d[rows, cols],
                            s_lo[rows, cols] * norm[rows, cols],
                            s_hi[rows, cols] * norm[rows, cols], g_lo[rows, cols],
                            g_hi[rows, cols])
    best = np.full(tau.shape, np.inf)
    best[rows, cols] = np.where(t_hit <= max_range, t_hit, np.inf)
    kind = np.where(np.isfinite(best), GROUND, MISS).astype(np.int8)
    index = np.full(best.shape, -1, dtype=np.int32)
    normal = np.zeros(best.shape + (3,))
    normal[..., 2] = 1.0
    up = np.stack([-gx, -gy, np.ones_like(gx)], axis=1)
    normal[rows, cols] = up / np.linalg.norm(up, axis=1, keepdims=True)
    _obstacles(world, fans, d, max_range, best, kind, index, normal)
    point = fans.origins[:, None, :] + np.where(np.isfinite(best), best, 0.0)[..., None] * d
    return Hits(best, kind, index, d, point, normal)
