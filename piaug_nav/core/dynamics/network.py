"""The PIAug multimodal dynamics network (paper III-B), deterministic, behind the model contract.

Modelled on the TartanDrive world model (TARTANDRIVE.md §4.1): CNN encoders for the FPV image
(3x128x128) and the local maps (7x64x64: RGB 3 + height min, max, mean, std), a state encoder,
a fusion MLP that gives the initial hidden state h0 of a GRU driven by an action encoder
(MLP 2->16->16), and a decoder to normalised 16-d state deltas that are accumulated
(cumsum) onto the initial state. ``encode`` returns h0 as the context (Z = gru_hidden), so
``rollout`` with B = 1 is NN_OPT: one encoding shared by all K action sequences.

Two choices beyond TartanDrive, both for generalisation and speed:
- the network works in the *initial heading frame* (translated to the initial position and
  rotated by -yaw0 about z): dynamics do not depend on where the vehicle is or which way it
  faces, so the encoders never see absolute position or yaw; the outputs are mapped back.
- the GRU runs once over the whole encoded action sequence, time-major (the layout oneDNN and
  cuDNN handle well; batch-first was ~10x slower on CPU here), and the per-step decoder is a
  linear readout by default (``decoder_hidden = 0``) so that it stays light next to the GRU.
Normalisation statistics are buffers (identity by default; set by training with
:meth:`PIAugNet.set_normalisation`); inputs and outputs are in physical units.
"""

import dataclasses
from typing import Any, Dict, Sequence, Tuple

import torch
from torch import nn, Tensor

from piaug_nav.core.config import flatten
from piaug_nav.core.dynamics.contract import check_rollout, IMAGE_SHAPE, MAPS_SHAPE
from piaug_nav.core.dynamics.state import ACTION_DIM, STATE_DIM

NORMALISED = {'state': STATE_DIM, 'action': ACTION_DIM, 'image': IMAGE_SHAPE[0],
              'maps': MAPS_SHAPE[0], 'delta': STATE_DIM}


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    """Sizes of the network (TartanDrive: latent 128, GRU hidden 128, action MLP 2->16->16)."""

    latent: int = 128  # image and map encoder outputs
    gru_hidden: int = 128  # = context size Z
    action_hidden: int = 16
    state_hidden: int = 64
    conv_channels: Tuple[int, ...] = (4, 8, 16, 32)  # conv3x3 + ReLU + maxpool2 blocks
    decoder_hidden: int = 0  # 0 = linear readout of the GRU state
    dt: float = 0.1  # s, the step the network is trained for

    def __post_init__(self) -> None:
        sizes = (self.latent, self.gru_hidden, self.action_hidden, self.state_hidden)
        if min(sizes) < 1 or self.decoder_hidden < 0 or not self.conv_channels:
            raise ValueError('sizes must be positive (decoder_hidden >= 0)')
        if 2 ** len(self.conv_channels) > MAPS_SHAPE[1] or self.dt <= 0:
            raise ValueError(f'at most {MAPS_SHAPE[1].bit_length() - 1} conv blocks; dt > 0')


def conv_encoder(in_channels: int, size: int, channels: Sequence[int], latent: int) -> nn.Module:
    """Return TartanDrive's DownsampleBlocks (conv3x3, ReLU, maxpool2) and a Linear to latent."""
    layers = []
    for out_channels in channels:
        layers += [nn.Conv2d(in_channels, out_channels, 3, padding=1), nn.ReLU(),
                   nn.MaxPool2d(2)]
        in_channels = out_channels
    cells = (size // 2 ** len(channels)) ** 2
    return nn.Sequential(*layers, nn.Flatten(), nn.Linear(in_channels * cells, latent))


def mlp(sizes: Sequence[int], activation: Any = nn.Tanh) -> nn.Sequential:
    """Return Linear layers of ``sizes`` with ``activation`` after each."""
    layers = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), activation()]
    return nn.Sequential(*layers)


def heading_frame(state: Tensor) -> Tuple[Tensor, Tensor, Tensor]:
    """Return (state in its own initial heading frame, cos yaw0, sin yaw0) of (B, 16) states."""
    yaw = torch.atan2(state[:, 5], state[:, 3])  # ZYX yaw = atan2(R10, R00)
    c, s = torch.cos(yaw), torch.sin(yaw)
    r6 = state[:, 3:9]
    rows = torch.stack([c * r6[:, 0] + s * r6[:, 2], c * r6[:, 1] + s * r6[:, 3],
                        c * r6[:, 2] - s * r6[:, 0], c * r6[:, 3] - s * r6[:, 1]], dim=-1)
    return torch.cat([torch.zeros_like(state[:, :3]), rows, state[:, 7:]], dim=-1), c, s


def rotate_channels(x: Tensor, c: Tensor, s: Tensor) -> Tensor:
    """
    Rotate (..., 16) heading-frame vectors back to the world by yaw0 (cos c, sin s).

    Rz(yaw0) acts on the x, y components of p and on the first two rows of R
    (r6 pairs (r00, r10) and (r01, r11)); everything else is body-frame or scalar. It is
    linear, so it applies to deltas and to the decoder's weights alike.
    """
    a, b = x[..., 0], x[..., 1]
    r00, r01, r10, r11 = x[..., 3], x[..., 4], x[..., 5], x[..., 6]
    rotated = torch.stack([c * a - s * b, s * a + c * b, x[..., 2], c * r00 - s * r10,
                           c * r01 - s * r11, s * r00 + c * r10, s * r01 + c * r11], dim=-1)
    return torch.cat([rotated, x[..., 7:]], dim=-1)


def tanh_(x: Tensor) -> Tensor:
    """Return x overwritten with tanh(x) = 2 sigmoid(2x) - 1 (exact in real arithmetic).

    On CPU ATen's sigmoid is several times cheaper than its tanh (measured 0.2 against 2 ns
    per element at (2048, 128), AVX512 EPYC), so the four cheap passes win; the two agree to
    within a few float32 ulps of 1 (``test_dynamics_network``).
    """
    return x.mul_(2.0).sigmoid_().mul_(2.0).sub_(1.0)


class FastTanh(nn.Module):
    """``nn.Tanh``; without autograd as 2 sigmoid(2x) - 1 (:func:`tanh_`, input kept)."""

    def forward(self, x: Tensor) -> Tensor:
        if torch.is_grad_enabled():
            return torch.tanh(x)
        return tanh_(torch.mul(x, 1.0))


class PIAugNet(nn.Module):
    """The network: ``encode`` -> context h0, ``rollout`` -> (K, T, 16); ``forward`` = both."""

    def __init__(self, config: NetworkConfig = NetworkConfig()) -> None:
        super().__init__()
        self.config = config
        ch = config.conv_channels
        self.image_encoder = conv_encoder(IMAGE_SHAPE[0], IMAGE_SHAPE[1], ch, config.latent)
        self.maps_encoder = conv_encoder(MAPS_SHAPE[0], MAPS_SHAPE[1], ch, config.latent)
        self.state_encoder = mlp([STATE_DIM, config.state_hidden, config.state_hidden])
        self.fusion = mlp([2 * config.latent + config.state_hidden, config.gru_hidden])
        # run for all K T actions at inference: its tanh is the sigmoid form (FastTanh)
        self.action_encoder = mlp([ACTION_DIM, config.action_hidden, config.action_hidden],
                                  FastTanh)
        self.gru = nn.GRU(config.action_hidden, config.gru_hidden)  # time-major
        sizes = [config.gru_hidden] + ([config.decoder_hidden] if config.decoder_hidden else [])
        self.decoder = mlp(sizes, nn.ReLU)  # empty (identity) for a linear readout
        self.readout = nn.Linear(sizes[-1], STATE_DIM)  # normalised heading-frame deltas
        for name, size in NORMALISED.items():
            self.register_buffer(f'{name}_mean', torch.zeros(size))
            self.register_buffer(f'{name}_std', torch.ones(size))

    def set_normalisation(self, name: str, mean: Tensor, std: Tensor) -> None:
        """Set the (size,) mean and std of 'state', 'action', 'image', 'maps' or 'delta'."""
        if name not in NORMALISED:
            raise ValueError(f'unknown normalisation {name!r}; one of {", ".join(NORMALISED)}')
        mean, std = torch.as_tensor(mean).float(), torch.as_tensor(std).float()
        if mean.shape != (NORMALISED[name],) or std.shape != mean.shape or (std <= 0).any():
            raise ValueError(f'{name} normalisation needs ({NORMALISED[name]},) mean, std > 0')
        getattr(self, f'{name}_mean').copy_(mean)
        getattr(self, f'{name}_std').copy_(std)

    def describe(self) -> Dict[str, Any]:
        """Return the JSON-ready metadata: sizes, normalisation, parameter count."""
        norm = {name: {'mean': getattr(self, f'{name}_mean').tolist(),
                       'std': getattr(self, f'{name}_std').tolist()} for name in NORMALISED}
        return {'network': flatten(self.config), 'normalisation': norm,
                'parameters': sum(p.numel() for p in self.parameters()),
                'frame': 'initial heading frame; outputs mapped back to the world'}

    @torch.jit.export
    def encode(self, state: Tensor, image: Tensor, maps: Tensor) -> Tensor:
        """Return h0 (B, Z) of state (B, 16), image (B, 3, 128, 128), maps (B, 7, 64, 64)."""
        local, _, _ = heading_frame(state)
        image = (image - self.image_mean[:, None, None]) / self.image_std[:, None, None]
        maps = (maps - self.maps_mean[:, None, None]) / self.maps_std[:, None, None]
        z = torch.cat([self.image_encoder(image), self.maps_encoder(maps),
                       self.state_encoder((local - self.state_mean) / self.state_std)], dim=-1)
        return self.fusion(z)

    @torch.jit.export
    def rollout(self, context: Tensor, state: Tensor, actions: Tensor) -> Tensor:
        """Return (K, T, 16) states of context and state (B in {1, K}), actions (K, T, 2).

        With gradients (training) the GRU runs as ``nn.GRU``; without (inference, every model
        file call) as :meth:`fast_rollout`, the same numbers at the GEMM floor.
        """
        k = check_rollout(context, state, actions)
        if not torch.is_grad_enabled():
            return self.fast_rollout(context, state, actions)
        _, c, s = heading_frame(state)
        u = (actions.transpose(0, 1) - self.action_mean) / self.action_std  # (T, K, 2)
        h0 = context.expand(k, context.shape[1]).unsqueeze(0).contiguous()
        hidden, _ = self.gru(self.action_encoder(u), h0)  # (T, K, H), one call for all steps
        features = self.decoder(hidden)  # (T, K, F)
        weight, bias = self._readout(state, c, s)
        if state.shape[0] == 1:  # NN_OPT: one readout matrix for all K samples
            t, f = features.shape[0], features.shape[2]
            states = torch.addmm(bias[0], features.reshape(t * k, f), weight[0]).view(t, k, 16)
            states[0] += state[0]
            for i in range(1, t):  # in-place running sum: ~10x faster than cumsum(dim=0) on CPU
                states[i] += states[i - 1]
            return states.transpose(0, 1).contiguous()  # (K, T, 16)
        delta = torch.baddbmm(bias.unsqueeze(1), features.transpose(0, 1), weight)  # (K, T, 16)
        return state.unsqueeze(1) + torch.cumsum(delta, 1)

    def _readout(self, state: Tensor, c: Tensor, s: Tensor) -> Tuple[Tensor, Tensor]:
        """Return the readout folded with delta_world = Rz(yaw0) (readout(f) * std + mean).

        :return: weight (B, F, 16) and bias (B, 16)
        """
        b = state.shape[0]
        w_t = (self.readout.weight * self.delta_std[:, None]).t()  # (F, 16)
        weight = rotate_channels(w_t.expand(b, w_t.shape[0], 16), c[:, None], s[:, None])
        bias = rotate_channels((self.readout.bias * self.delta_std + self.delta_mean)
                               .expand(b, 16), c, s)  # (B, 16)
        return weight, bias

    def input_projection(self, x: Tensor, out: Tensor) -> Tensor:
        """Return the GRU's input gates (N, 3H) of encoded actions (N, A), hidden biases folded.

        x W_ih^T + b_ih + [b_hr, b_hz, 0]: the reset and update gates add both biases, so
        they are added here with the input's; b_hn (scaled by r) is added per step. Written
        into ``out`` when the kernel allows.
        """
        hid = self.gru.weight_hh_l0.shape[1]
        b_hh = self.gru.bias_hh_l0
        bias = self.gru.bias_ih_l0 + torch.cat([b_hh[:2 * hid], torch.zeros_like(b_hh[:hid])])
        return torch.addmm(bias, x, self.gru.weight_ih_l0.t(), out=out)

    def recurrent_projection(self, h: Tensor, out: Tensor) -> Tensor:
        """Return h W_hh^T (K, 3H) (no bias), written into ``out`` when the kernel allows."""
        return torch.mm(h, self.gru.weight_hh_l0.t(), out=out)

    def candidate_bias(self) -> Tensor:
        """Return b_hn (H,), the hidden bias of the candidate gate (scaled by r per step)."""
        hid = self.gru.weight_hh_l0.shape[1]
        return self.gru.bias_hh_l0[2 * hid:]

    @torch.jit.export
    def fast_rollout(self, context: Tensor, state: Tensor, actions: Tensor) -> Tensor:
        """
        ``rollout`` without autograd, near the GEMM floor: nn.GRU's equations step by step.

        The action encoder runs once for all T steps ((T K, 2) -> (T K, A), small); each step
        is then the input projection (K, A) x (A, 3H) and the recurrent product (K, H) x
        (H, 3H) plus in-place pointwise passes, all into buffers allocated once (PyTorch's
        GRU: r, z = sigmoid(gi + gh), n = tanh(gi_n + r (gh_n + b_hn)), h' = n + z (h - n)),
        and the readout is accumulated into the output as the steps go. Two measured choices
        (``docs/results/rollout_bench.md``): the input gates are made per step, not for all
        T at once, because a (T K, 3H) tensor (157 MB at K = 2048, T = 50) is fresh memory
        from the kernel at every call (page faults cost about as much as the recurrent
        products); tanh is computed as 2 sigmoid(2x) - 1 (:func:`tanh_`), a few times
        cheaper than ATen's tanh on CPU and equal to it within float32 rounding.
        """
        k = check_rollout(context, state, actions)
        _, c, s = heading_frame(state)
        t, hid = actions.shape[1], context.shape[1]
        u = (actions.transpose(0, 1) - self.action_mean) / self.action_std  # (T, K, 2)
        e = self.action_encoder(u.reshape(t * k, 2)).view(t, k, -1)  # (T, K, A)
        b_hn = self.candidate_bias()
        # a buffer of its own: h is updated in place, the context must not be (K = 1 aliases)
        h = torch.empty(k, hid, dtype=context.dtype, device=context.device)
        h.copy_(context.expand(k, hid))
        gi = torch.empty(k, 3 * hid, dtype=h.dtype, device=h.device)
        gh = torch.empty(k, 3 * hid, dtype=h.dtype, device=h.device)
        rz = torch.empty(k, 2 * hid, dtype=h.dtype, device=h.device)
        n = torch.empty(k, hid, dtype=h.dtype, device=h.device)
        weight, bias = self._readout(state, c, s)
        b = state.shape[0]
        out = torch.empty(t, k, 16, dtype=h.dtype, device=h.device)
        for i in range(t):
            gi = self.input_projection(e[i], gi)
            gh = self.recurrent_projection(h, gh)
            torch.add(gi[:, :2 * hid], gh[:, :2 * hid], out=rz).sigmoid_()
            hn = gh[:, 2 * hid:].add_(b_hn)
            tanh_(torch.addcmul(gi[:, 2 * hid:], rz[:, :hid], hn, out=n))
            torch.lerp(n, h, rz[:, hid:], out=h)  # h' = n + z (h - n)
            f = self.decoder(h)
            if b == 1:
                torch.addmm(state[0] if i == 0 else out[i - 1], f, weight[0], out=out[i])
            else:
                torch.add(state if i == 0 else out[i - 1],
                          torch.bmm(f.unsqueeze(1), weight).squeeze(1), out=out[i])
        # the readout bias, once per step, summed: step i carries (i + 1) of it
        steps = torch.arange(1, t + 1, dtype=h.dtype, device=h.device)[:, None, None]
        out.addcmul_(steps, bias.unsqueeze(0))
        return out.transpose(0, 1).contiguous()  # (K, T, 16)

    def forward(self, state: Tensor, image: Tensor, maps: Tensor, actions: Tensor) -> Tensor:
        """Return ``rollout(encode(state, image, maps), state, actions)``."""
        return self.rollout(self.encode(state, image, maps), state, actions)


class QuantizedPIAugNet(PIAugNet):
    """
    A PIAugNet with dynamic int8 quantisation of its GRU and linear layers (CPU, fbgemm/x86).

    The GRU becomes two quantised linear layers, the input projection (biases folded as in
    :meth:`PIAugNet.input_projection`) and the recurrent product, driven by the same
    :meth:`PIAugNet.fast_rollout`; every other Linear except the readout (folded with the
    heading rotation, 128 x 16) is quantised too (weights int8 per tensor, activations
    quantised per call). Convolutions stay float. Same contract, inference only.
    """

    def __init__(self, net: PIAugNet) -> None:
        super().__init__(net.config)
        self.load_state_dict(net.state_dict())
        gru, hid = self.gru, net.config.gru_hidden
        ih = nn.Linear(gru.input_size, 3 * hid)
        hh = nn.Linear(hid, 3 * hid, bias=False)
        with torch.no_grad():
            ih.weight.copy_(gru.weight_ih_l0)
            ih.bias.copy_(gru.bias_ih_l0 + torch.cat([gru.bias_hh_l0[:2 * hid],
                                                      torch.zeros(hid)]))
            hh.weight.copy_(gru.weight_hh_l0)
        self.gru_ih, self.gru_hh = ih, hh
        self.register_buffer('gru_bias_hn', gru.bias_hh_l0[2 * hid:].detach().clone())
        del self.gru
        names = {name for name, m in self.named_modules()
                 if isinstance(m, nn.Linear) and name != 'readout'}
        torch.ao.quantization.quantize_dynamic(self.eval(), names, dtype=torch.qint8,
                                               inplace=True)

    @torch.jit.export
    def rollout(self, context: Tensor, state: Tensor, actions: Tensor) -> Tensor:
        """Return (K, T, 16) states, as :meth:`PIAugNet.rollout` (always the fast path)."""
        return self.fast_rollout(context, state, actions)

    def input_projection(self, x: Tensor, out: Tensor) -> Tensor:
        """Return the int8 input projection (biases folded; a new tensor, no out=)."""
        return self.gru_ih(x)

    def recurrent_projection(self, h: Tensor, out: Tensor) -> Tensor:
        """Return the int8 h W_hh^T (a new tensor: the quantised kernel has no out=)."""
        return self.gru_hh(h)

    def candidate_bias(self) -> Tensor:
        """Return b_hn (H,)."""
        return self.gru_bias_hn
