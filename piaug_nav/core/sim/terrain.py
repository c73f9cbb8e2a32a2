"""Procedural generation of the world's layers (used by ``World.generate``; seeded).

Hills are band-limited spectral noise, masked so that part of the area is flat, then scaled so
the steepest hill slope is ``max_slope``; small bumps are added on top. Surface patches are
the arg-max of smooth random fields (mud prefers low ground). Trees grow in groves and alone;
rocks are scattered; none lie within ``clear_radius`` of the origin.
"""

import math
from typing import Callable, Tuple

import numpy as np
import scipy.fft

from piaug_nav.core.sim.config import SURFACES, WorldConfig


def band_noise(rng: np.random.Generator, n: int, resolution: float,
               wavelengths: Tuple[float, float], exponent: float = 3.0) -> np.ndarray:
    """Return an (n, n) zero-mean, unit-std field with its power in a wavelength band."""
    m = scipy.fft.next_fast_len(n, real=True)
    white = rng.standard_normal((m, m))
    k = np.hypot(*np.meshgrid(np.fft.rfftfreq(m, resolution), np.fft.fftfreq(m, resolution)))
    lo, hi = 1.0 / max(wavelengths), 1.0 / min(wavelengths)
    with np.errstate(divide='ignore'):
        amplitude = np.where(k > 0, k, np.inf) ** (-exponent / 2)
    amplitude *= np.exp(-(k / hi) ** 2) * (1.0 - np.exp(-(k / lo) ** 2))
    field = scipy.fft.irfft2(scipy.fft.rfft2(white) * amplitude, s=(m, m))[:n, :n]
    std = field.std()
    return (field - field.mean()) / (std if std > 0 else 1.0)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def heights(rng: np.random.Generator, n: int, config: WorldConfig,
            origin: np.ndarray) -> np.ndarray:
    """Return the (n, n) float32 height grid; the origin is at height 0.

    The hills are scaled so that 99.5 % of their slopes are below ``max_slope``; the mask that
    keeps part of the area flat only lowers slopes (up to its own gentle transition).
    """
    res = config.resolution
    hills = band_noise(rng, n, res, config.hill_wavelength)
    slope = np.hypot(*np.gradient(hills, res))
    hills *= math.tan(config.max_slope) / max(float(np.percentile(slope, 99.5)), 1e-12)
    coarse = max(1, int(round(4.0 / res)))  # the mask varies over hundreds of metres
    wide = band_noise(rng, -(-n // coarse), res * coarse,
                      (2 * max(config.hill_wavelength), 4 * config.size), exponent=2.0)
    wide = np.repeat(np.repeat(wide, coarse, 0), coarse, 1)[:n, :n]
    threshold = np.quantile(wide, 1.0 - config.hilly_fraction) if config.hilly_fraction else 1e9
    mask = _smoothstep((wide - threshold) / 0.6 + 0.5)
    coords = np.arange(n) * res
    r = np.hypot(*np.meshgrid(origin[0] + coords, origin[1] + coords))
    mask *= _smoothstep((r - config.flat_radius) / 40.0)
    z = hills * _box_blur(mask, coarse)
    if config.roughness > 0:
        z += config.roughness * band_noise(rng, n, res, (0.5, 3.0), exponent=2.0)
    centre = n // 2
    return (z - z[centre, centre]).astype(np.float32)


def _box_blur(a: np.ndarray, width: int) -> np.ndarray:
    """Smooth the blocky upsampled mask (separable running mean of ``2 width + 1`` nodes)."""
    if width <= 1:
        return a
    kernel = np.ones(2 * width + 1) / (2 * width + 1)
    pad = np.pad(a, width, mode='edge')
    rows = np.apply_along_axis(lambda v: np.convolve(v, kernel, 'valid'), 1, pad)
    return np.apply_along_axis(lambda v: np.convolve(v, kernel, 'valid'), 0, rows)


def surfaces(rng: np.random.Generator, n: int, config: WorldConfig,
             z: np.ndarray) -> np.ndarray:
    """Return the (n, n) uint8 surface ids (arg-max of biased smooth fields)."""
    coarse = max(1, int(round(1.0 / config.resolution)))  # patches are tens of metres
    m = -(-n // coarse)
    band = (0.4 * config.patch_wavelength, 2.5 * config.patch_wavelength)
    fields = np.stack([band_noise(rng, m, config.resolution * coarse, band) for _ in SURFACES])
    low = z[::coarse, ::coarse]
    fields[SURFACES.index('mud')] -= (low - low.mean()) / (low.std() + 1e-9)
    flat = fields.reshape(len(SURFACES), -1)
    bias = np.zeros(len(SURFACES))
    share = np.asarray(config.surface_share, dtype=float) / sum(config.surface_share)
    for _ in range(30):  # fit the biases so each surface covers about its share
        counts = np.bincount(np.argmax(flat + bias[:, None], axis=0), minlength=len(SURFACES))
        bias += 0.5 * (share - counts / flat.shape[1])
    ids = np.argmax(fields + bias[:, None, None], axis=0).astype(np.uint8)
    return np.repeat(np.repeat(ids, coarse, 0), coarse, 1)[:n, :n]


def colors(rng: np.random.Generator, config: WorldConfig, surface: np.ndarray) -> np.ndarray:
    """Return the (n, n, 3) uint8 ground albedo: the surface colour with texture."""
    base = np.asarray(config.colors, dtype=np.float32).reshape(len(SURFACES), 3)[surface]
    n = surface.shape[0]
    texture = 1.0 + 0.12 * band_noise(rng, n, config.resolution, (0.5, 6.0), exponent=1.0)
    grain = 1.0 + 0.06 * rng.standard_normal((n, n, 3))
    return np.clip(base * texture[..., None] * grain, 0, 255).astype(np.uint8)


def _place(rng: np.random.Generator, candidates: np.ndarray, placed: list,
           config: WorldConfig, half: float) -> np.ndarray:
    keep = []
    for p in candidates:
        if np.hypot(*p) < config.clear_radius or np.abs(p).max() > half - 2.0:
            continue
        if any(np.hypot(*(p - q)) < config.min_spacing for q in placed):
            continue
        placed.append(p)
        keep.append(p)
    return np.array(keep).reshape(-1, 2)


def obstacles(rng: np.random.Generator, config: WorldConfig, origin: np.ndarray, n: int,
              height_at: Callable[[np.ndarray], np.ndarray]):
    """Return the obstacle arrays (kind, x, y, z, radius, height, canopy) of the world."""
    half = 0.5 * (n - 1) * config.resolution
    hectares = (2 * half) ** 2 / 1e4
    n_trees = int(round(config.trees_per_hectare * hectares))
    n_grove = int(round(config.tree_cluster_share * n_trees))
    n_groves = max(1, n_grove // 12)
    groves = rng.uniform(-half, half, (n_groves, 2))
    grove_trees = groves[rng.integers(0, n_groves, n_grove)] + rng.normal(0, 12.0, (n_grove, 2))
    lone = rng.uniform(-half, half, (n_trees - n_grove, 2))
    placed = []
    trees = _place(rng, np.concatenate([grove_trees, lone]), placed, config, half)
    rocks = _place(rng, rng.uniform(-half, half,
                                    (int(round(config.rocks_per_hectare * hectares)), 2)),
                   placed, config, half)
    nt, nr = len(trees), len(rocks)
    xy = np.concatenate([trees, rocks]).reshape(-1, 2)
    kind = np.concatenate([np.full(nt, 1), np.full(nr, 2)]).astype(np.int8)
    trunk = rng.uniform(0.15, 0.4, nt)
    rock_r = rng.uniform(0.3, 1.1, nr)
    radius = np.concatenate([trunk, rock_r])
    height = np.concatenate([rng.uniform(4.0, 9.0, nt), 0.7 * rock_r])
    tree_h = height[:nt]
    canopy = np.concatenate([np.minimum(rng.uniform(1.5, 3.0, nt), tree_h - 2.8), np.zeros(nr)])
    z = height_at(xy) if len(xy) else np.zeros(0)
    return kind, xy[:, 0], xy[:, 1], z, radius, height, canopy
