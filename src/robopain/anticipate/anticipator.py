"""Collision anticipation from the body camera (thesis chapter 4).

:class:`CollisionAnticipator` maps frames to ``P(collision later in the episode)``
(eq. 4.1): three ConvLSTM layers (eq. 4.2, with peepholes), each with a strided
input convolution that halves the maps (64x64 -> 32 -> 16 -> 8), then flatten,
dropout 0.3, a linear layer and a softmax over {no collision, collision}.

The same network is run in two ways (``mode``):

* ``"stateful"`` (the thesis' model): one step per frame, the ConvLSTM state carried
  from frame to frame for the whole episode; trained on whole videos with
  backpropagation through every step.
* ``"window"`` (the baseline of Sur & Ben Amor): at every step the network runs from
  a zero state over the last ``window`` frames (the first frame repeated at the
  start of an episode) and answers from the last one.

:class:`StreamingAnticipator` is the robot-side API: ``reset()`` at an episode
start, ``step(frame) -> P(collision)`` at every frame.

Labels (:func:`future_collision_labels`) come from the perturbation detector, never
from ground truth: frame ``t`` is positive when the detector's flag rises at a frame
in ``(t, t + horizon]``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from torch import Tensor, nn

from robopain.atomic import write_bytes_atomic
from robopain.cells import ConvLSTM, RecurrentStack, State
from robopain.detect.dynamics import read_checkpoint

Mode = Literal["stateful", "window"]
MODES: tuple[Mode, ...] = ("stateful", "window")
FORMAT = "robopain.anticipator/1"


@dataclass(frozen=True)
class AnticipatorSpec:
    """Architecture of the anticipator."""

    channels: tuple[int, ...] = (8, 16, 16)
    """Hidden channels of each ConvLSTM layer (the thesis: three layers)."""
    kernel_size: int = 3
    """Kernel of every input and recurrent convolution."""
    stride: int = 2
    """Stride of each layer's input convolution (2: each layer halves the maps)."""
    image_size: int = 64
    """Height and width of the (square) frames."""
    dropout: float = 0.3
    """Dropout before the linear layer (the thesis: 0.3)."""
    forget_bias: float = 1.0
    """Initial bias of every ConvLSTM forget gate (1: remember by default, after Jozefowicz
    et al. 2015; 0 is the cells' own initialisation). With 0 the anticipator learned
    nothing but the label prior in 10 epochs; with 1 it learned (README)."""

    def __post_init__(self) -> None:
        if not self.channels or any(c < 1 for c in self.channels):
            raise ValueError(f"channels must be a non-empty list of positive sizes, got {self.channels}")
        if self.kernel_size < 1 or self.kernel_size % 2 == 0:
            raise ValueError(f"kernel_size must be a positive odd number, got {self.kernel_size}")
        if self.stride < 1:
            raise ValueError(f"stride must be >= 1, got {self.stride}")
        if self.image_size < 1:
            raise ValueError(f"image_size must be >= 1, got {self.image_size}")
        if not 0 <= self.dropout < 1:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")

    def map_sizes(self) -> list[int]:
        """Height (= width) of each layer's hidden maps."""
        sizes, size = [], self.image_size
        for _ in self.channels:
            size = -(-size // self.stride)
            sizes.append(size)
        return sizes


class CollisionAnticipator(nn.Module):
    """ConvLSTM stack + head. Frames are ``uint8 (..., H, W, 3)`` as the env returns them."""

    def __init__(self, spec: AnticipatorSpec | None = None, mode: Mode = "stateful", window: int = 5) -> None:
        super().__init__()
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self.spec = spec = spec or AnticipatorSpec()
        self.mode, self.window = mode, window
        cells, inputs = [], 3
        for channels, size in zip(spec.channels, spec.map_sizes(), strict=True):
            cells.append(ConvLSTM(inputs, channels, spec.kernel_size, (size, size), stride=spec.stride))
            inputs = channels
        with torch.no_grad():
            for cell in cells:
                cell.input_conv.bias.chunk(4)[1].fill_(spec.forget_bias)  # gates are (i, f, g, o)
        self.encoder = RecurrentStack(cells)
        self.dropout = nn.Dropout(spec.dropout)
        self.head = nn.Linear(spec.channels[-1] * spec.map_sizes()[-1] ** 2, 2)
        nn.init.xavier_normal_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def preprocess(self, frames: Tensor) -> Tensor:
        """``uint8 (..., H, W, 3)`` -> ``float32 (..., 3, H, W)`` in [-0.5, 0.5]."""
        size = self.spec.image_size
        if frames.shape[-3:] != (size, size, 3) or frames.dtype != torch.uint8:
            raise ValueError(
                f"expected uint8 frames (..., {size}, {size}, 3) as the env's camera gives, "
                f"got {str(frames.dtype).removeprefix('torch.')} {tuple(frames.shape)}"
            )
        return frames.movedim(-1, -3).to(torch.float32) / 255.0 - 0.5

    def forward(
        self, frames: Tensor, states: list[State] | None = None, resets: Tensor | None = None
    ) -> tuple[Tensor, list[State]]:
        """Stateful run over ``frames (T, B, H, W, 3)``: logits ``(T, B, 2)`` and the last states."""
        hidden, states = self.encoder(self.preprocess(frames), states, resets)
        return self.head(self.dropout(hidden.flatten(2))), states

    def window_logits(self, frames: Tensor, steps: Tensor | None = None) -> Tensor:
        """Sliding-window logits ``(len(steps), B, 2)`` of ``frames (T, B, H, W, 3)``.

        For every frame index ``t`` in ``steps`` (default: all), the network runs from a
        zero state over frames ``t - window + 1 .. t`` (index clamped at 0: the first
        frame repeated) and answers from the last.
        """
        length, batch = frames.shape[:2]
        steps = torch.arange(length) if steps is None else steps
        offsets = torch.arange(-self.window + 1, 1)
        index = (steps[None, :] + offsets[:, None]).clamp(min=0)  # (window, S)
        windows = frames[index.flatten()].reshape(self.window, len(steps) * batch, *frames.shape[2:])
        return self.last_frame_logits(windows).reshape(len(steps), batch, 2)

    def last_frame_logits(self, windows: Tensor) -> Tensor:
        """Logits ``(N, 2)`` of the last frame of each of ``windows (W, N, H, W, 3)``, run from a zero state."""
        hidden, _ = self.encoder(self.preprocess(windows))
        return self.head(self.dropout(hidden[-1].flatten(1)))

    def describe(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "window": self.window,
            "spec": asdict(self.spec),
            "parameters": sum(p.numel() for p in self.parameters()),
        }


class StreamingAnticipator:
    """Frame-by-frame inference: ``reset()``, then ``step(frame) -> P(collision)`` each frame."""

    def __init__(self, model: CollisionAnticipator) -> None:
        self.model = model.eval()
        self._states: list[State] | None = None
        self._frames: deque[Tensor] = deque(maxlen=model.window)

    def reset(self) -> None:
        """Forget the episode (the recurrent state, or the window's frames)."""
        self._states = None
        self._frames.clear()

    @torch.no_grad()
    def step(self, frame: np.ndarray) -> float:
        """``frame``: ``uint8 (H, W, 3)``; returns the probability of a collision to come."""
        frame = torch.tensor(np.asarray(frame))  # a copy: the window keeps it
        if self.model.mode == "stateful":
            logits, self._states = self.model(frame[None, None], self._states)
            return float(torch.softmax(logits[-1, 0], -1)[1])
        if not self._frames:
            self._frames.extend([frame] * self.model.window)
        self._frames.append(frame)
        logits = self.model.last_frame_logits(torch.stack(list(self._frames))[:, None])
        return float(torch.softmax(logits[0], -1)[1])

    def carried_bytes(self) -> int:
        """Bytes the stream holds between frames: the recurrent state, or the window's frames."""
        tensors = [t for state in (self._states or []) for t in state] + list(self._frames)
        return sum(t.numel() * t.element_size() for t in tensors)

    def state_maps(self) -> list[tuple[Tensor, Tensor]]:
        """Hidden and cell maps ``(C, h, w)`` of every layer after the last step (stateful mode)."""
        if self.model.mode != "stateful" or self._states is None:
            raise RuntimeError("state maps exist only for a stateful anticipator after at least one step")
        return [(h[0], c[0]) for h, c in self._states]


def flag_onsets(flags: np.ndarray) -> np.ndarray:
    """Where a flag rises: ``flags[t]`` and not ``flags[t - 1]`` (bool ``(T,)``)."""
    flags = np.asarray(flags, dtype=bool)
    return flags & ~np.concatenate(([False], flags[:-1]))


def future_collision_labels(events: np.ndarray, horizon: int | None = None) -> np.ndarray:
    """``label[t]`` = an event at a frame in ``(t, t + horizon]`` (``None``: the rest of the episode).

    ``events``: bool ``(T,)``, e.g. :func:`flag_onsets` of the detector's flags (training)
    or the ground-truth hit starts (evaluation only).
    """
    events = np.asarray(events, dtype=bool)
    if horizon is not None and horizon < 1:
        raise ValueError(f"horizon must be >= 1 frames or None (the rest of the episode), got {horizon}")
    after = np.concatenate((np.cumsum(events[::-1])[::-1][1:], [0]))  # events in (t, end]
    if horizon is None:
        return after > 0
    beyond = np.concatenate((after[horizon:], np.zeros(min(horizon, len(events)), dtype=after.dtype)))
    return (after - beyond) > 0


def save_anticipator(model: CollisionAnticipator, path: str | Path, info: dict[str, Any] | None = None) -> Path:
    """Write the model (architecture, mode, weights) and ``info`` (training record) atomically."""
    payload = {
        "format": FORMAT,
        "spec": asdict(model.spec),
        "mode": model.mode,
        "window": model.window,
        "state_dict": model.state_dict(),
        "info": info or {},
    }
    return write_bytes_atomic(path, lambda handle: torch.save(payload, handle))


def load_anticipator(path: str | Path) -> tuple[CollisionAnticipator, dict[str, Any]]:
    """Read a model written by :func:`save_anticipator`: ``(model in eval mode, info)``."""
    payload = read_checkpoint(path, FORMAT, "anticipator", "train it again (robopain anticipate run)")
    spec = AnticipatorSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in payload["spec"].items()})
    model = CollisionAnticipator(spec, payload["mode"], payload["window"])
    model.load_state_dict(payload["state_dict"])
    return model.eval(), payload["info"]
