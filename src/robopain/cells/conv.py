"""Convolutional recurrent cells: ConvLSTM (thesis eq. 4.2) and ConvIRNN (chapter 5).

Inputs are activation maps ``(B, C, H, W)``; ``*`` below is a 2-D convolution with
"same" padding, so the hidden maps keep the input's height and width - or, with
``stride=s``, the input convolution is strided and the hidden maps are
``(ceil(H / s), ceil(W / s))`` (the recurrent convolution always keeps their size).
Strided cells stack into a recurrent encoder that shrinks the maps layer by layer.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from robopain.cells.base import RecurrentCell, State, orthogonal_blocks, xavier_normal_blocks


class _ConvCell(RecurrentCell):
    gates = 1

    def __init__(self, input_size: int, hidden_size: int, kernel_size: int = 3, stride: int = 1) -> None:
        super().__init__(input_size, hidden_size)
        if kernel_size < 1 or kernel_size % 2 == 0:
            raise ValueError(f"kernel_size must be a positive odd number, got {kernel_size}")
        if stride < 1:
            raise ValueError(f"stride must be >= 1, got {stride}")
        padding = kernel_size // 2
        self.stride = stride
        self.input_conv = nn.Conv2d(input_size, self.gates * hidden_size, kernel_size, stride, padding)
        self.recurrent_conv = nn.Conv2d(hidden_size, self.gates * hidden_size, kernel_size, padding=padding, bias=False)

    def reset_parameters(self) -> None:
        xavier_normal_blocks(self.input_conv.weight, self.gates)
        nn.init.zeros_(self.input_conv.bias)
        orthogonal_blocks(self.recurrent_conv.weight, self.gates)

    def project_input(self, x: Tensor) -> Tensor:
        leading = x.shape[:-3]
        projected = self.input_conv(x.reshape(-1, *x.shape[-3:]))
        return projected.reshape(*leading, *projected.shape[1:])

    def output_size(self, height: int, width: int) -> tuple[int, int]:
        """Height and width of the hidden maps for ``(height, width)`` inputs."""
        return -(-height // self.stride), -(-width // self.stride)

    def _zeros(self, batch_size: int, like: Tensor) -> Tensor:
        return like.new_zeros(batch_size, self.hidden_size, *self.output_size(*like.shape[-2:]))


class ConvLSTM(_ConvCell):
    """Eq. 4.2 (after Shi et al.), with peephole terms on the previous cell state:

        I = sigma(W_i * X + V_i * H + U_i o C_{t-1} + b_i)     (F, O alike)
        C_t = F o C_{t-1} + I o tanh(W_c * X + V_c * H + U_c o C_{t-1} + b_c)
        H_t = O o tanh(C_t)

    ``o`` is the element-wise product. The peephole weights ``U`` are per pixel
    (shape ``(hidden, H, W)``, as Shi et al.) when ``spatial_size=(H, W)`` is given,
    per channel otherwise (``spatial_size`` is the size of the hidden maps, i.e. after
    the stride). State ``(H, C)``.
    """

    gates = 4

    def __init__(
        self,
        input_size: int,
        hidden_size: int,
        kernel_size: int = 3,
        spatial_size: tuple[int, int] | None = None,
        stride: int = 1,
    ) -> None:
        super().__init__(input_size, hidden_size, kernel_size, stride)
        shape = (4, hidden_size, *spatial_size) if spatial_size else (4, hidden_size, 1, 1)
        self.spatial_size = spatial_size
        self.peepholes = nn.Parameter(torch.zeros(shape))
        self.reset_parameters()

    def initial_state(self, batch_size: int, like: Tensor) -> State:
        zeros = self._zeros(batch_size, like)
        return zeros, zeros

    def step(self, projected: Tensor, state: State) -> tuple[Tensor, State]:
        h, c = state
        if self.spatial_size is not None and tuple(c.shape[-2:]) != tuple(self.spatial_size):
            raise ValueError(f"ConvLSTM built for {self.spatial_size} maps, got {tuple(c.shape[-2:])}")
        gates = projected + self.recurrent_conv(h)
        i, f, g, o = gates.chunk(4, dim=1)
        u_i, u_f, u_c, u_o = self.peepholes
        c_next = torch.sigmoid(f + u_f * c) * c + torch.sigmoid(i + u_i * c) * torch.tanh(g + u_c * c)
        h = torch.sigmoid(o + u_o * c) * torch.tanh(c_next)
        return h, (h, c_next)


class ConvIRNN(_ConvCell):
    """Convolutional IRNN: ``H_t = ReLU(W * X + V * H_{t-1} + b)`` with ``V`` initialised
    to the identity convolution (a centred Dirac kernel). State ``(H,)``."""

    def __init__(self, input_size: int, hidden_size: int, kernel_size: int = 3, stride: int = 1) -> None:
        super().__init__(input_size, hidden_size, kernel_size, stride)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        super().reset_parameters()
        nn.init.dirac_(self.recurrent_conv.weight)

    def initial_state(self, batch_size: int, like: Tensor) -> State:
        return (self._zeros(batch_size, like),)

    def step(self, projected: Tensor, state: State) -> tuple[Tensor, State]:
        h = torch.relu(projected + self.recurrent_conv(state[0]))
        return h, (h,)
