"""Vector recurrent cells of thesis chapter 2 (equations 2.1, 2.5-2.11).

Notation as in the thesis: ``W`` multiplies the layer's input ``x_t`` (the lower
layer's output ``h^{l-1}_t``), ``V`` the recurrent state, ``b`` is a bias; sigma is
the logistic function. All gates' input weights are one ``nn.Linear`` (so a whole
sequence is projected in one product); the recurrent weights are one matrix of
``gates x hidden`` rows.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from robopain.cells.base import RecurrentCell, State, orthogonal_blocks, xavier_normal_blocks


class GatedVectorCell(RecurrentCell):
    """``gates`` blocks of input weights ``W`` (+ bias) and recurrent weights ``V``."""

    gates = 1

    def __init__(self, input_size: int, hidden_size: int) -> None:
        super().__init__(input_size, hidden_size)
        self.input_weights = nn.Linear(input_size, self.gates * hidden_size)
        self.recurrent_weights = nn.Parameter(torch.empty(self.gates * hidden_size, hidden_size))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        xavier_normal_blocks(self.input_weights.weight, self.gates)
        nn.init.zeros_(self.input_weights.bias)
        orthogonal_blocks(self.recurrent_weights, self.gates)

    def initial_state(self, batch_size: int, like: Tensor) -> State:
        return (like.new_zeros(batch_size, self.hidden_size),)

    def project_input(self, x: Tensor) -> Tensor:
        return self.input_weights(x)

    def recurrent(self, h: Tensor) -> Tensor:
        return h @ self.recurrent_weights.T


class VanillaRNN(GatedVectorCell):
    """Eq. 2.1: ``h_t = tanh(W x_t + V h_{t-1} + b)``."""

    def step(self, projected: Tensor, state: State) -> tuple[Tensor, State]:
        h = torch.tanh(projected + self.recurrent(state[0]))
        return h, (h,)


class IRNN(GatedVectorCell):
    """Eq. 2.10 (Le et al.): ``h_t = ReLU(W x_t + V h_{t-1} + b)`` with ``V`` initialised to I."""

    def reset_parameters(self) -> None:
        super().reset_parameters()
        with torch.no_grad():
            self.recurrent_weights.copy_(torch.eye(self.hidden_size))

    def step(self, projected: Tensor, state: State) -> tuple[Tensor, State]:
        h = torch.relu(projected + self.recurrent(state[0]))
        return h, (h,)


class IndRNN(GatedVectorCell):
    """Eq. 2.11 (Li et al.): ``h_t = ReLU(W x_t + u * h_{t-1} + b)``, ``u`` a vector.

    ``u`` is drawn uniformly from ``[0, 1]`` as in the IndRNN paper's experiments
    (each neuron keeps between none and all of its past), so no neuron's memory
    explodes under ReLU.
    """

    def __init__(self, input_size: int, hidden_size: int) -> None:
        RecurrentCell.__init__(self, input_size, hidden_size)
        self.input_weights = nn.Linear(input_size, hidden_size)
        self.recurrent_weights = nn.Parameter(torch.empty(hidden_size))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        xavier_normal_blocks(self.input_weights.weight, 1)
        nn.init.zeros_(self.input_weights.bias)
        nn.init.uniform_(self.recurrent_weights, 0.0, 1.0)

    def step(self, projected: Tensor, state: State) -> tuple[Tensor, State]:
        h = torch.relu(projected + self.recurrent_weights * state[0])
        return h, (h,)


class LSTM(GatedVectorCell):
    """Eq. 2.5 (Hochreiter and Schmidhuber), gate order i, f, g, o as ``torch.nn.LSTM``.

    ``i, f, o = sigma(W x + V h + b)``, ``c_t = f * c_{t-1} + i * tanh(W_c x + V_c h + b_c)``,
    ``h_t = o * tanh(c_t)``. State ``(h, c)``.
    """

    gates = 4

    def initial_state(self, batch_size: int, like: Tensor) -> State:
        zeros = like.new_zeros(batch_size, self.hidden_size)
        return zeros, zeros

    def step(self, projected: Tensor, state: State) -> tuple[Tensor, State]:
        h, c = state
        i, f, g, o = (projected + self.recurrent(self.recurrent_input(h, c))).chunk(4, dim=-1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
        h = torch.sigmoid(o) * torch.tanh(c)
        return h, (h, c)

    @staticmethod
    def recurrent_input(h: Tensor, c: Tensor) -> Tensor:
        """What the recurrent weights multiply: ``h_{t-1}``."""
        return h


class PeepholeLSTM(LSTM):
    """Eq. 2.6 (after Gers et al.): the LSTM with ``c_{t-1}`` in place of ``h_{t-1}``
    in every recurrent product (gates and candidate). State ``(h, c)``."""

    @staticmethod
    def recurrent_input(h: Tensor, c: Tensor) -> Tensor:
        return c


class GRU(GatedVectorCell):
    """Eq. 2.7 (Cho et al.), gate order r, z, n as ``torch.nn.GRU``.

    ``r, z = sigma(W x + V h + b)``, ``h_t = z * h_{t-1} + (1 - z) * n``. With
    ``reset_after=False`` (the thesis and Cho et al.) ``n = tanh(W_n x + V_n (r * h) + b_n)``;
    with ``reset_after=True`` (PyTorch and cuDNN) ``n = tanh(W_n x + r * (V_n h + c_n))``
    with a recurrent bias ``c_n``, which makes this cell equal ``torch.nn.GRU``.
    The thesis writes the update gate as ``1 - z``: the same family of functions.
    """

    gates = 3

    def __init__(self, input_size: int, hidden_size: int, reset_after: bool = False) -> None:
        self.reset_after = reset_after
        super().__init__(input_size, hidden_size)
        self.recurrent_bias = nn.Parameter(torch.zeros(hidden_size)) if reset_after else None

    def step(self, projected: Tensor, state: State) -> tuple[Tensor, State]:
        h = state[0]
        hidden = self.hidden_size
        if self.reset_after:
            recurrent = self.recurrent(h)
            r, z = torch.sigmoid(projected[:, : 2 * hidden] + recurrent[:, : 2 * hidden]).chunk(2, dim=-1)
            n = torch.tanh(projected[:, 2 * hidden :] + r * (recurrent[:, 2 * hidden :] + self.recurrent_bias))
        else:
            gate_weights, candidate_weights = self.recurrent_weights[: 2 * hidden], self.recurrent_weights[2 * hidden :]
            r, z = torch.sigmoid(projected[:, : 2 * hidden] + h @ gate_weights.T).chunk(2, dim=-1)
            n = torch.tanh(projected[:, 2 * hidden :] + (r * h) @ candidate_weights.T)
        h = z * h + (1 - z) * n
        return h, (h,)


class UGRNN(GatedVectorCell):
    """Eq. 2.8 (Collins et al.'s update-gate RNN): ``c = tanh(W_c x + V_c h + b_c)``,
    ``g = sigma(W_g x + V_g h + b_g)``, ``h_t = g * h_{t-1} + (1 - g) * c``."""

    gates = 2

    def step(self, projected: Tensor, state: State) -> tuple[Tensor, State]:
        h = state[0]
        c, g = (projected + self.recurrent(h)).chunk(2, dim=-1)
        g = torch.sigmoid(g)
        h = g * h + (1 - g) * torch.tanh(c)
        return h, (h,)


class PlusRNN(GatedVectorCell):
    """Eq. 2.9 (Collins et al.'s intersection RNN, "+RNN"): two outputs, two gates.

    ``y_in = ReLU(W_y x + V_y h + b_y)``, ``h_in = tanh(W_h x + V_h h + b_h)``,
    ``g_y, g_h = sigma(...)``; the layer's output is ``y_t = g_y * x_t + (1 - g_y) * y_in``
    (a gated skip of the input) and its recurrent state ``h_t = g_h * h_{t-1} + (1 - g_h) * h_in``.
    When ``input_size != hidden_size`` the skip uses a learned linear map of ``x_t``
    (Xavier normal, no bias). State ``(h,)``.
    """

    gates = 4

    def __init__(self, input_size: int, hidden_size: int) -> None:
        super().__init__(input_size, hidden_size)
        self.skip = None if input_size == hidden_size else nn.Linear(input_size, hidden_size, bias=False)
        if self.skip is not None:
            nn.init.xavier_normal_(self.skip.weight)

    def project_input(self, x: Tensor) -> Tensor:
        skip = x if self.skip is None else self.skip(x)
        return torch.cat([self.input_weights(x), skip], dim=-1)

    def step(self, projected: Tensor, state: State) -> tuple[Tensor, State]:
        h = state[0]
        gates, skip = projected[:, : 4 * self.hidden_size], projected[:, 4 * self.hidden_size :]
        y_in, h_in, g_y, g_h = (gates + self.recurrent(h)).chunk(4, dim=-1)
        g_y, g_h = torch.sigmoid(g_y), torch.sigmoid(g_h)
        y = g_y * skip + (1 - g_y) * torch.relu(y_in)
        h = g_h * h + (1 - g_h) * torch.tanh(h_in)
        return y, (h,)
