"""State layouts and conversions: odometry, the 16-d network state, the KBM state (Eq. 2c).

Layouts (docs/conventions.md, binding):
- network state (..., 16): ``[p (3), r6 (6), v (3), w (3), delta]``; p world position of the
  vehicle origin, r6 the 6-d rotation of R_wb, v and w linear/angular velocity in the **body**
  frame, delta the front wheel angle (rad, positive = left).
- KBM state (..., 5): ``[x, y, psi, v, delta]`` with pitch theta (positive = nose up) as input.
All functions are batched over leading dims, differentiable and TorchScript-compatible.
"""

import math
from typing import Tuple

import torch
from torch import Tensor

from piaug_nav.core.data.conventions import TALON_TO_DELTA  # rad per Talon unit (the default)
from piaug_nav.core.dynamics import rotations as rot

STATE_DIM = 16
KBM_DIM = 5
ACTION_DIM = 2
# slices of the network state
P, R6, V, W, DELTA = slice(0, 3), slice(3, 9), slice(9, 12), slice(12, 15), 15
# indices of the KBM state
KX, KY, KPSI, KV, KDELTA = 0, 1, 2, 3, 4
# vehicle heading = odometry yaw + pi/2 on real TartanDrive bags (TARTANDRIVE.md §1.5)
TARTANDRIVE_HEADING_OFFSET = math.pi / 2


def talon_to_delta(position: Tensor) -> Tensor:
    """Return the wheel angle (rad) of ``/ros_talon/current_position`` values (Talon units)."""
    return position * TALON_TO_DELTA


def odometry_to_state(position: Tensor, quaternion: Tensor, linear: Tensor, angular: Tensor,
                      delta: Tensor, heading_offset: float = 0.0) -> Tensor:
    """
    Return the (..., 16) network state of an odometry sample.

    The twist is in the odometry child frame c (nav_msgs/Odometry); the vehicle frame b is
    ``R_wb = R_wc @ Rz(heading_offset)`` and ``v_b = Rz(heading_offset)^T v_c``.
    :param position: (..., 3) world position of the vehicle origin
    :param quaternion: (..., 4) orientation R_wc, (x, y, z, w)
    :param linear: (..., 3) linear velocity in frame c
    :param angular: (..., 3) angular velocity in frame c
    :param delta: (...) wheel angle, rad
    :param heading_offset: rad; ``TARTANDRIVE_HEADING_OFFSET`` for TartanDrive bags
    :return: (..., 16)
    """
    offset = rot.rot_z(torch.full_like(delta, heading_offset))
    r_wb = rot.quaternion_to_matrix(quaternion) @ offset
    v_b = rot.rotate_inverse(offset, linear)
    w_b = rot.rotate_inverse(offset, angular)
    return torch.cat([position, rot.matrix_to_r6(r_wb), v_b, w_b, delta.unsqueeze(-1)], dim=-1)


def state_to_pose(state: Tensor) -> Tuple[Tensor, Tensor]:
    """Return (position (..., 3), quaternion (..., 4) x, y, z, w) of (..., 16) states."""
    return state[..., 0:3], rot.matrix_to_quaternion(rot.r6_to_matrix(state[..., 3:9]))


def velocities_to_world(state: Tensor) -> Tuple[Tensor, Tensor]:
    """Return (linear, angular) velocities of (..., 16) states in the world frame."""
    m = rot.r6_to_matrix(state[..., 3:9])
    return rot.rotate(m, state[..., 9:12]), rot.rotate(m, state[..., 12:15])


def velocities_to_body(r6: Tensor, linear_world: Tensor, angular_world: Tensor
                       ) -> Tuple[Tensor, Tensor]:
    """Return (linear, angular) body-frame velocities of world-frame ones, given (..., 6) r6."""
    m = rot.r6_to_matrix(r6)
    return rot.rotate_inverse(m, linear_world), rot.rotate_inverse(m, angular_world)


def network_to_kbm(state: Tensor) -> Tuple[Tensor, Tensor, Tensor]:
    """
    Return ``(X^NN)_KBM`` of Eq. (2c): (kbm (..., 5), pitch theta (...), roll (...)).

    x, y = p[:2]; psi = ZYX yaw of R; v = body v_x; delta; theta = -(ZYX pitch), nose up > 0.
    """
    yaw, euler_pitch, roll = rot.matrix_to_euler(rot.r6_to_matrix(state[..., 3:9]))
    kbm = torch.stack([state[..., 0], state[..., 1], yaw, state[..., 9], state[..., 15]], dim=-1)
    return kbm, -euler_pitch, roll


def kbm_to_network(kbm: Tensor, pitch: Tensor, roll: Tensor, z: Tensor,
                   wheelbase: float) -> Tensor:
    """
    Return (..., 16) network states of (..., 5) KBM states (the inverse of Eq. 2c).

    The KBM has no slip and no pitch/roll dynamics: ``R = Rz(psi) Ry(-theta) Rx(roll)``,
    v_body = [v, 0, 0] and the only rotation is the yaw rate ``v tan(delta) / L`` about world
    z (Eq. 1a), so w_body = yaw_rate * (row 2 of R). ``pitch``, ``roll`` and ``z`` broadcast
    against ``kbm[..., 0]``; their trigonometry is done at their own (small) shape.
    """
    cp, sp = torch.cos(-pitch), torch.sin(-pitch)
    cr, sr = torch.cos(roll), torch.sin(roll)
    cy, sy = torch.cos(kbm[..., 2]), torch.sin(kbm[..., 2])
    spsr = sp * sr
    yaw_rate = kbm[..., 3] * torch.tan(kbm[..., 4]) * (1.0 / wheelbase)
    zero = torch.zeros_like(yaw_rate)
    row2 = [-sp, cp * sr, cp * cr]  # R[2, :] (ZYX)
    columns = [kbm[..., 0], kbm[..., 1], z, cy * cp, cy * spsr - sy * cr, sy * cp,
               sy * spsr + cy * cr, row2[0], row2[1], kbm[..., 3], zero, zero,
               yaw_rate * row2[0], yaw_rate * row2[1], yaw_rate * row2[2], kbm[..., 4]]
    shape = torch.broadcast_tensors(kbm[..., 0], pitch, roll, z)[0].shape
    # stacking on a new first dim and moving it last copies faster than stacking on dim -1
    return torch.stack([column.expand(shape) for column in columns]).movedim(0, -1).contiguous()
