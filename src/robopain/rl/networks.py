"""The four policy networks of thesis section 5.3 (variants 0-3).

Each maps the :mod:`robopain.rl.observations` of a batch of episodes to logits
over the 5 actions (a softmax gives the policy), through two final feed-forward
layers as the thesis states. Inputs are dicts of tensors with leading ``(T, B)``
axes: ``frames`` ``uint8 (T, B, 6, H, W)`` (previous and current RGB frame),
``state`` ``(T, B, S)``, ``last_action`` ``(T, B, 5)``. ``forward(obs, state=None,
resets=None) -> (logits (T, B, 5), state)``; ``resets`` ``(T, B)`` is 1 where an
episode starts (recurrent variants return those rows to their initial memory).

* ``feedforward`` (variant 0): both frames flattened, with state and last action,
  through a multilayer perceptron.
* ``cnn`` (variant 1): three convolutions on the two frames stacked on the
  channel axis, three feed-forward layers on state and action, joined.
* ``convlstm`` (variant 2): three ConvLSTM layers on the current frame
  (spatio-temporal features, eq. 4.2) and an LSTM on state and action.
* ``convirnn`` (variant 3): three convolutions on the current frame into an IRNN,
  and an IRNN on state and action (the thesis' best).

Layer widths are not in the thesis; ours are in :class:`NetworkConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from robopain.cells import IRNN, LSTM, ConvLSTM, RecurrentStack

NETWORKS = ("feedforward", "cnn", "convlstm", "convirnn")


@dataclass(frozen=True)
class NetworkConfig:
    """Widths of the policy networks."""

    channels: tuple[int, int, int] = (16, 32, 32)
    """Channels of the three stride-2 (recurrent) convolution layers."""
    hidden: int = 128
    """Width of the feed-forward and recurrent layers, and of the head's first layer."""
    body_hidden: int = 64
    """Width of the state-and-action branch."""

    def __post_init__(self) -> None:
        if len(self.channels) != 3 or min(self.channels) < 1 or self.hidden < 1 or self.body_hidden < 1:
            raise ValueError(f"invalid network widths: {self}")


def conv_encoder(in_channels: int, channels: tuple[int, ...]) -> nn.Sequential:
    """Stride-2 3x3 convolutions with ReLU: ``(N, in, H, W) -> (N, channels[-1], H/8, W/8)``."""
    layers: list[nn.Module] = []
    for out in channels:
        layers += [nn.Conv2d(in_channels, out, 3, stride=2, padding=1), nn.ReLU()]
        in_channels = out
    return nn.Sequential(*layers)


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers with ReLU between and after each (``sizes[0]`` inputs)."""
    layers: list[nn.Module] = []
    for a, b in zip(sizes, sizes[1:], strict=False):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


def frame_encoder(frame_shape: tuple[int, int, int], channels: tuple[int, ...]) -> tuple[nn.Sequential, int]:
    """Three stride-2 convolutions on frames ``frame_shape`` = ``(C, H, W)`` and the width of
    their flattened output (the image branch of variants 1 and 3 and of the PPO features extractor)."""
    encoder = conv_encoder(frame_shape[0], channels)
    return encoder, encoder(torch.zeros(1, *frame_shape)).numel()


def variant1_body(body_size: int, hidden: int) -> nn.Sequential:
    """Variant 1's state-and-action branch: three feed-forward layers of ``hidden`` units."""
    return mlp([body_size, hidden, hidden, hidden])


def encode(encoder: nn.Module, pixels: Tensor) -> Tensor:
    """``encoder`` over images ``(..., C, H, W)`` with any leading axes, flattened: ``(..., F)``.

    The images go in channels-last (NHWC) memory: oneDNN's convolutions then run 1.5-1.7x
    as fast on the CPU, forward and backward (``benchmarks/cnn_layout.py``)."""
    leading = pixels.shape[:-3]
    images = pixels.reshape(-1, *pixels.shape[-3:]).contiguous(memory_format=torch.channels_last)
    return encoder(images).reshape(*leading, -1)


def _pixels(frames: Tensor) -> Tensor:
    return frames.to(torch.float32) / 255.0


def _body(observations: dict[str, Tensor]) -> Tensor:
    return torch.cat((observations["state"].to(torch.float32), observations["last_action"].to(torch.float32)), -1)


class PolicyNetwork(nn.Module):
    """Base: a trunk giving features ``(T, B, F)`` and the two-layer head to logits."""

    recurrent = False

    def __init__(self, features: int, hidden: int, num_actions: int) -> None:
        super().__init__()
        self.head = nn.Sequential(nn.Linear(features, hidden), nn.ReLU(), nn.Linear(hidden, num_actions))

    def trunk(self, observations: dict[str, Tensor], state, resets) -> tuple[Tensor, object]:
        raise NotImplementedError

    def forward(self, observations: dict[str, Tensor], state=None, resets: Tensor | None = None):
        features, state = self.trunk(observations, state, resets)
        return self.head(features), state


class FeedForwardPolicy(PolicyNetwork):
    def __init__(self, frame_shape: tuple[int, int, int], state_size: int, num_actions: int, config: NetworkConfig):
        channels, height, width = frame_shape
        super().__init__(config.hidden, config.hidden, num_actions)
        self.net = mlp([channels * height * width + state_size + num_actions, config.hidden, config.hidden])

    def trunk(self, observations, state, resets):
        frames = _pixels(observations["frames"]).flatten(-3)
        return self.net(torch.cat((frames, _body(observations)), -1)), None


class ConvPolicy(PolicyNetwork):
    def __init__(self, frame_shape: tuple[int, int, int], state_size: int, num_actions: int, config: NetworkConfig):
        encoder, flat = frame_encoder(frame_shape, config.channels)
        super().__init__(flat + config.body_hidden, config.hidden, num_actions)
        self.encoder = encoder
        self.body = variant1_body(state_size + num_actions, config.body_hidden)

    def trunk(self, observations, state, resets):
        pictures = encode(self.encoder, _pixels(observations["frames"]))
        return torch.cat((pictures, self.body(_body(observations))), -1), None


class ConvLSTMPolicy(PolicyNetwork):
    recurrent = True

    def __init__(self, frame_shape: tuple[int, int, int], state_size: int, num_actions: int, config: NetworkConfig):
        channels, height, width = frame_shape
        rgb = channels // 2
        cells, size = [], (height, width)
        for index, out in enumerate(config.channels):
            cell = ConvLSTM(rgb if index == 0 else config.channels[index - 1], out, stride=2)
            size = cell.output_size(*size)
            cells.append(cell)
        flat = config.channels[-1] * size[0] * size[1]
        super().__init__(flat + config.body_hidden, config.hidden, num_actions)
        self.rgb = rgb
        self.vision = RecurrentStack(cells)
        self.body = RecurrentStack([LSTM(state_size + num_actions, config.body_hidden)])

    def trunk(self, observations, state, resets):
        current = _pixels(observations["frames"][..., self.rgb :, :, :])
        vision_state, body_state = (None, None) if state is None else state
        pictures, vision_state = self.vision(current, vision_state, resets)
        body, body_state = self.body(_body(observations), body_state, resets)
        return torch.cat((pictures.flatten(2), body), -1), (vision_state, body_state)


class ConvIRNNPolicy(PolicyNetwork):
    recurrent = True

    def __init__(self, frame_shape: tuple[int, int, int], state_size: int, num_actions: int, config: NetworkConfig):
        channels, height, width = frame_shape
        rgb = channels // 2
        encoder, flat = frame_encoder((rgb, height, width), config.channels)
        super().__init__(config.hidden + config.body_hidden, config.hidden, num_actions)
        self.rgb = rgb
        self.encoder = encoder
        self.vision = RecurrentStack([IRNN(flat, config.hidden)])
        self.body = RecurrentStack([IRNN(state_size + num_actions, config.body_hidden)])

    def trunk(self, observations, state, resets):
        pictures = encode(self.encoder, _pixels(observations["frames"][..., self.rgb :, :, :]))
        vision_state, body_state = (None, None) if state is None else state
        pictures, vision_state = self.vision(pictures, vision_state, resets)
        body, body_state = self.body(_body(observations), body_state, resets)
        return torch.cat((pictures, body), -1), (vision_state, body_state)


_CLASSES: dict[str, type[PolicyNetwork]] = {
    "feedforward": FeedForwardPolicy,
    "cnn": ConvPolicy,
    "convlstm": ConvLSTMPolicy,
    "convirnn": ConvIRNNPolicy,
}


def make_network(
    name: str,
    frame_shape: tuple[int, int, int],
    state_size: int,
    num_actions: int = 5,
    config: NetworkConfig | None = None,
) -> PolicyNetwork:
    """A policy network by name (:data:`NETWORKS`) for frames ``(6, H, W)`` and a state of ``state_size``."""
    if name not in _CLASSES:
        raise ValueError(f"unknown policy network {name!r}; choose one of {', '.join(NETWORKS)}")
    return _CLASSES[name](tuple(frame_shape), state_size, num_actions, config or NetworkConfig())
