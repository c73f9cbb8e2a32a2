"""The extended KBM (Eq. 1) with midpoint integration (Eq. 2b): closed-form cases and contract."""

import dataclasses
import math

from helpers.kbm_scan import constant_actions as _actions, F64, scan_vs_loop, \
    values64 as _state
import pytest
import torch

from piaug_nav.core.config import load_config
from piaug_nav.core.dynamics import kbm as kbm_mod
from piaug_nav.core.dynamics.kbm import KBMConfig, KinematicBicycle
from piaug_nav.core.errors import ConfigError
from piaug_nav.core.paths import params_file

PHYSICS_OFF = {'k_throttle': 0.0, 'k_brake': 0.0, 'k_friction': 0.0, 'k_gravity': 0.0}


def _make(**overrides):
    return KinematicBicycle(dataclasses.replace(KBMConfig(), **overrides))


def test_straight_line_at_constant_speed():
    model = _make(**PHYSICS_OFF)
    out = model.rollout(_state(1.0, 2.0, 0.0, 4.0, 0.0), _actions(30), _state(0.0))
    t = 0.1 * torch.arange(1, 31, dtype=F64)
    assert torch.allclose(out[:, 0], 1.0 + 4.0 * t, atol=1e-12)
    assert torch.equal(out[:, 1], torch.full((30,), 2.0, dtype=F64))
    assert torch.equal(out[:, 3], torch.full((30,), 4.0, dtype=F64))


def test_steady_circle_has_radius_l_over_tan_delta():
    delta, v, wheelbase = 0.3, 5.0, 3.0
    steer = delta / -0.52  # delta_target = steer_gain * steer: wheels stay at delta
    model = _make(**PHYSICS_OFF, wheelbase=wheelbase)
    steps = 400
    out = model.rollout(_state(0.0, 0.0, 0.0, v, delta), _actions(steps, 0.0, steer), _state(0.0))
    yaw_rate = v * math.tan(delta) / wheelbase
    assert torch.allclose(out[:, 2], yaw_rate * 0.1 * torch.arange(1, steps + 1, dtype=F64),
                          atol=1e-9)
    radius = wheelbase / math.tan(delta)
    xy = out[:, :2]
    # least-squares circle through every position: x^2 + y^2 = a x + b y + c
    design = torch.cat([xy, torch.ones(steps, 1, dtype=F64)], dim=-1)
    a, b, c = torch.linalg.lstsq(design, (xy ** 2).sum(-1, keepdim=True)).solution[:, 0]
    centre = torch.stack([a / 2, b / 2])
    assert centre.tolist() == pytest.approx([0.0, radius], rel=1e-3, abs=1e-2)  # left turn
    assert torch.sqrt(c + centre.square().sum()).item() == pytest.approx(radius, rel=1e-3)
    dist = (xy - centre).norm(dim=-1)
    assert (dist.max() - dist.min()).item() < 1e-6 * radius


def test_positive_steer_turns_right_with_default_gain():
    out = _make().rollout(_state(0, 0, 0, 5.0, 0.0), _actions(20, 0.3, 1.0), _state(0.0))
    assert out[-1, 4] < 0 and out[-1, 2] < 0 and out[-1, 1] < 0


def test_uphill_deceleration_is_kg_g_sin_pitch():
    pitch, kg = 0.15, 0.8
    model = _make(**{**PHYSICS_OFF, 'k_gravity': kg})
    out = model.rollout(_state(0, 0, 0, 10.0, 0.0), _actions(20, 0.7), _state(pitch))
    decel = kg * 9.81 * math.sin(pitch)
    expected = 10.0 - decel * 0.1 * torch.arange(1, 21, dtype=F64)
    assert torch.allclose(out[:, 3], expected, atol=1e-12)
    downhill = model.rollout(_state(0, 0, 0, 10.0, 0.0), _actions(5), _state(-pitch))
    assert downhill[-1, 3] > 10.0


def test_first_order_steering_response():
    ks, target = 2.0, 0.4
    model = _make(k_steer=ks)
    out = model.rollout(_state(0, 0, 0, 0.0, 0.0), _actions(40, 0.0, target / -0.52),
                        _state(0.0))
    h = 0.1 * ks
    n = torch.arange(1, 41, dtype=F64)
    # the midpoint method's amplification factor for d' = -Ks d is exactly 1 - h + h^2 / 2
    assert torch.allclose(out[:, 4], target * (1 - (1 - h + h * h / 2) ** n), atol=1e-12)
    continuous = target * (1 - torch.exp(-ks * 0.1 * n))
    assert (out[:, 4] - continuous).abs().max() < 2e-3


def _rk4(state, action, pitch, constants, dt, substeps):
    h = dt / substeps
    for _ in range(substeps):
        k1 = kbm_mod.kbm_derivative(state, action, pitch, constants)
        k2 = kbm_mod.kbm_derivative(state + 0.5 * h * k1, action, pitch, constants)
        k3 = kbm_mod.kbm_derivative(state + 0.5 * h * k2, action, pitch, constants)
        k4 = kbm_mod.kbm_derivative(state + h * k3, action, pitch, constants)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return state


def test_midpoint_step_against_fine_rk4_reference():
    x0 = _state(1.0, -2.0, 0.7, 6.0, 0.2)
    action, pitch = _state(0.6, 0.8), _state(0.1)
    errors = []
    for dt in (0.1, 0.05):
        model = _make(dt=dt)
        step = model(x0, action, pitch)
        reference = _rk4(x0, action, pitch, model.constants, dt, 200)
        errors.append((step - reference).abs().max().item())
    assert errors[0] < 1e-3
    # local error O(dt^3): halving dt divides it by about 8 (Euler would give 4)
    assert 6.0 < errors[0] / errors[1] < 10.0


def test_batch_of_k_equals_k_single_calls():
    torch.manual_seed(0)
    k = 6
    states = torch.cat([torch.randn(k, 3), 5 * torch.rand(k, 1), 0.3 * torch.randn(k, 1)], -1)
    actions = torch.rand(k, 15, 2) * torch.tensor([1.0, 2.0]) - torch.tensor([0.0, 1.0])
    pitch = 0.1 * torch.randn(k)
    model = _make()
    batched = model.rollout(states, actions, pitch)
    singles = torch.stack([model.rollout(states[i], actions[i], pitch[i]) for i in range(k)])
    assert batched.shape == (k, 15, 5) and batched.dtype == torch.float32
    assert torch.allclose(batched, singles, atol=1e-6)
    # a state batch of 1 broadcasts against K action sequences, and leading dims are free
    shared = model.rollout(states[:1], actions, pitch[:1])
    assert torch.allclose(shared[2], model.rollout(states[0], actions[2], pitch[0]), atol=1e-6)
    nested = model.rollout(states.reshape(2, 3, 5), actions.reshape(2, 3, 15, 2),
                           pitch.reshape(2, 3))
    assert torch.allclose(nested.reshape(k, 15, 5), batched, atol=1e-6)


def test_limits_and_action_clamping():
    model = _make()
    out = model.rollout(_state(0, 0, 0, 19.0, 0.0), _actions(100, 1.0, -1.0), _state(0.0))
    assert out[:, 3].max() <= 20.0 and out[:, 4].max() <= 0.52 + 1e-12
    wild = model.rollout(_state(0, 0, 0, 3.0, 0.0), _actions(10, 5.0, -7.0), _state(0.0))
    sane = model.rollout(_state(0, 0, 0, 3.0, 0.0), _actions(10, 1.0, -1.0), _state(0.0))
    assert torch.equal(wild, sane)


def test_float64_gradients_reach_constants_and_state():
    constants = torch.tensor(KBMConfig().constants(), dtype=F64, requires_grad=True)
    x0 = _state(0.0, 0.0, 0.3, 4.0, 0.1).requires_grad_()
    actions = torch.tensor([[0.5, 0.3], [0.2, -0.4], [0.9, 0.1]], dtype=F64)

    def f(c, x):
        return kbm_mod.kbm_rollout(x, actions, torch.full((3,), 0.05, dtype=F64), c, 0.1, 9.81,
                                   0.52, -20.0, 20.0)
    assert torch.autograd.gradcheck(f, (constants, x0))


def test_torchscript_equals_eager():
    torch.manual_seed(1)
    model = _make()
    scripted = torch.jit.script(model)
    x0 = torch.tensor([[0.0, 0.0, 0.0, 3.0, 0.0]])
    actions = torch.rand(8, 20, 2)
    assert torch.allclose(scripted.rollout(x0, actions, torch.zeros(1)),
                          model.rollout(x0, actions, torch.zeros(1)), atol=1e-6)


def test_params_file_is_valid_and_bad_values_are_refused(tmp_path):
    assert load_config(params_file('kbm.yaml'), 'kbm', KBMConfig).steer_gain == -0.52
    bad = tmp_path / 'kbm.yaml'
    bad.write_text('kbm:\n  ros__parameters:\n    wheelbase: -1.0\n')
    with pytest.raises(ConfigError, match='wheelbase'):
        load_config(bad, 'kbm', KBMConfig)
    # the lab's kbm_50 fit: a_i = exp(p_i)
    assert KBMConfig().k_throttle == pytest.approx(math.exp(0.5665), rel=1e-4)
    assert KBMConfig().k_gravity == pytest.approx(math.exp(-0.7938), rel=1e-4)


@pytest.mark.parametrize('case', ['moving', 'per_sample', 'from_rest', 'fast', 'stiff_steer',
                                  'creeping', 'launch'])
def test_scan_rollout_equals_the_step_loop(case):
    """The model file's closed-form rollout gives the step loop's numbers in every regime."""
    g = torch.Generator().manual_seed(7)
    k, t = 300, 50
    scale = torch.tensor([1.4, 3.0], dtype=F64)
    actions = torch.rand(k, t, 2, generator=g, dtype=F64) * scale - 0.2
    actions[:100, :, 0] = 0.0  # coasting samples stop: sign(v) flips, the friction dithers
    actions[100:150, :, 0] = 1.0  # full throttle: downhill, these reach the speed limit
    if case == 'launch':  # from rest, every sample on the throttle: sign(0) = 0 at the start
        actions[..., 0] = actions[..., 0].clamp(0.3, 1.0)
    config = KBMConfig()
    b = k if case in ('per_sample', 'stiff_steer') else 1
    state = torch.zeros(b, 5, dtype=F64)
    state[:, 2] = 0.4
    # creeping: the coasting samples' first midpoint speed is < 0 while v_0 > 0 (the earliest
    # step that leaves the closed form is one where only the midpoint crosses zero)
    state[:, 3] = {'moving': 2.0, 'from_rest': 0.0, 'fast': 19.5, 'creeping': 0.01}.get(
        case, 0.0)
    state[:, 4] = 0.6  # beyond max_steer: the first step clamps
    slope = {'moving': 0.05, 'from_rest': 0.05, 'fast': -0.3, 'creeping': 0.0}.get(case, -0.15)
    pitch = torch.full((b,), slope, dtype=F64)
    if case in ('per_sample', 'stiff_steer'):
        state[:, 3] = torch.rand(k, generator=g, dtype=F64) * 24.0 - 2.0
        pitch = torch.rand(k, generator=g, dtype=F64) * 0.4 - 0.2
    if case == 'stiff_steer':  # kappa < 0 (h = dt Ks > 2): the documented fall-back to the loop
        config = dataclasses.replace(config, k_steer=25.0)
    error, loop = scan_vs_loop(config, state, actions, pitch)
    assert error.max() < 1e-9, error
    if case == 'fast':
        assert loop[..., 3].max() == 20.0  # the speed clamp was exercised
    if case in ('moving', 'from_rest'):
        assert (loop[:100, :, 3] <= 0.05).any()  # coasting samples reached (near) rest
    if case == 'creeping':  # the midpoint's sign(v) flipped the friction: pushed forward
        assert (loop[:100, 0, 3] > 0.01).all()


def test_derivative_is_eq_1_by_hand():
    c = KBMConfig()
    psi, v, delta, throttle, steer, pitch = 0.3, 2.0, 0.2, 0.5, 0.4, 0.25
    got = kbm_mod.kbm_derivative(_state(1.0, 2.0, psi, v, delta), _state(throttle, steer),
                                 _state(pitch), torch.tensor(c.constants(), dtype=F64))
    want = [v * math.cos(psi), v * math.sin(psi), v * math.tan(delta) / c.wheelbase,  # (1a)
            c.k_throttle * throttle - c.k_gravity * 9.81 * math.sin(pitch) - c.k_brake * v
            - c.k_friction * math.cos(pitch),  # (1b), sign(v) = 1
            c.k_steer * (c.steer_gain * steer - delta)]  # (1c)
    assert got.tolist() == pytest.approx(want, abs=1e-12)


def test_every_output_row_is_written(monkeypatch):
    # torch.empty handing out NaN memory: a row the rollout leaves unwritten shows as NaN
    full = torch.full

    def empty(*size, **kw):
        return full(size[0] if len(size) == 1 else size, math.nan, **kw)
    monkeypatch.setattr(torch, 'empty', empty)
    state = torch.zeros(1, 16)
    state[0, [3, 6, 8]] = 1.0  # identity rotation
    state[0, 9] = 2.0
    actions = torch.rand(4, 6, 2, generator=torch.Generator().manual_seed(2))
    out = kbm_mod.KBMModelFile().rollout(torch.zeros(1, 1), state, actions)
    assert not out.isnan().any()
    assert (out[..., 10:12] == 0.0).all()  # no lateral or vertical body speed


def test_scan_rollout_single_step_and_float32():
    state = torch.tensor([[0.0, 0.0, 0.1, 3.0, 0.1]])
    for t in (1, 2):
        actions = torch.tensor([[[0.5, -0.4]]]).expand(4, t, 2)
        error, _ = scan_vs_loop(KBMConfig(), state, actions, torch.zeros(1))
        assert error.max() < 1e-5


def test_one_step_equals_the_rollout_of_one_step():
    g = torch.Generator().manual_seed(3)
    model = _make()
    states = torch.rand(40, 5, generator=g, dtype=F64) * 4.0 - 1.0
    actions = torch.rand(40, 2, generator=g, dtype=F64) * 3.0 - 1.0
    pitch = torch.rand(40, generator=g, dtype=F64) * 0.4 - 0.2
    step = model(states, actions, pitch)
    assert torch.allclose(step, model.rollout(states, actions[:, None], pitch)[:, 0], atol=1e-12)
    shared = model(states[:1], actions, pitch)  # one state, K actions
    assert shared.shape == (40, 5)


POSITIVE = '^wheelbase, dt and max_steer must be positive$'
GAINS = '^k_throttle, k_brake, k_friction, k_gravity, k_steer must be >= 0$'
SPEEDS = '^min_speed must be below max_speed$'


@pytest.mark.parametrize('bad, message', [
    ({'wheelbase': 0.0}, POSITIVE), ({'dt': 0.0}, POSITIVE), ({'max_steer': 0.0}, POSITIVE),
    ({'wheelbase': -1.0}, POSITIVE), ({'k_throttle': -1e-9}, GAINS), ({'k_brake': -1e-9}, GAINS),
    ({'k_friction': -1e-9}, GAINS), ({'k_gravity': -1e-9}, GAINS), ({'k_steer': -1e-9}, GAINS),
    ({'min_speed': 5.0, 'max_speed': 5.0}, SPEEDS),
    ({'min_speed': 6.0, 'max_speed': 5.0}, SPEEDS)])
def test_config_rejects_non_physical_constants(bad, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(KBMConfig(), **bad)


def test_config_is_immutable():
    # shared as a default argument (KinematicBicycle, KBMModelFile): no caller may change it
    with pytest.raises(dataclasses.FrozenInstanceError):
        KBMConfig().wheelbase = 2.0


def test_config_accepts_the_boundary_values():
    # zero gains are physical (no friction, no gravity term ...); small positive sizes too
    edge = dataclasses.replace(KBMConfig(), wheelbase=1e-3, dt=1e-3, max_steer=1e-3,
                               min_speed=-1e-3, max_speed=0.0, **PHYSICS_OFF, k_steer=0.0)
    assert edge.constants() == [1e-3, 0.0, 0.0, 0.0, 0.0, 0.0, -0.52]
    assert KBMConfig().constants() == [3.0, 1.7621, 0.1234, 0.2230, 0.4521, 0.9570, -0.52]
    # the limits of torch_mpc's KBM: |delta| <= 0.52 rad, |v| <= 20 m/s
    assert (KBMConfig().max_steer, KBMConfig().min_speed, KBMConfig().max_speed) == (
        0.52, -20.0, 20.0)


def test_the_model_file_scripts_with_encode_and_rollout():
    model = kbm_mod.KBMModelFile()
    scripted = torch.jit.script(model)
    state = torch.zeros(2, 16)
    state[:, [3, 6, 8]] = 1.0
    state[:, 9] = torch.tensor([1.0, 3.0])
    context = scripted.encode(state, torch.zeros(2, 3, 8, 8), torch.zeros(2, 7, 8, 8))
    assert torch.equal(context, model.encode(state, None, None))
    actions = torch.rand(2, 5, 2, generator=torch.Generator().manual_seed(1))
    torch.testing.assert_close(scripted.rollout(context, state, actions),
                               model.rollout(context, state, actions))
