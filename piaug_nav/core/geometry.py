"""Small rotation helpers on numpy arrays (quaternions are x, y, z, w, as in ROS)."""

import numpy as np


def yaw_to_quaternion(yaw: np.ndarray) -> np.ndarray:
    """Return (..., 4) quaternions of rotations by ``yaw`` about z."""
    half = 0.5 * np.asarray(yaw, dtype=float)
    zeros = np.zeros_like(half)
    return np.stack([zeros, zeros, np.sin(half), np.cos(half)], axis=-1)


def quaternion_to_yaw(q: np.ndarray) -> np.ndarray:
    """Return the yaw (rotation about z, ZYX convention) of (..., 4) quaternions."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
