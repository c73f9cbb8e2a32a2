"""Streams onto the dt grid (TARTANDRIVE.md §1.4), vectorised, on integer nanoseconds.

``align(stamps, values, grid, method, max_age)`` returns the values at the grid times and a
validity mask:
- ``hold``: the latest message at or before each grid time, valid if at most max_age old;
- ``lab``: the TartanDrive converter (``converter.py``): a message goes to the first grid
  slot at or after its stamp, a slot keeps the first message it gets, empty slots are
  forward filled; valid if the value used is at most max_age old;
- ``interpolate``: linear in time between the neighbours, valid if they are at most max_age
  apart (a grid time equal to a stamp needs no neighbour). Quaternion columns are
  sign-aligned first and renormalised after (``quaternions=``).
"""

from typing import Optional, Sequence, Tuple

import numpy as np

NS = 1_000_000_000


def grid_times(first_ns: Sequence[int], last_ns: Sequence[int], dt_ns: int) -> np.ndarray:
    """Return the grid: multiples of dt from the latest first stamp to the earliest last one."""
    start = -(-max(first_ns) // dt_ns) * dt_ns  # ceil to a multiple of dt
    end = min(last_ns)
    if end < start:
        return np.zeros(0, dtype=np.int64)
    return np.arange(start, end + 1, dt_ns, dtype=np.int64)


def sort_stream(stamps: np.ndarray, values: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Return the stream in stamp order (stable), duplicates of a stamp reduced to the first."""
    order = np.argsort(stamps, kind='stable')
    stamps, values = np.asarray(stamps, np.int64)[order], np.asarray(values)[order]
    keep = np.ones(len(stamps), dtype=bool)
    keep[1:] = stamps[1:] != stamps[:-1]
    return stamps[keep], values[keep]


def _hold(stamps, grid, max_age):
    idx = np.searchsorted(stamps, grid, side='right') - 1
    safe = np.maximum(idx, 0)
    valid = (idx >= 0) & (grid - stamps[safe] <= max_age)
    return safe, valid


def _lab(stamps, grid, max_age):
    slot = np.searchsorted(grid, stamps, side='left')  # first grid time >= stamp
    inside = slot < len(grid)
    slots, first = np.unique(slot[inside], return_index=True)  # first message per slot
    source = np.full(len(grid), -1, dtype=np.int64)
    source[slots] = np.flatnonzero(inside)[first]
    filled = np.maximum.accumulate(np.where(source >= 0, np.arange(len(grid)), -1))
    idx = np.where(filled >= 0, source[np.maximum(filled, 0)], -1)
    safe = np.maximum(idx, 0)
    valid = (idx >= 0) & (grid - stamps[safe] <= max_age)
    return safe, valid


def align(stamps: np.ndarray, values: np.ndarray, grid: np.ndarray, method: str,
          max_age_ns: int, quaternions: Optional[slice] = None) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return (values on the grid (N, ...) float64, valid (N,) bool) of one stream.

    :param stamps: (M,) int64 ns, sorted, unique (``sort_stream``)
    :param values: (M, ...) samples
    :param grid: (N,) int64 ns
    :param quaternions: columns (x, y, z, w) of a (M, D) value array to interpolate as a
        rotation (only ``interpolate`` needs it)
    """
    values = np.asarray(values, dtype=np.float64)
    n = len(grid)
    if len(stamps) == 0:
        return np.zeros((n,) + values.shape[1:]), np.zeros(n, dtype=bool)
    if method == 'hold':
        idx, valid = _hold(stamps, grid, max_age_ns)
        return values[idx], valid
    if method == 'lab':
        idx, valid = _lab(stamps, grid, max_age_ns)
        return values[idx], valid
    if method != 'interpolate':
        raise ValueError(f'unknown alignment method {method!r}')
    left = np.searchsorted(stamps, grid, side='right') - 1
    right = np.minimum(left + 1, len(stamps) - 1)
    lo, hi = np.maximum(left, 0), right
    exact = (left >= 0) & (stamps[lo] == grid)
    gap = (stamps[hi] - stamps[lo]).astype(np.float64)
    valid = exact | ((left >= 0) & (left + 1 < len(stamps)) & (gap <= max_age_ns))
    w = np.where(exact | (gap <= 0), 0.0, (grid - stamps[lo]) / np.maximum(gap, 1.0))
    a, b = values[lo], values[hi].copy()
    if quaternions is not None:
        flip = np.sum(a[:, quaternions] * b[:, quaternions], axis=1) < 0
        b[flip, quaternions] *= -1.0
    w = w.reshape((n,) + (1,) * (values.ndim - 1))
    out = (1.0 - w) * a + w * b
    if quaternions is not None:
        q = out[:, quaternions]
        out[:, quaternions] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return out, valid


def moving_average(values: np.ndarray, half: int) -> np.ndarray:
    """Return the lab's (2 half + 1)-tap moving average along axis 0, edges padded (§1.4)."""
    if half <= 0 or len(values) == 0:
        return values
    padded = np.concatenate([values[:1].repeat(half, 0), values, values[-1:].repeat(half, 0)])
    kernel = np.cumsum(np.concatenate([np.zeros_like(values[:1]), padded]), axis=0)
    return (kernel[2 * half + 1:] - kernel[:-2 * half - 1]) / (2 * half + 1)
