"""The PIAug network: contract shapes, NN_OPT == NN, TorchScript == eager, physics gradients."""

import math

import pytest
import torch

from piaug_nav.core.config import load_config
from piaug_nav.core.dynamics import modelfile
from piaug_nav.core.dynamics.kbm import KinematicBicycle
from piaug_nav.core.dynamics.network import NetworkConfig, PIAugNet
from piaug_nav.core.dynamics.rotations import euler_to_matrix, matrix_to_r6
from piaug_nav.core.dynamics.state import network_to_kbm
from piaug_nav.core.paths import params_file
from piaug_nav.tools import cli


def _states(b, seed=0):
    g = torch.Generator().manual_seed(seed)
    r = euler_to_matrix(torch.rand(b, generator=g) * 6 - 3, 0.2 * torch.rand(b, generator=g) - 0.1,
                        0.2 * torch.rand(b, generator=g) - 0.1)
    return torch.cat([torch.randn(b, 3, generator=g) * 5, matrix_to_r6(r),
                      torch.rand(b, 1, generator=g) * 5 + 1, torch.randn(b, 5, generator=g) * 0.1,
                      torch.randn(b, 1, generator=g) * 0.1], dim=-1)


def _obs(b, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(b, 3, 128, 128, generator=g), torch.rand(b, 7, 64, 64, generator=g)


def _actions(k, t, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(k, t, 2, generator=g) * torch.tensor([1.0, 2.0]) - torch.tensor([0, 1.0])


def _net(seed=0, **overrides):
    torch.manual_seed(seed)
    return PIAugNet(NetworkConfig(**overrides)).eval()


@pytest.mark.parametrize('decoder_hidden', [0, 32])
def test_shapes_and_nn_opt_equals_nn(decoder_hidden):
    net = _net(decoder_hidden=decoder_hidden)
    state, (image, maps), actions = _states(1), _obs(1), _actions(6, 9)
    with torch.no_grad():
        context = net.encode(state, image, maps)
        assert context.shape == (1, 128)
        shared = net.rollout(context, state, actions)
        k = 6
        repeated = net.encode(state.expand(k, 16), image.expand(k, -1, -1, -1),
                              maps.expand(k, -1, -1, -1))
        per_sample = net.rollout(repeated, state.expand(k, 16), actions)
    assert shared.shape == (6, 9, 16) and shared.is_contiguous()
    assert torch.allclose(shared, per_sample, atol=1e-5)
    assert not torch.allclose(shared[0], shared[1])  # different actions, different futures


def test_torchscript_file_equals_eager(tmp_path):
    net = _net(seed=3)
    net.set_normalisation('delta', torch.full((16,), 0.1), torch.full((16,), 0.05))
    loaded = modelfile.export_model(net, tmp_path / 'n.pt', dt=0.1, method='piaug',
                                    model_name='n', metadata=net.describe())
    assert loaded.context_size == 128
    assert loaded.metadata['normalisation']['delta']['std'] == pytest.approx([0.05] * 16)
    state, (image, maps), actions = _states(4, 1), _obs(4, 1), _actions(4, 7, 1)
    with torch.no_grad():
        eager = net(state, image, maps, actions)
        scripted = loaded.rollout(loaded.encode(state, image, maps), state, actions)
    assert torch.allclose(scripted, eager, atol=1e-6)


def test_zero_decoder_keeps_the_state_and_unit_delta_drives_forward():
    net = _net()
    last = net.readout
    with torch.no_grad():
        last.weight.zero_()
        last.bias.zero_()
    state, (image, maps), actions = _states(3, 2), _obs(3), _actions(3, 5)
    with torch.no_grad():
        out = net(state, image, maps, actions)
        assert torch.allclose(out, state.unsqueeze(1).expand(3, 5, 16), atol=1e-6)
        last.bias[0] = 1.0  # +1 m per step along the initial heading
        out = net(state, image, maps, actions)
    yaw = torch.atan2(state[:, 5], state[:, 3])
    steps = torch.arange(1, 6, dtype=torch.float32)
    assert torch.allclose(out[..., 0], state[:, :1] + steps * torch.cos(yaw)[:, None], atol=1e-5)
    assert torch.allclose(out[..., 1], state[:, 1:2] + steps * torch.sin(yaw)[:, None], atol=1e-5)


def test_prediction_is_invariant_to_position_and_heading():
    net = _net(seed=1)
    state, (image, maps), actions = _states(1, 4), _obs(1, 4), _actions(3, 6, 4)
    turn = 1.1
    rz = euler_to_matrix(torch.tensor(turn), torch.tensor(0.0), torch.tensor(0.0))
    moved = state.clone()
    moved[0, :3] = rz @ state[0, :3] + torch.tensor([10.0, -4.0, 2.0])
    moved[0, 3:9] = matrix_to_r6(rz @ matrix_to_r6_inverse(state[0, 3:9]))
    with torch.no_grad():
        a = net(state, image, maps, actions)
        b = net(moved, image, maps, actions)
    expected_xy = (rz[:2, :2] @ a[..., :2].unsqueeze(-1)).squeeze(-1) + torch.tensor([10.0, -4])
    assert torch.allclose(b[..., :2], expected_xy, atol=1e-4)
    assert torch.allclose(b[..., 9:], a[..., 9:], atol=1e-5)  # body velocities, delta
    yaw_a, yaw_b = network_to_kbm(a)[0][..., 2], network_to_kbm(b)[0][..., 2]
    assert torch.allclose(torch.remainder(yaw_b - yaw_a - turn + math.pi, 2 * math.pi),
                          torch.full_like(yaw_a, math.pi), atol=1e-4)


def matrix_to_r6_inverse(r6):
    """Return the 3x3 matrix whose first two columns are ``r6`` (exact rotations only)."""
    cols = r6.reshape(3, 2)
    return torch.stack([cols[:, 0], cols[:, 1], torch.linalg.cross(cols[:, 0], cols[:, 1])], -1)


def test_gradients_reach_every_parameter_through_a_physics_loss():
    net = _net(seed=2).train()
    state, (image, maps), actions = _states(4, 5), _obs(4, 5), _actions(4, 8, 5)
    x0, pitch, _ = network_to_kbm(state)
    labels = KinematicBicycle().rollout(x0, actions, pitch)  # Eq. (2b): X^KBM
    predicted, _, _ = network_to_kbm(net(state, image, maps, actions))  # Eq. (2c)
    loss = (predicted - labels).square().mean()  # Eq. (2d): L_P
    loss.backward()
    missing = [name for name, p in net.named_parameters()
               if p.grad is None or not bool(p.grad.abs().sum() > 0)]
    assert not missing, missing


def test_normalisation_and_config_validation():
    net = _net()
    with pytest.raises(ValueError, match='unknown'):
        net.set_normalisation('speed', torch.zeros(1), torch.ones(1))
    with pytest.raises(ValueError, match='std > 0'):
        net.set_normalisation('action', torch.zeros(2), torch.tensor([1.0, 0.0]))
    with pytest.raises(ValueError):
        NetworkConfig(conv_channels=(4, 8, 16, 32, 64, 64, 64))
    assert load_config(params_file('network.yaml'), 'network', NetworkConfig).gru_hidden == 128


def test_export_network_command(tmp_path, capsys):
    out = tmp_path / 'untrained.pt'
    assert cli.main(['export', 'network', '--method', 'vanilla', '--out', str(out)]) == 0
    loaded = modelfile.load_model(out)
    assert loaded.method == 'vanilla' and 'untrained' in loaded.metadata['data']
    assert 'piaug export network --out' in out.with_suffix('.md').read_text()


@pytest.mark.parametrize('decoder_hidden', [0, 32])
def test_fast_rollout_equals_the_nn_gru_rollout(decoder_hidden):
    """Without autograd the GRU runs step by step at the GEMM floor: nn.GRU's numbers."""
    net = _net(seed=5, decoder_hidden=decoder_hidden)
    net.set_normalisation('action', torch.tensor([0.4, 0.1]), torch.tensor([0.3, 0.5]))
    net.set_normalisation('delta', torch.full((16,), 0.02), torch.full((16,), 0.3))
    state, (image, maps), actions = _states(5, 2), _obs(5, 2), _actions(5, 12, 2)
    for b in (1, 5):
        context = net.encode(state[:b], image[:b], maps[:b]).detach()
        with torch.enable_grad():
            reference = net.rollout(context, state[:b], actions)  # nn.GRU path
        with torch.no_grad():
            kept = context.clone()
            fast = net.rollout(context, state[:b], actions)
            if b == 1:  # K = 1: the expanded context is the tensor itself
                torch.testing.assert_close(net.rollout(context, state[:1], actions[:1]),
                                           fast[:1], atol=1e-5, rtol=0)
            assert torch.equal(context, kept)  # the context is read, never written
        assert reference.requires_grad and not fast.requires_grad
        torch.testing.assert_close(fast, reference.detach(), atol=1e-5, rtol=1e-5)


def _fp32_file(tmp_path):
    net = _net(seed=4)
    net.set_normalisation('delta', torch.full((16,), 0.01), torch.full((16,), 0.2))
    return modelfile.export_model(net, tmp_path / 'fp32.pt', dt=0.1, method='piaug',
                                  model_name='fp32', metadata={**net.describe(), 'data': 'x'})


def test_int8_file_honours_the_model_file_contract(tmp_path, capsys):
    fp32 = _fp32_file(tmp_path)
    out = tmp_path / 'int8.pt'
    assert cli.main(['export', 'network', '--from', str(fp32.path), '--precision', 'int8',
                     '--out', str(out)]) == 0
    q = modelfile.load_model(out)  # validated: interface, attributes, B = 1 equals B = K
    assert (q.method, q.dt, q.context_size) == ('piaug', 0.1, 128)
    assert q.metadata['precision'] == 'int8' and q.metadata['data'] == 'x'
    assert 'fp32.pt' in q.metadata['source'] and '--precision int8' in \
        out.with_suffix('.md').read_text()
    assert out.stat().st_size < fp32.path.stat().st_size / 2  # int8 weights
    assert 'quantized' in str(q.module.gru_hh._c.qualified_name).lower()
    state, (image, maps), actions = _states(1, 3), _obs(1, 3), _actions(16, 20, 3)
    with torch.inference_mode():
        a = fp32.rollout(fp32.encode(state, image, maps), state, actions)
        b = q.rollout(q.encode(state, image, maps), state, actions)
    assert b.shape == (16, 20, 16) and b.dtype == torch.float32 and torch.isfinite(b).all()
    # quantisation error, not a different model: positions within 0.1 m of fp32 over 2 s
    position_error = (a[..., :2] - b[..., :2]).norm(dim=-1)
    assert 0 < float(position_error.max()) < 0.1


def test_reexport_from_a_file_keeps_its_numbers(tmp_path, capsys):
    fp32 = _fp32_file(tmp_path)
    out = tmp_path / 're.pt'
    assert cli.main(['export', 'network', '--from', str(fp32.path), '--out', str(out)]) == 0
    again = modelfile.load_model(out)
    assert again.metadata['precision'] == 'fp32' and again.model_name == 're'
    state, (image, maps), actions = _states(1, 4), _obs(1, 4), _actions(8, 15, 4)
    with torch.inference_mode():
        a = fp32.rollout(fp32.encode(state, image, maps), state, actions)
        b = again.rollout(again.encode(state, image, maps), state, actions)
    torch.testing.assert_close(a, b, atol=1e-6, rtol=0)
    capsys.readouterr()
    int8 = tmp_path / 'int8.pt'
    assert cli.main(['export', 'network', '--from', str(fp32.path), '--precision', 'int8',
                     '--out', str(int8)]) == 0
    for argv in (['network', '--from', str(int8)], ['kbm', '--precision', 'int8'],
                 ['network', '--from', str(tmp_path / 'missing.pt')]):
        assert cli.main(['export', *argv, '--out', str(tmp_path / 'bad.pt')]) == 2
        assert 'error' in capsys.readouterr().err
    assert not (tmp_path / 'bad.pt').exists()


def test_tanh_in_sigmoid_form_is_tanh_within_float32_rounding():
    """``tanh_`` (2 sigmoid(2x) - 1, in place) and ``FastTanh`` against ATen's tanh."""
    from piaug_nav.core.dynamics.network import FastTanh, tanh_
    x = torch.cat([torch.linspace(-20, 20, 400_001), torch.linspace(-1e-3, 1e-3, 10_001)])
    y = x.clone()
    assert tanh_(y) is y  # in place
    ulp = torch.finfo(torch.float32).eps  # of 1, the size of tanh's largest values
    assert float((y - torch.tanh(x)).abs().max()) <= 2 * ulp
    assert float(y.abs().max()) <= 1.0
    kept = x.clone()
    with torch.no_grad():
        fast = FastTanh()(x)
    assert torch.equal(x, kept) and torch.equal(fast, y)  # the module keeps its input
    with torch.enable_grad():  # training: ATen's tanh and its gradient, exactly
        leaf = x[:1000].clone().requires_grad_()
        out = FastTanh()(leaf)
        assert torch.equal(out, torch.tanh(leaf))
        out.sum().backward()
    torch.testing.assert_close(leaf.grad, 1 - torch.tanh(x[:1000]) ** 2)


def test_fast_rollout_holds_no_input_gates_of_all_steps_at_once():
    """The input gates are made per step, never one (T K, 3H) tensor for the whole call.

    Its fresh pages cost as much as the recurrent products (rollout_bench.md); the call's
    peak memory stays far below one such tensor.
    """
    from piaug_nav.tools.bench.common import peak_memory
    net = _net(seed=2)
    k, t = 512, 50
    state, (image, maps), actions = _states(1), _obs(1), _actions(k, t)
    with torch.no_grad():
        context = net.encode(state, image, maps)
        peak = peak_memory(lambda: net.rollout(context, state, actions))
    all_steps = t * k * 3 * net.config.gru_hidden * 4  # bytes of float32 (T K, 3H) gates
    outputs = 3 * t * k * 16 * 4  # the encoded actions, the states and their (K, T) copy
    assert peak < outputs + all_steps / 8, (peak, all_steps)
