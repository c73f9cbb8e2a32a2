"""Rotation conversions: round trips, known rotations, TorchScript equality."""

import math

import numpy as np
import pytest
import torch

from piaug_nav.core import geometry
from piaug_nav.core.dynamics import rotations as rot


def _quaternions(n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    q = torch.randn(n, 4, generator=g, dtype=torch.float64)
    q = q / q.norm(dim=-1, keepdim=True)
    q = torch.where(q[:, 3:] < 0, -q, q)
    # add exact 180 degree rotations about x, y, z and the identity (w = 0 edge cases)
    edge = torch.tensor([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]],
                        dtype=torch.float64)
    return torch.cat([q, edge])


def _same_rotation(q1, q2):
    """Quaternions q and -q are the same rotation."""
    return torch.minimum((q1 - q2).abs().amax(-1), (q1 + q2).abs().amax(-1))


def test_quaternion_matrix_round_trip():
    q = _quaternions()
    m = rot.quaternion_to_matrix(q)
    back = rot.matrix_to_quaternion(m)
    assert _same_rotation(back, q).max() < 1e-12
    assert (back[:, 3] >= 0).all()
    eye = torch.eye(3, dtype=torch.float64)
    assert torch.allclose(m @ m.transpose(-1, -2), eye.expand_as(m), atol=1e-12)
    assert torch.allclose(torch.linalg.det(m), torch.ones(len(q), dtype=torch.float64))


def test_known_rotation_yaw_90_maps_x_to_y():
    q = torch.tensor(geometry.yaw_to_quaternion(np.array(math.pi / 2)))
    m = rot.quaternion_to_matrix(q)
    assert torch.allclose(rot.rotate(m, torch.tensor([1.0, 0, 0], dtype=torch.float64)),
                          torch.tensor([0.0, 1, 0], dtype=torch.float64), atol=1e-12)
    yaw, pitch, roll = rot.matrix_to_euler(m)
    assert yaw.item() == pytest.approx(math.pi / 2) and abs(pitch) < 1e-12 and abs(roll) < 1e-12


def test_r6_round_trip_and_gram_schmidt():
    m = rot.quaternion_to_matrix(_quaternions())
    r6 = rot.matrix_to_r6(m)
    assert r6.shape == (len(m), 6)
    assert torch.equal(r6[:, [0, 1]], m[:, 0, :2]) and torch.equal(r6[:, [4, 5]], m[:, 2, :2])
    assert torch.allclose(rot.r6_to_matrix(r6), m, atol=1e-12)
    noisy = 1.7 * r6 + 0.05 * torch.randn(r6.shape, generator=torch.Generator().manual_seed(1),
                                          dtype=torch.float64)
    back = rot.r6_to_matrix(noisy)
    eye = torch.eye(3, dtype=torch.float64).expand_as(back)
    assert torch.allclose(back @ back.transpose(-1, -2), eye, atol=1e-12)
    assert torch.allclose(torch.linalg.det(back), torch.ones(len(m), dtype=torch.float64))
    # Gram-Schmidt keeps the direction of the first column
    first = noisy.reshape(-1, 3, 2)[:, :, 0]
    assert torch.allclose(back[:, :, 0], first / first.norm(dim=-1, keepdim=True), atol=1e-12)


def test_euler_round_trip_and_zyx_order():
    g = torch.Generator().manual_seed(2)
    yaw = (torch.rand(50, generator=g, dtype=torch.float64) * 2 - 1) * 3.1
    pitch = (torch.rand(50, generator=g, dtype=torch.float64) * 2 - 1) * 1.5
    roll = (torch.rand(50, generator=g, dtype=torch.float64) * 2 - 1) * 3.1
    m = rot.euler_to_matrix(yaw, pitch, roll)
    zero = torch.zeros_like(yaw)
    expected = (rot.euler_to_matrix(yaw, zero, zero) @ rot.euler_to_matrix(zero, pitch, zero)
                @ rot.euler_to_matrix(zero, zero, roll))
    assert torch.allclose(m, expected, atol=1e-12)
    y2, p2, r2 = rot.matrix_to_euler(m)
    assert torch.allclose(y2, yaw, atol=1e-10) and torch.allclose(p2, pitch, atol=1e-10)
    assert torch.allclose(r2, roll, atol=1e-10)


def test_rotate_inverse_round_trip_and_batching():
    m = rot.quaternion_to_matrix(_quaternions(8)).reshape(4, 3, 3, 3)
    v = torch.randn(4, 3, 3, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    assert torch.allclose(rot.rotate_inverse(m, rot.rotate(m, v)), v, atol=1e-12)
    assert torch.allclose(rot.wrap_angle(torch.tensor([2.5 * math.pi, -0.5])),
                          torch.tensor([0.5 * math.pi, -0.5]))


def test_torchscript_equals_eager():
    q = _quaternions().float()
    for fn in (rot.quaternion_to_matrix,):
        assert torch.equal(torch.jit.script(fn)(q), fn(q))
    m = rot.quaternion_to_matrix(q)
    for fn in (rot.matrix_to_quaternion, rot.matrix_to_r6):
        assert torch.allclose(torch.jit.script(fn)(m), fn(m), atol=1e-6)
    r6 = rot.matrix_to_r6(m)
    assert torch.allclose(torch.jit.script(rot.r6_to_matrix)(r6), m, atol=1e-6)


def test_quaternions_are_normalised_first():
    q = _quaternions(16)
    m = rot.quaternion_to_matrix(q)
    assert torch.allclose(rot.quaternion_to_matrix(2.5 * q), m, atol=1e-12)
    assert torch.allclose(rot.quaternion_to_matrix(0.1 * q), m, atol=1e-12)


def test_matrix_to_quaternion_is_unit_for_a_slightly_scaled_matrix():
    # a rotation matrix with rounding noise (here scaled by 1 + 1e-3) still gives a unit
    # quaternion of the same rotation: the final normalisation is not a no-op
    q = _quaternions(16)
    back = rot.matrix_to_quaternion(rot.quaternion_to_matrix(q) * 1.001)
    assert torch.allclose(back.norm(dim=-1), torch.ones(len(q), dtype=torch.float64),
                          atol=1e-12)
    assert _same_rotation(back, q).max() < 1e-3


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_pitch_of_a_matrix_just_past_90_degrees_is_clamped_not_nan(sign):
    # |R[2, 0]| slightly above 1 by rounding (pitch -/+ 90 deg): asin must see +-1
    m = rot.euler_to_matrix(torch.tensor(0.3, dtype=torch.float64),
                            torch.tensor(sign * math.pi / 2, dtype=torch.float64),
                            torch.tensor(0.0, dtype=torch.float64)).clone()
    m[2, 0] = -sign * (1.0 + 1e-9)
    _, pitch, _ = rot.matrix_to_euler(m)
    assert pitch.item() == sign * math.pi / 2


def test_euler_to_matrix_and_rot_z_keep_any_batch_shape():
    g = torch.Generator().manual_seed(4)
    yaw, pitch, roll = (torch.rand(2, 3, generator=g, dtype=torch.float64) for _ in range(3))
    m = rot.euler_to_matrix(yaw, pitch, roll)
    assert m.shape == (2, 3, 3, 3)
    for i in range(2):
        for j in range(3):
            assert torch.equal(m[i, j], rot.euler_to_matrix(yaw[i, j], pitch[i, j], roll[i, j]))
    z = rot.rot_z(yaw)
    assert z.shape == (2, 3, 3, 3)
    c, s = math.cos(yaw[1, 2].item()), math.sin(yaw[1, 2].item())
    want = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    assert torch.allclose(z[1, 2], want, atol=1e-15)


def test_rotate_inverse_of_a_known_rotation_in_a_flat_batch():
    m = rot.rot_z(torch.tensor([math.pi / 2, math.pi], dtype=torch.float64))  # (2, 3, 3)
    v = torch.tensor([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]], dtype=torch.float64)
    want = torch.tensor([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], dtype=torch.float64)
    assert torch.allclose(rot.rotate_inverse(m, v), want, atol=1e-15)
    assert torch.allclose(rot.rotate(m, want), v, atol=1e-15)
