"""Physics-informed losses and augmentation (paper Eq. 2, III-D) as pure functions."""

import dataclasses
import math

import pytest
import torch

from piaug_nav.core.dynamics.kbm import KBMConfig, KBMModelFile
from piaug_nav.core.dynamics.network import NetworkConfig, PIAugNet
from piaug_nav.core.training import losses
from piaug_nav.core.training.config import TrainConfig
from piaug_nav.core.training.stats import Statistics
from piaug_nav.core.training.train import batch_loss, get_lr, Predictor

SMALL = NetworkConfig(latent=8, gru_hidden=8, action_hidden=4, state_hidden=8,
                      conv_channels=(2, 2, 2, 2))


def _states(b=5, seed=0):
    g = torch.Generator().manual_seed(seed)
    yaw, pitch = torch.rand(b, generator=g) * 6 - 3, torch.rand(b, generator=g) * 0.2 - 0.1
    s = torch.zeros(b, 16, dtype=torch.float64)
    cy, sy, cp, sp = torch.cos(yaw), torch.sin(yaw), torch.cos(-pitch), torch.sin(-pitch)
    s[:, 0:3] = torch.randn(b, 3, generator=g, dtype=torch.float64)
    s[:, 3], s[:, 4], s[:, 5], s[:, 6], s[:, 7] = cy * cp, -sy, sy * cp, cy, -sp
    s[:, 9:15] = torch.randn(b, 6, generator=g, dtype=torch.float64)
    s[:, 9] = 1.0 + torch.rand(b, generator=g)
    s[:, 15] = 0.3 * torch.rand(b, generator=g) - 0.15
    return s


def _actions(b=5, t=7, seed=1):
    g = torch.Generator().manual_seed(seed)
    return torch.stack([torch.rand(b, t, generator=g), 2 * torch.rand(b, t, generator=g) - 1],
                       dim=-1).double()


def test_augmentation_scales_exactly_the_six_velocity_components():
    state = _states()
    before = state.clone()
    scales = torch.tensor([2.5, 3.0, 3.3, 3.9, 4.0], dtype=torch.float64)
    out = losses.augment(state, scales)
    assert torch.equal(state, before)  # the raw batch is not touched
    assert torch.equal(out[:, 9:15], state[:, 9:15] * scales[:, None])
    keep = [i for i in range(16) if not 9 <= i < 15]
    assert torch.equal(out[:, keep], state[:, keep])  # p, r6 and delta unchanged


def test_scales_are_one_per_sequence_from_u_2_5_4_and_seeded():
    g = torch.Generator().manual_seed(3)
    s = losses.sample_scales(4000, 2.5, 4.0, g)
    assert s.shape == (4000,) and s.min() >= 2.5 and s.max() < 4.0
    assert abs(s.mean().item() - 3.25) < 0.03
    assert torch.equal(s[:5], losses.sample_scales(5, 2.5, 4.0,
                                                   torch.Generator().manual_seed(3)))


def test_b_p_shares_actions_and_observations_with_b_d():
    torch.manual_seed(0)
    net = PIAugNet(SMALL).eval()
    with torch.no_grad():  # normalisation statistics that are not the identity
        for name in ('image', 'maps', 'state'):
            getattr(net, f'{name}_mean').uniform_(0.2, 0.8)
            getattr(net, f'{name}_std').uniform_(0.5, 2.0)
        for encoder in (net.image_encoder, net.maps_encoder):  # 2-channel convolutions of
            for layer in encoder:  # a fresh net pass no pixel (every ReLU dead): bias them
                if isinstance(layer, torch.nn.Conv2d):
                    layer.bias.fill_(1.0)
    state = _states(3).float()
    state_aug = losses.augment(state, torch.full((3,), 3.0))
    image, maps = torch.rand(3, 3, 128, 128), torch.rand(3, 7, 64, 64)
    for encoder, x in ((net.image_encoder, image), (net.maps_encoder, maps)):
        features = encoder(x)  # the check below can see the observations
        assert (features[0] - features[1]).abs().max() > 1e-3
    shared = losses.encode_shared(net, [state, state_aug], image, maps)
    torch.testing.assert_close(shared[0], net.encode(state, image, maps))
    torch.testing.assert_close(shared[1], net.encode(state_aug, image, maps))


def test_physics_loss_is_zero_when_the_network_reproduces_the_kbm():
    config = KBMConfig(wheelbase=2.1, k_steer=5.0)
    stub = KBMModelFile(config).double()  # a "network" that returns the KBM rollout
    state, actions = _states(), _actions()
    predicted = stub.rollout(torch.zeros(5, 1, dtype=torch.float64), state, actions)
    constants = torch.tensor(config.constants(), dtype=torch.float64)
    labels = losses.kbm_labels(state, actions, constants, config)
    scale = torch.ones(5, dtype=torch.float64)
    assert losses.physics_loss(predicted, labels, scale).item() < 1e-20
    moved = predicted.clone()
    moved[..., 0] += 0.1  # 10 cm off in x at every step: L_P = 0.01
    assert math.isclose(losses.physics_loss(moved, labels, scale).item(), 0.01, rel_tol=1e-9)
    # divided by the scale: 0.1 m over a scale of 2 m is 0.05, squared 0.0025
    assert math.isclose(losses.physics_loss(moved, labels, 2 * scale).item(), 0.0025,
                        rel_tol=1e-9)


def test_physics_loss_wraps_yaw():
    labels = torch.zeros(1, 1, 5, dtype=torch.float64)
    labels[..., 2] = math.pi - 0.01
    state = _states(1)[:, None]
    c, s = math.cos(-math.pi + 0.01), math.sin(-math.pi + 0.01)
    state[..., :2] = 0.0
    state[..., 3], state[..., 4], state[..., 5], state[..., 6], state[..., 7:9] = c, -s, s, c, 0
    state[..., 9], state[..., 15] = 0.0, 0.0
    loss = losses.physics_loss(state, labels, torch.ones(5, dtype=torch.float64))
    assert loss.item() == pytest.approx(0.02 ** 2, rel=1e-6)


def test_data_loss_is_the_scaled_squared_norm():
    targets = torch.full((2, 3, 16), 0.5)
    predicted = targets.clone()
    assert losses.data_loss(predicted, targets, torch.ones(16)).item() == 0.0
    predicted[..., 0] = 2.5  # 2 off in one dimension over a scale of 2: 1 at every step
    assert losses.data_loss(predicted, targets, torch.full((16,), 2.0)).item() == 1.0
    assert losses.total_loss(torch.tensor(1.0), torch.tensor(3.0), 0.5).item() == 2.5


class _Batch:
    def __init__(self, b=4, t=5):
        torch.manual_seed(2)
        self.state = _states(b).float()
        self.actions = _actions(b, t).float()
        self.targets = self.state[:, None].repeat(1, t, 1) + 0.1
        self.image, self.maps = torch.rand(b, 3, 128, 128), torch.rand(b, 7, 64, 64)


def _gradients(method, scales, state_p=None):
    torch.manual_seed(0)
    net = PIAugNet(SMALL)
    cfg = TrainConfig(method=method, network=SMALL)
    stats = Statistics({}, torch.ones(16), torch.ones(5), 0)
    b = _Batch()
    constants = torch.tensor(KBMConfig().constants())
    if state_p is None:
        loss, _, _ = batch_loss(Predictor(net, method != 'vanilla'), b, scales, cfg, stats,
                                constants, KBMConfig())
    else:  # call the predictor directly with a hand-made B_P
        predicted, _ = Predictor(net, False)(b.state, state_p, b.image, b.maps, b.actions)
        loss = losses.data_loss(predicted, b.targets, torch.ones(16))
    loss.backward()
    return torch.cat([p.grad.flatten() for p in net.parameters()])


def test_vanilla_ignores_b_p_whatever_it_holds():
    assert TrainConfig(method='vanilla', lambda_pi=5.0).lambda_used == 0.0
    reference = _gradients('vanilla', torch.full((4,), 3.0))
    assert torch.equal(reference, _gradients('vanilla', torch.full((4,), float('nan'))))
    assert torch.equal(reference, _gradients('vanilla', None, torch.randn(4, 16) * 1e6))
    assert torch.equal(reference, _gradients('vanilla', None, torch.full((4, 16), math.nan)))
    # the same batch under PIAug does depend on B_P (so the test above can fail)
    piaug = _gradients('piaug', torch.full((4,), 3.0))
    assert not torch.allclose(piaug, _gradients('piaug', torch.full((4,), 2.5)))
    assert not torch.allclose(piaug, reference)


def test_learning_rate_warms_up_then_decays_to_min_lr():
    cfg = dataclasses.replace(TrainConfig(), lr=1e-3, min_lr=1e-4, warmup_steps=10)
    assert get_lr(0, 100, cfg) == pytest.approx(1e-4)
    assert get_lr(9, 100, cfg) == pytest.approx(1e-3)
    assert get_lr(100, 100, cfg) == pytest.approx(1e-4)
    assert get_lr(55, 100, cfg) == pytest.approx(5.5e-4)


class _KBMOracle:
    """A 'network' that predicts the KBM rollout of whatever B_P state it is given."""

    def __init__(self, config):
        self.kbm, self.seen = KBMModelFile(config).double(), {}

    def __call__(self, state, state_p, image, maps, actions):
        self.seen['state_p'] = state_p
        zeros = torch.zeros(len(state), 1, dtype=torch.float64)
        predicted = self.kbm.rollout(zeros, state, actions)
        return predicted, None if state_p is None else self.kbm.rollout(zeros, state_p, actions)


@pytest.mark.parametrize('method', ['piaug', 'pinn'])
def test_batch_loss_labels_b_p_with_the_kbm_of_the_state_the_network_saw(method):
    # Eq. 2b-2d wiring: the network's B_P input and the KBM labels come from the same state,
    # X_AUG for PIAug (III-D), the raw X for PINN. With the KBM as the network, L_P is then
    # 0; labelling the raw state instead of X_AUG (or the reverse) makes it large.
    config = KBMConfig()
    b = _Batch()
    b.state, b.actions, b.targets = b.state.double(), b.actions.double(), b.targets.double()
    scales = torch.tensor([2.5, 3.0, 3.5, 4.0], dtype=torch.float64)
    cfg = TrainConfig(method=method, network=SMALL).with_lambda(0.5)
    stats = Statistics({}, torch.ones(16, dtype=torch.float64),
                       torch.ones(5, dtype=torch.float64), 0)
    constants = torch.tensor(config.constants(), dtype=torch.float64)
    oracle = _KBMOracle(config)
    loss, l_d, l_p = batch_loss(oracle, b, scales, cfg, stats, constants, config)
    want_p = losses.augment(b.state, scales) if method == 'piaug' else b.state
    assert torch.equal(oracle.seen['state_p'], want_p), 'B_P is X_AUG (PIAug) / X (PINN)'
    assert l_p.item() < 1e-20, 'the labels are the KBM of another state than B_P'
    assert loss.item() == pytest.approx(l_d.item() + 0.5 * l_p.item(), rel=1e-12)
    # the wrong wiring is visible: the other state's labels give a large L_P
    other = b.state if method == 'piaug' else losses.augment(b.state, scales)
    wrong = losses.kbm_labels(other, b.actions, constants, config)
    predicted_p = oracle(b.state, want_p, None, None, b.actions)[1]
    assert losses.physics_loss(predicted_p, wrong, stats.kbm_scale).item() > 1e-2


def test_each_method_trains_with_its_own_lambda_pi():
    cfg = TrainConfig(lambda_pi=0.7, lambda_pi_piaug=0.3)
    assert [dataclasses.replace(cfg, method=m).lambda_used
            for m in ('vanilla', 'pinn', 'piaug')] == [0.0, 0.7, 0.3]
    assert TrainConfig().lambda_pi == 1.0 and TrainConfig().lambda_pi_piaug == 0.5
    assert TrainConfig(method='pinn').with_lambda(0.2).lambda_used == 0.2
    piaug = TrainConfig(method='piaug').with_lambda(0.2)
    assert (piaug.lambda_used, piaug.lambda_pi) == (0.2, 1.0), "PINN's weight untouched"
    with pytest.raises(ValueError, match='vanilla has no physics loss'):
        TrainConfig(method='vanilla').with_lambda(0.2)
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match='lambda_pi_piaug'):
            TrainConfig(lambda_pi_piaug=bad)


@pytest.mark.parametrize('method, lambda_pi', [('piaug', 0.5), ('piaug', 0.25),
                                               ('pinn', 0.25)])
def test_lambda_pi_weighs_a_physics_loss_that_is_not_zero(method, lambda_pi):
    """Eq. 2f with L_P clearly above 0.

    For B_P the 'network' predicts the KBM rollout of the other state (the raw one for
    PIAug's X_AUG, an augmented one for PINN's raw X).
    """
    config = KBMConfig()
    b = _Batch()
    b.state, b.actions, b.targets = b.state.double(), b.actions.double(), b.targets.double()
    kbm = KBMModelFile(config).double()
    scales = torch.tensor([2.5, 3.0, 3.5, 4.0], dtype=torch.float64)

    def other_rollout(state, state_p, image, maps, actions):
        zeros = torch.zeros(len(state), 1, dtype=torch.float64)
        other = state if method == 'piaug' else losses.augment(state, scales)
        return kbm.rollout(zeros, state, actions), kbm.rollout(zeros, other, actions)
    # the other method's weight is 3: a loss that used it would be far off
    cfg = TrainConfig(method=method, network=SMALL, lambda_pi=3.0,
                      lambda_pi_piaug=3.0).with_lambda(lambda_pi)
    stats = Statistics({}, torch.ones(16, dtype=torch.float64),
                       torch.ones(5, dtype=torch.float64), 0)
    constants = torch.tensor(config.constants(), dtype=torch.float64)
    loss, l_d, l_p = batch_loss(other_rollout, b, scales, cfg, stats, constants, config)
    assert l_p.item() > 1e-2
    assert loss.item() == pytest.approx(l_d.item() + lambda_pi * l_p.item(), rel=1e-12)


def test_training_draws_the_configured_augmentation_scales(monkeypatch, tmp_path):
    """The PIAug train loop hands batch_loss scales from U(aug_low, aug_high), not others."""
    from helpers import tiny_bag

    from piaug_nav.core.config import load_config
    from piaug_nav.core.training import train as train_module
    (tmp_path / 'data').mkdir()
    data = tiny_bag.tiny_dataset(tmp_path / 'data')
    cfg = load_config(tiny_bag.train_params(tmp_path / 'train.yaml', epochs=1), 'train',
                      TrainConfig)
    cfg = dataclasses.replace(cfg, method='piaug', data=str(data), aug_low=1.7, aug_high=1.9,
                              out=str(tmp_path / 'm.pt'), checkpoint=str(tmp_path / 'm.ckpt'))
    seen = []
    real = train_module.batch_loss

    def spy(runner, b, scales, *args):
        seen.append(scales.clone())
        return real(runner, b, scales, *args)
    monkeypatch.setattr(train_module, 'batch_loss', spy)
    train_module.train(cfg, show_progress=False)
    drawn = torch.cat(seen)
    assert len(seen) >= 1 and drawn.numel() >= 2
    assert float(drawn.min()) >= 1.7 and float(drawn.max()) < 1.9
    assert float(drawn.std()) > 0, 'one scale per sequence, not one for all'


def test_physics_path_is_x_p_then_its_kbm_rollout_as_network_states():
    # B_P's path for the statistics: X_P, then Eq. 2b's KBM rollout mapped back to 16-d with
    # pitch, roll and z held (the KBM model file maps its rollout the same way)
    config = KBMConfig(wheelbase=2.4)
    state, actions = _states(4, seed=5), _actions(4, 6, seed=6)
    state[:, 2] = torch.tensor([0.5, -1.0, 2.0, 3.0], dtype=torch.float64)  # distinct z
    constants = torch.tensor(config.constants(), dtype=torch.float64)
    path = losses.physics_path(state, actions, constants, config)
    assert path.shape == (4, 7, 16) and path.dtype == torch.float64
    assert torch.equal(path[:, 0], state)
    want = KBMModelFile(config).double().rollout(torch.zeros(4, 1, dtype=torch.float64),
                                                 state, actions)
    torch.testing.assert_close(path[:, 1:], want, atol=1e-9, rtol=0)
    assert torch.equal(path[:, 1:, 2], state[:, 2:3].expand(4, 6)), 'z is held'
