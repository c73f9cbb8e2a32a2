"""Rigid transforms on numpy arrays: 4x4 poses, quaternions (x, y, z, w, as in ROS)."""

from typing import Optional, Sequence, Tuple

import numpy as np


def make_pose(rotation: Optional[np.ndarray] = None,
              translation: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Return the 4x4 pose with a 3x3 ``rotation`` (default identity) and a translation."""
    pose = np.eye(4)
    if rotation is not None:
        pose[:3, :3] = rotation
    pose[:3, 3] = translation
    return pose


def rot_z(yaw: float) -> np.ndarray:
    """Return the 3x3 rotation by ``yaw`` about z."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def invert(pose: np.ndarray) -> np.ndarray:
    """Return the inverse of a rigid 4x4 pose."""
    out = np.eye(4)
    out[:3, :3] = pose[:3, :3].T
    out[:3, 3] = -pose[:3, :3].T @ pose[:3, 3]
    return out


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Return (N, 3) points mapped by a 4x4 pose (float64)."""
    return np.asarray(points, dtype=np.float64) @ pose[:3, :3].T + pose[:3, 3]


def yaw_of(pose: np.ndarray) -> float:
    """Return the yaw (ZYX) of a 4x4 pose or 3x3 rotation."""
    return float(np.arctan2(pose[1, 0], pose[0, 0]))


def matrix_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Return the unit quaternion (x, y, z, w), w >= 0, of a 3x3 rotation."""
    m = rotation
    four = np.array([1 + m[0, 0] + m[1, 1] + m[2, 2], 1 + m[0, 0] - m[1, 1] - m[2, 2],
                     1 - m[0, 0] + m[1, 1] - m[2, 2], 1 - m[0, 0] - m[1, 1] + m[2, 2]])
    k = int(np.argmax(four))
    r = 0.5 * np.sqrt(max(four[k], 1e-12))
    s = 0.25 / r
    d21, d02, d10 = m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]
    a01, a02, a12 = m[0, 1] + m[1, 0], m[0, 2] + m[2, 0], m[1, 2] + m[2, 1]
    wxyz = [np.array([r, d21 * s, d02 * s, d10 * s]), np.array([d21 * s, r, a01 * s, a02 * s]),
            np.array([d02 * s, a01 * s, r, a12 * s]), np.array([d10 * s, a02 * s, a12 * s, r])][k]
    wxyz = wxyz / np.linalg.norm(wxyz) * (1.0 if wxyz[0] >= 0 else -1.0)
    return np.array([wxyz[1], wxyz[2], wxyz[3], wxyz[0]])


def quaternion_to_matrix(q: Sequence[float]) -> np.ndarray:
    """Return the 3x3 rotation of a quaternion (x, y, z, w), normalised first."""
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def pose_to_arrays(pose: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Return a 4x4 pose as (position (3,), quaternion (4,) x, y, z, w)."""
    return pose[:3, 3].copy(), matrix_to_quaternion(pose[:3, :3])


def arrays_to_pose(position: Sequence[float], quaternion: Sequence[float]) -> np.ndarray:
    """Return the 4x4 pose of a position and a quaternion (x, y, z, w)."""
    return make_pose(quaternion_to_matrix(quaternion), position)


def body_twist(previous: np.ndarray, current: np.ndarray,
               dt: float) -> Tuple[np.ndarray, np.ndarray]:
    """Return (linear, angular) velocity in the current body frame between two poses.

    First-order finite difference over ``dt`` seconds (REP 105: twist in the child frame).
    """
    if dt <= 0:
        return np.zeros(3), np.zeros(3)
    delta = invert(previous) @ current
    # log map of the rotation, small-angle safe
    cos = np.clip((np.trace(delta[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    skew = delta[:3, :3] - delta[:3, :3].T
    axis_sin = np.array([skew[2, 1], skew[0, 2], skew[1, 0]]) / 2.0
    rotvec = axis_sin * (angle / np.sin(angle) if angle > 1e-9 else 1.0)
    # translation of the previous->current motion, expressed in the current frame
    linear = delta[:3, :3].T @ delta[:3, 3] / dt
    return linear, rotvec / dt
