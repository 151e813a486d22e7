"""The shared interface of every recurrent cell, and a multi-layer stack over sequences.

A cell maps one time step: ``output, state = cell(x_t, state)``. ``state`` is a
tuple of tensors (``cell.initial_state(batch)`` gives zeros, or the cell's own
start such as SVDRNN's identity bases), so stateful use is just passing the returned
state back in. For sequences, ``cell.forward_sequence(x, state)`` hoists the input
projection of all T steps into one large matrix product (or one convolution) and
then runs only the recurrent part step by step - the cells' speed comes from that.

Memory: a sequence's backward pass keeps every step's activations. With
``cell.checkpoint_steps = k`` (0, the default: off), ``forward_sequence`` runs ``k``
steps at a time under activation checkpointing while gradients are recorded
(:func:`torch.utils.checkpoint.checkpoint`): only the state between chunks is kept, and
each chunk's steps, input projection included, run again in the backward pass. Memory
then grows with ``T / k`` states plus one chunk's activations instead of ``T`` steps'
activations, for about one more forward pass of time; the outputs and gradients are
the same to rounding (each chunk projects its own inputs; tests).

Shapes: vector cells take ``x_t`` of shape ``(B, input_size)`` and sequences of
shape ``(T, B, input_size)``; convolutional cells take ``(B, C, H, W)`` and
``(T, B, C, H, W)``. Outputs have ``hidden_size`` features (channels).

Initialisation follows the thesis (section 2.3): Xavier normal for input weights,
orthogonal recurrent weights, zero biases, unless a cell says otherwise (IRNN's
identity recurrent matrix, IndRNN's recurrent vector).
"""

from __future__ import annotations

import torch
import torch.utils.checkpoint
from torch import Tensor, nn

State = tuple[Tensor, ...]


def xavier_normal_blocks(weight: Tensor, blocks: int) -> None:
    """Xavier-normal initialise each of ``blocks`` equal row blocks (one per gate)."""
    with torch.no_grad():
        for chunk in weight.chunk(blocks, dim=0):
            nn.init.xavier_normal_(chunk)


def orthogonal_blocks(weight: Tensor, blocks: int) -> None:
    """Orthogonal initialisation of each of ``blocks`` equal row blocks (one per gate)."""
    with torch.no_grad():
        for chunk in weight.chunk(blocks, dim=0):
            nn.init.orthogonal_(chunk)


class RecurrentCell(nn.Module):
    """Base class: subclasses implement ``project_input``, ``step`` and ``initial_state``.

    Attributes:
        input_size: features (vector cells) or channels (convolutional cells) of ``x_t``.
        hidden_size: features or channels of the output.
    """

    input_size: int
    hidden_size: int
    checkpoint_steps: int = 0
    """Steps per activation-checkpointed chunk of :meth:`forward_sequence` (0: none; see the module docstring)."""

    def __init__(self, input_size: int, hidden_size: int) -> None:
        super().__init__()
        if input_size < 1 or hidden_size < 1:
            raise ValueError(f"input_size and hidden_size must be >= 1, got {input_size} and {hidden_size}")
        self.input_size = input_size
        self.hidden_size = hidden_size

    def initial_state(self, batch_size: int, like: Tensor) -> State:
        """Start state for ``batch_size`` sequences, on ``like``'s device and dtype."""
        raise NotImplementedError

    def project_input(self, x: Tensor) -> Tensor:
        """Input part of every gate for any leading shape: ``(..., in) -> (..., gates)``."""
        raise NotImplementedError

    def step(self, projected: Tensor, state: State) -> tuple[Tensor, State]:
        """One time step from the already projected input ``(B, gates)``."""
        raise NotImplementedError

    def forward(self, x: Tensor, state: State | None = None) -> tuple[Tensor, State]:
        """One time step: ``x`` is ``(B, input_size)`` (or ``(B, C, H, W)``)."""
        if state is None:
            state = self.initial_state(x.shape[0], x)
        return self.step(self.project_input(x), state)

    def forward_sequence(
        self, x: Tensor, state: State | None = None, resets: Tensor | None = None
    ) -> tuple[Tensor, State]:
        """Run over ``x`` of shape ``(T, B, ...)``; returns outputs ``(T, B, ...)`` and the last state.

        ``resets`` (optional, ``(T, B)``, 1 where a new sequence starts at step t)
        returns those rows to the initial state before step t - for batches of
        episodes that end at different times.
        """
        steps, batch = x.shape[0], x.shape[1]
        if state is None:
            state = self.initial_state(batch, x)
        initial = self.initial_state(batch, x) if resets is not None else None
        chunk = self.checkpoint_steps
        if chunk < 0 or int(chunk) != chunk:
            raise ValueError(f"checkpoint_steps must be a whole number >= 0, got {chunk}")
        if not chunk or not torch.is_grad_enabled():
            return self._run(x, state, resets, initial)
        outputs = []
        for start in range(0, steps, chunk):
            rows = slice(start, start + chunk)
            part = None if resets is None else resets[rows]
            output, state = torch.utils.checkpoint.checkpoint(
                self._run, x[rows], state, part, initial, use_reentrant=False
            )
            outputs.append(output)
        return torch.cat(outputs), state

    def _run(self, x: Tensor, state: State, resets: Tensor | None, initial: State | None) -> tuple[Tensor, State]:
        """Steps ``x (T, B, ...)`` from ``state``: outputs ``(T, B, ...)`` and the last state."""
        # unbind, not projected[t]: each select's backward would allocate a zero tensor
        # of the whole (T, B, gates) sequence; unbind's backward is one stack.
        projected = self.project_input(x).unbind(0)
        outputs = []
        for t in range(x.shape[0]):
            if resets is not None:
                state = _reset_rows(state, initial, resets[t])
            output, state = self.step(projected[t], state)
            outputs.append(output)
        return torch.stack(outputs), state


def _reset_rows(state: State, initial: State, reset: Tensor) -> State:
    out = []
    for current, start in zip(state, initial, strict=True):
        mask = reset.to(current.dtype).reshape(-1, *([1] * (current.dim() - 1)))
        out.append(current * (1 - mask) + start * mask)
    return tuple(out)


class RecurrentStack(nn.Module):
    """Several recurrent layers, the output of each the input of the next.

    ``forward(x, states=None, resets=None) -> (outputs of the last layer, [state per layer])``
    with ``x`` of shape ``(T, B, ...)``.
    """

    def __init__(self, cells: list[RecurrentCell]) -> None:
        super().__init__()
        if not cells:
            raise ValueError("a RecurrentStack needs at least one cell")
        for lower, upper in zip(cells, cells[1:], strict=False):
            if upper.input_size != lower.hidden_size:
                raise ValueError(
                    f"layer sizes do not chain: {type(lower).__name__} outputs {lower.hidden_size}, "
                    f"{type(upper).__name__} expects {upper.input_size}"
                )
        self.cells = nn.ModuleList(cells)

    @property
    def hidden_size(self) -> int:
        return self.cells[-1].hidden_size

    def forward(
        self, x: Tensor, states: list[State] | None = None, resets: Tensor | None = None
    ) -> tuple[Tensor, list[State]]:
        new_states = []
        for index, cell in enumerate(self.cells):
            x, state = cell.forward_sequence(x, None if states is None else states[index], resets)
            new_states.append(state)
        return x, new_states
