"""State conversions: odometry -> network state, heading offset, Eq. 2c round trips."""

import math

import numpy as np
import pytest
import torch

from piaug_nav.core import geometry
from piaug_nav.core.dynamics import rotations as rot, state as st

F64 = torch.float64


def _t(values):
    return torch.tensor(values, dtype=F64)


def test_heading_offset_maps_odometry_child_frame_to_vehicle():
    q = torch.tensor(geometry.yaw_to_quaternion(np.array(0.3)))
    # the TartanDrive child frame's y axis is the vehicle's forward axis
    s = st.odometry_to_state(_t([1.0, 2.0, 3.0]), q, _t([0.0, 2.0, 0.0]), _t([0.0, 0.0, 0.5]),
                             _t(0.1), heading_offset=st.TARTANDRIVE_HEADING_OFFSET)
    assert s.shape == (16,)
    kbm, pitch, roll = st.network_to_kbm(s)
    assert kbm.tolist() == pytest.approx([1.0, 2.0, 0.3 + math.pi / 2, 2.0, 0.1])
    assert torch.allclose(s[st.V], _t([2.0, 0.0, 0.0]), atol=1e-12)
    assert torch.allclose(s[st.W], _t([0.0, 0.0, 0.5]), atol=1e-12)
    plain = st.odometry_to_state(_t([1.0, 2.0, 3.0]), q, _t([2.0, 0.0, 0.0]), _t([0, 0, 0.5]),
                                 _t(0.1))
    assert st.network_to_kbm(plain)[0].tolist() == pytest.approx([1.0, 2.0, 0.3, 2.0, 0.1])


def test_state_to_pose_round_trip():
    g = torch.Generator().manual_seed(0)
    q = torch.randn(10, 4, generator=g, dtype=F64)
    q = q / q.norm(dim=-1, keepdim=True)
    p = torch.randn(10, 3, generator=g, dtype=F64)
    s = st.odometry_to_state(p, q, torch.zeros(10, 3, dtype=F64), torch.zeros(10, 3, dtype=F64),
                             torch.zeros(10, dtype=F64))
    p2, q2 = st.state_to_pose(s)
    assert torch.equal(p2, p)
    assert torch.minimum((q2 - q).abs().amax(-1), (q2 + q).abs().amax(-1)).max() < 1e-12


def test_world_body_velocity_round_trip():
    g = torch.Generator().manual_seed(1)
    m = rot.euler_to_matrix(torch.rand(6, generator=g, dtype=F64) * 6,
                            torch.rand(6, generator=g, dtype=F64) - 0.5,
                            torch.rand(6, generator=g, dtype=F64) - 0.5)
    v_w, w_w = torch.randn(6, 3, generator=g, dtype=F64), torch.randn(6, 3, generator=g, dtype=F64)
    r6 = rot.matrix_to_r6(m)
    v_b, w_b = st.velocities_to_body(r6, v_w, w_w)
    s = torch.cat([torch.zeros(6, 3, dtype=F64), r6, v_b, w_b, torch.zeros(6, 1, dtype=F64)], -1)
    v2, w2 = st.velocities_to_world(s)
    assert torch.allclose(v2, v_w, atol=1e-12) and torch.allclose(w2, w_w, atol=1e-12)


def test_nose_up_is_positive_kbm_pitch():
    # body x axis pointing 0.2 rad above the horizon: REP 103 euler pitch is -0.2
    m = rot.euler_to_matrix(_t(0.0), _t(-0.2), _t(0.0))
    assert rot.rotate(m, _t([1.0, 0, 0]))[2] > 0
    s = torch.cat([torch.zeros(3, dtype=F64), rot.matrix_to_r6(m), torch.zeros(7, dtype=F64)])
    assert st.network_to_kbm(s)[1].item() == pytest.approx(0.2)


def test_kbm_network_round_trip_eq_2c():
    g = torch.Generator().manual_seed(2)
    kbm = torch.stack([torch.randn(4, 7, generator=g, dtype=F64) * 10,
                       torch.randn(4, 7, generator=g, dtype=F64) * 10,
                       (torch.rand(4, 7, generator=g, dtype=F64) * 2 - 1) * 3.1,
                       torch.randn(4, 7, generator=g, dtype=F64) * 5,
                       (torch.rand(4, 7, generator=g, dtype=F64) * 2 - 1) * 0.5], -1)
    pitch = (torch.rand(4, 1, generator=g, dtype=F64) - 0.5)
    roll = (torch.rand(4, 1, generator=g, dtype=F64) - 0.5)
    z = torch.randn(4, 1, generator=g, dtype=F64)
    s = st.kbm_to_network(kbm, pitch, roll, z, wheelbase=2.5)
    assert s.shape == (4, 7, 16)
    kbm2, pitch2, roll2 = st.network_to_kbm(s)
    assert torch.allclose(kbm2, kbm, atol=1e-12)
    assert torch.allclose(pitch2, pitch.expand(4, 7), atol=1e-12)
    assert torch.allclose(roll2, roll.expand(4, 7), atol=1e-12)
    assert torch.equal(s[..., 2], z.expand(4, 7))
    # Eq. 1a: the only rotation is the yaw rate v tan(delta) / L about world z, no slip
    m = rot.r6_to_matrix(s[..., st.R6])
    w_world = rot.rotate(m, s[..., st.W])
    yaw_rate = kbm[..., 3] * torch.tan(kbm[..., 4]) / 2.5
    assert torch.allclose(w_world, torch.stack([0 * yaw_rate, 0 * yaw_rate, yaw_rate], -1),
                          atol=1e-12)
    assert torch.equal(s[..., 10:12], torch.zeros(4, 7, 2, dtype=F64))


def test_talon_feedback_to_wheel_angle():
    assert st.talon_to_delta(_t(415.0)).item() == pytest.approx(-math.radians(30))
    assert st.talon_to_delta(_t(-100.0)).item() > 0


def test_layouts_are_the_binding_ones_of_docs_conventions():
    # network state [p (3), r6 (6), v (3), w (3), delta]; KBM [x, y, psi, v, delta]; U (2)
    assert (st.STATE_DIM, st.KBM_DIM, st.ACTION_DIM) == (16, 5, 2)
    assert (st.P, st.R6, st.V, st.W, st.DELTA) == (slice(0, 3), slice(3, 9), slice(9, 12),
                                                   slice(12, 15), 15)
    assert (st.KX, st.KY, st.KPSI, st.KV, st.KDELTA) == (0, 1, 2, 3, 4)
    assert st.TARTANDRIVE_HEADING_OFFSET == math.pi / 2
    assert st.TALON_TO_DELTA == pytest.approx(-math.radians(30.0) / 415.0, rel=1e-15)
