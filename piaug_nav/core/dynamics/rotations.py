"""Batched rotation conversions in torch (TorchScript-compatible, differentiable).

Every function takes any leading batch dims ``...``. Quaternions are ``(x, y, z, w)`` as in ROS;
rotation matrices ``R`` map body vectors to world vectors; Euler angles are ZYX (REP 103):
``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``. The 6-d rotation is Zhou et al.'s continuous
representation: the first two columns of R flattened row-major
``[r00, r01, r10, r11, r20, r21]`` (docs/conventions.md), mapped back with Gram-Schmidt.
"""

from typing import Tuple

import torch
from torch import Tensor


def quaternion_to_matrix(q: Tensor) -> Tensor:
    """Return (..., 3, 3) rotation matrices of (..., 4) quaternions (x, y, z, w), normalised."""
    q = q / torch.linalg.vector_norm(q, dim=-1, keepdim=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]
    return torch.stack(rows, dim=-1).reshape(q.shape[:-1] + (3, 3))


def matrix_to_quaternion(m: Tensor) -> Tensor:
    """Return (..., 4) unit quaternions (x, y, z, w), w >= 0, of (..., 3, 3) rotations.

    Branch-free: all four classic formulas are evaluated and the best-conditioned one (largest
    |component|) is picked per element, so the result is stable near 180 degree rotations.
    """
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    four_sq = torch.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22,
                           1 - m00 + m11 - m22, 1 - m00 - m11 + m22], dim=-1)
    q_abs = torch.sqrt(torch.clamp(four_sq, min=1e-12))  # 2|w|, 2|x|, 2|y|, 2|z|
    # candidates in (w, x, y, z) order, each scaled by 2 * (its own largest component)
    cand = torch.stack([
        torch.stack([q_abs[..., 0] ** 2, m21 - m12, m02 - m20, m10 - m01], dim=-1),
        torch.stack([m21 - m12, q_abs[..., 1] ** 2, m10 + m01, m02 + m20], dim=-1),
        torch.stack([m02 - m20, m10 + m01, q_abs[..., 2] ** 2, m12 + m21], dim=-1),
        torch.stack([m10 - m01, m20 + m02, m21 + m12, q_abs[..., 3] ** 2], dim=-1),
    ], dim=-2) / (2.0 * q_abs.unsqueeze(-1))
    best = torch.argmax(q_abs, dim=-1, keepdim=True).unsqueeze(-1).expand(m.shape[:-2] + (1, 4))
    wxyz = torch.gather(cand, -2, best).squeeze(-2)
    wxyz = wxyz / torch.linalg.vector_norm(wxyz, dim=-1, keepdim=True)
    wxyz = torch.where(wxyz[..., :1] < 0, -wxyz, wxyz)
    return torch.cat([wxyz[..., 1:], wxyz[..., :1]], dim=-1)


def matrix_to_r6(m: Tensor) -> Tensor:
    """Return the (..., 6) 6-d rotation (first two columns, row-major) of (..., 3, 3) R."""
    return m[..., :, :2].reshape(m.shape[:-2] + (6,))


def r6_to_matrix(r6: Tensor) -> Tensor:
    """Return (..., 3, 3) rotations from (..., 6) 6-d rotations by Gram-Schmidt (Zhou et al.)."""
    cols = r6.reshape(r6.shape[:-1] + (3, 2))
    a1, a2 = cols[..., 0], cols[..., 1]
    b1 = a1 / torch.linalg.vector_norm(a1, dim=-1, keepdim=True)
    b2 = a2 - (b1 * a2).sum(dim=-1, keepdim=True) * b1
    b2 = b2 / torch.linalg.vector_norm(b2, dim=-1, keepdim=True)
    b3 = torch.linalg.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def matrix_to_euler(m: Tensor) -> Tuple[Tensor, Tensor, Tensor]:
    """Return ZYX (yaw, pitch, roll) of (..., 3, 3) rotations; pitch in [-pi/2, pi/2]."""
    yaw = torch.atan2(m[..., 1, 0], m[..., 0, 0])
    pitch = torch.asin(torch.clamp(-m[..., 2, 0], -1.0, 1.0))
    roll = torch.atan2(m[..., 2, 1], m[..., 2, 2])
    return yaw, pitch, roll


def euler_to_matrix(yaw: Tensor, pitch: Tensor, roll: Tensor) -> Tensor:
    """Return (..., 3, 3) ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` for broadcastable angles."""
    yaw, pitch, roll = torch.broadcast_tensors(yaw, pitch, roll)
    cy, sy = torch.cos(yaw), torch.sin(yaw)
    cp, sp = torch.cos(pitch), torch.sin(pitch)
    cr, sr = torch.cos(roll), torch.sin(roll)
    rows = [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
            -sp, cp * sr, cp * cr]
    return torch.stack(rows, dim=-1).reshape(yaw.shape + (3, 3))


def rot_z(angle: Tensor) -> Tensor:
    """Return (..., 3, 3) rotations by ``angle`` about z."""
    zero = torch.zeros_like(angle)
    return euler_to_matrix(angle, zero, zero)


def rotate(m: Tensor, v: Tensor) -> Tensor:
    """Return ``m @ v`` for (..., 3, 3) rotations and (..., 3) vectors (body -> world)."""
    return (m @ v.unsqueeze(-1)).squeeze(-1)


def rotate_inverse(m: Tensor, v: Tensor) -> Tensor:
    """Return ``m^T @ v`` for (..., 3, 3) rotations and (..., 3) vectors (world -> body)."""
    return (m.transpose(-1, -2) @ v.unsqueeze(-1)).squeeze(-1)


def wrap_angle(angle: Tensor) -> Tensor:
    """Return angles wrapped to [-pi, pi]."""
    return torch.atan2(torch.sin(angle), torch.cos(angle))
