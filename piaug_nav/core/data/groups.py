"""Per-sequence attributes and the paper's Table I groups (V, Theta, Psi).

A sequence is X_k plus its ground truth Y_k (T states). Its attributes are the means over
Y_k of |v| (body forward speed, the KBM's v), |theta| (pitch, nose up > 0, Eq. 2c) and
|yaw rate| (finite differences of the wrapped yaw over the T steps from X_k). Table I:
V low [0, 3], med (3, 5], high (5, 7] m/s; Theta and Psi low [0, 0.05], med (0.05, 0.12],
high (0.12, 1.57] rad, rad/s. Upper bounds are inclusive; a value above the high bound is
level 3, ``beyond`` (in no group).
"""

from typing import Dict

import numpy as np

BOUNDS = {'V': (3.0, 5.0, 7.0), 'Theta': (0.05, 0.12, 1.57), 'Psi': (0.05, 0.12, 1.57)}
LEVELS = ('low', 'med', 'high', 'beyond')
ATTRIBUTES = {'V': 'speed', 'Theta': 'pitch', 'Psi': 'yaw_rate'}  # Table I symbol -> stat


def level(values: np.ndarray, bounds) -> np.ndarray:
    """Return the Table I level of each value: 0 low, 1 med, 2 high, 3 beyond (int8)."""
    return np.searchsorted(np.asarray(bounds, np.float64), np.abs(values),
                           side='left').astype(np.int8)


def yaw_of(states: np.ndarray) -> np.ndarray:
    """Return the ZYX yaw of (..., 16) network states (atan2(r10, r00))."""
    return np.arctan2(states[..., 5], states[..., 3])


def pitch_of(states: np.ndarray) -> np.ndarray:
    """Return the KBM pitch theta (nose up > 0) of (..., 16) states: asin(r20) (Eq. 2c)."""
    return np.arcsin(np.clip(states[..., 7], -1.0, 1.0))


def window_stats(windows: np.ndarray, dt: float) -> Dict[str, np.ndarray]:
    """Return mean |v|, |pitch|, |yaw rate| (W,) of (W, T + 1, 16) windows [X_k, Y_k]."""
    truth = windows[:, 1:]
    dyaw = np.angle(np.exp(1j * np.diff(yaw_of(windows), axis=1)))
    return {'speed': np.abs(truth[..., 9]).mean(axis=1),
            'pitch': np.abs(pitch_of(truth)).mean(axis=1),
            'yaw_rate': np.abs(dyaw).mean(axis=1) / dt}


def window_groups(stats: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
    """Return the Table I level (W,) of each attribute, keyed 'V', 'Theta', 'Psi'."""
    return {symbol: level(stats[name], BOUNDS[symbol]) for symbol, name in ATTRIBUTES.items()}
