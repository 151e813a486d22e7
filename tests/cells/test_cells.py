"""Correctness of the recurrent cell zoo: reference equality, gradients, state handling."""

from __future__ import annotations

import pytest
import torch
from torch.autograd import gradcheck

from robopain.cells import (
    GRU,
    IRNN,
    LSTM,
    SVDRNN,
    UGRNN,
    VECTOR_CELLS,
    ConvIRNN,
    ConvLSTM,
    IndRNN,
    PeepholeLSTM,
    PlusRNN,
    RecurrentStack,
    VanillaRNN,
    make_cell,
)


def copy_torch_weights(cells, reference, gates_with_recurrent_bias: bool):
    with torch.no_grad():
        for layer, cell in enumerate(cells):
            cell.input_weights.weight.copy_(getattr(reference, f"weight_ih_l{layer}"))
            cell.recurrent_weights.copy_(getattr(reference, f"weight_hh_l{layer}"))
            b_ih, b_hh = getattr(reference, f"bias_ih_l{layer}"), getattr(reference, f"bias_hh_l{layer}")
            if gates_with_recurrent_bias:  # GRU: b_hn stays inside r * (...)
                hidden = cell.hidden_size
                cell.input_weights.bias.copy_(torch.cat([b_ih[: 2 * hidden] + b_hh[: 2 * hidden], b_ih[2 * hidden :]]))
                cell.recurrent_bias.copy_(b_hh[2 * hidden :])
            else:
                cell.input_weights.bias.copy_(b_ih + b_hh)


def test_lstm_equals_torch_lstm_with_the_same_weights():
    torch.manual_seed(0)
    reference = torch.nn.LSTM(5, 7, num_layers=2)
    cells = [LSTM(5, 7), LSTM(7, 7)]
    copy_torch_weights(cells, reference, gates_with_recurrent_bias=False)
    x = torch.randn(11, 3, 5)
    expected, (h_n, c_n) = reference(x)
    output, states = RecurrentStack(cells)(x)
    torch.testing.assert_close(output, expected)
    torch.testing.assert_close(torch.stack([s[0] for s in states]), h_n)
    torch.testing.assert_close(torch.stack([s[1] for s in states]), c_n)
    output.sum().backward()
    expected.sum().backward()
    torch.testing.assert_close(cells[0].recurrent_weights.grad, reference.weight_hh_l0.grad)


def test_gru_with_reset_after_equals_torch_gru_with_the_same_weights():
    torch.manual_seed(1)
    reference = torch.nn.GRU(4, 6, num_layers=2)
    cells = [GRU(4, 6, reset_after=True), GRU(6, 6, reset_after=True)]
    copy_torch_weights(cells, reference, gates_with_recurrent_bias=True)
    x = torch.randn(9, 2, 4)
    expected, h_n = reference(x)
    output, states = RecurrentStack(cells)(x)
    torch.testing.assert_close(output, expected)
    torch.testing.assert_close(torch.stack([s[0] for s in states]), h_n)


def test_thesis_gru_differs_from_the_reset_after_variant():
    torch.manual_seed(2)
    thesis, cudnn = GRU(3, 4), GRU(3, 4, reset_after=True)
    cudnn.load_state_dict({**thesis.state_dict(), "recurrent_bias": torch.zeros(4)})
    x = torch.randn(5, 2, 3)
    assert not torch.allclose(thesis.forward_sequence(x)[0], cudnn.forward_sequence(x)[0])


VECTOR_FACTORIES = {
    "rnn": lambda: VanillaRNN(3, 4),
    "lstm": lambda: LSTM(3, 4),
    "peephole_lstm": lambda: PeepholeLSTM(3, 4),
    "gru": lambda: GRU(3, 4),
    "gru_reset_after": lambda: GRU(3, 4, reset_after=True),
    "ugrnn": lambda: UGRNN(3, 4),
    "plus_rnn": lambda: PlusRNN(3, 4),
    "plus_rnn_square": lambda: PlusRNN(4, 4),
    "irnn": lambda: IRNN(3, 4),
    "indrnn": lambda: IndRNN(3, 4),
    "svdrnn": lambda: SVDRNN(3, 3, tie_broadening=1e-12),  # near-exact: gradcheck compares with finite differences
}
CONV_FACTORIES = {
    "conv_lstm": lambda: ConvLSTM(2, 3, kernel_size=3),
    "conv_lstm_pixel_peepholes": lambda: ConvLSTM(2, 3, kernel_size=3, spatial_size=(4, 5)),
    "conv_irnn": lambda: ConvIRNN(2, 3, kernel_size=3),
    "conv_lstm_strided": lambda: ConvLSTM(2, 3, kernel_size=3, spatial_size=(2, 3), stride=2),
    "conv_irnn_strided": lambda: ConvIRNN(2, 3, kernel_size=3, stride=2),
}


def _sequence(cell, steps=3, batch=2, dtype=torch.float64):
    if isinstance(cell, (ConvLSTM, ConvIRNN)):
        return torch.randn(steps, batch, cell.input_size, 4, 5, dtype=dtype)
    return torch.randn(steps, batch, cell.input_size, dtype=dtype)


def _randomise(cell):
    """Non-trivial parameters (zero peepholes/biases would hide terms from gradcheck)."""
    with torch.no_grad():
        for parameter in cell.parameters():
            parameter.add_(0.3 * torch.randn_like(parameter))


class _Sequence(torch.nn.Module):
    """Exposes a cell's ``forward_sequence`` as ``forward`` for ``functional_call``."""

    def __init__(self, cell):
        super().__init__()
        self.cell = cell

    def forward(self, x):
        output, state = self.cell.forward_sequence(x)
        return (output, *state)


@pytest.mark.parametrize("name", [*VECTOR_FACTORIES, *CONV_FACTORIES])
def test_gradcheck_in_float64(name):
    """Analytical and numerical Jacobians of outputs and final state agree, w.r.t. the
    input sequence and every parameter."""
    torch.manual_seed(3)
    cell = {**VECTOR_FACTORIES, **CONV_FACTORIES}[name]().double()
    _randomise(cell)
    module = _Sequence(cell)
    names = [n for n, _ in module.named_parameters()]

    def function(x, *params):
        return torch.func.functional_call(module, dict(zip(names, params, strict=True)), (x,))

    x = _sequence(cell).requires_grad_()
    params = tuple(p.detach().clone().requires_grad_() for p in module.parameters())
    assert gradcheck(function, (x, *params), eps=1e-6, atol=1e-5)


@pytest.mark.parametrize("name", [*VECTOR_FACTORIES, *CONV_FACTORIES])
def test_state_carries_over_between_calls(name):
    torch.manual_seed(4)
    cell = {**VECTOR_FACTORIES, **CONV_FACTORIES}[name]().double()
    x = _sequence(cell, steps=6)
    whole, whole_state = cell.forward_sequence(x)
    first, state = cell.forward_sequence(x[:4])
    second, split_state = cell.forward_sequence(x[4:], state)
    torch.testing.assert_close(torch.cat([first, second]), whole)
    for a, b in zip(whole_state, split_state, strict=True):
        torch.testing.assert_close(a, b)
    # one step at a time through forward() gives the same outputs
    state, outputs = None, []
    for t in range(x.shape[0]):
        output, state = cell(x[t], state)
        outputs.append(output)
    torch.testing.assert_close(torch.stack(outputs), whole)
    assert whole.shape[:2] == x.shape[:2] and whole.shape[2] == cell.hidden_size


@pytest.mark.parametrize("name", ["lstm", "gru", "plus_rnn", "svdrnn"])
def test_resets_restart_rows_from_the_initial_state(name):
    torch.manual_seed(5)
    cell = VECTOR_FACTORIES[name]().double()
    x = _sequence(cell, steps=6, batch=3)
    resets = torch.zeros(6, 3)
    resets[3, 1] = 1  # row 1 starts a new sequence at t = 3
    output, _ = cell.forward_sequence(x, resets=resets)
    fresh, _ = cell.forward_sequence(x[3:, 1:2])
    torch.testing.assert_close(output[3:, 1:2], fresh)
    untouched, _ = cell.forward_sequence(x[:, [0]])
    torch.testing.assert_close(output[:, 0:1], untouched)


def test_strided_conv_cells_shrink_the_maps_and_chain_into_an_encoder():
    first, second = ConvLSTM(3, 4, stride=2, spatial_size=(32, 32)), ConvLSTM(4, 5, stride=2, spatial_size=(16, 16))
    out, _ = RecurrentStack([first, second])(torch.randn(2, 1, 3, 64, 64))
    assert out.shape == (2, 1, 5, 16, 16)
    assert first.output_size(63, 5) == (32, 3)
    with pytest.raises(ValueError, match="stride"):
        ConvIRNN(2, 3, stride=0)


def test_initialisation_follows_the_thesis():
    torch.manual_seed(6)
    lstm = LSTM(50, 40)
    for block in lstm.recurrent_weights.detach().chunk(4):
        torch.testing.assert_close(block @ block.T, torch.eye(40), atol=1e-5, rtol=0)  # orthogonal
    expected_std = (2 / (50 + 40)) ** 0.5  # Xavier normal per gate block
    assert abs(lstm.input_weights.weight.std().item() - expected_std) < 0.1 * expected_std
    assert torch.equal(IRNN(5, 6).recurrent_weights.detach(), torch.eye(6))
    u = IndRNN(5, 1000).recurrent_weights.detach()
    assert u.min() >= 0 and u.max() <= 1 and u.std() > 0.2
    dirac = ConvIRNN(2, 3).recurrent_conv.weight.detach()
    assert dirac[:, :, 1, 1].equal(torch.eye(3)) and dirac.sum() == 3


def test_make_cell_names_every_vector_cell_and_rejects_others():
    for name in VECTOR_CELLS:
        assert make_cell(name, 2, 3).hidden_size == 3
    with pytest.raises(ValueError, match="unknown cell 'transformer'"):
        make_cell("transformer", 2, 3)
    with pytest.raises(ValueError, match="do not chain"):
        RecurrentStack([LSTM(2, 3), LSTM(4, 3)])
    with pytest.raises(ValueError, match=">= 1"):
        LSTM(0, 3)


@pytest.mark.parametrize("name", ["lstm", "svdrnn", "conv_lstm"])
def test_checkpointed_chunks_give_the_same_outputs_and_gradients_to_rounding(name):
    torch.manual_seed(7)
    cell = {**VECTOR_FACTORIES, **CONV_FACTORIES}[name]().double()
    _randomise(cell)
    x = _sequence(cell, steps=7, batch=3)
    resets = torch.zeros(7, 3, dtype=torch.float64)
    resets[4, 2] = 1

    def run(chunk):
        cell.checkpoint_steps = chunk
        cell.zero_grad(set_to_none=True)
        inputs = x.clone().requires_grad_()
        output, state = cell.forward_sequence(inputs, resets=resets)
        (output.square().sum() + sum(s.sum() for s in state)).backward()
        return output.detach(), [p.grad.clone() for p in cell.parameters()], inputs.grad

    plain, chunked = run(0), run(3)  # chunks of 3, 3 and 1 steps; each chunk projects its own inputs
    torch.testing.assert_close(chunked[0], plain[0])
    for a, b in zip(chunked[1], plain[1], strict=True):
        torch.testing.assert_close(a, b)
    torch.testing.assert_close(chunked[2], plain[2])


def test_a_bad_checkpoint_chunk_is_refused():
    cell = VECTOR_FACTORIES["lstm"]()
    cell.checkpoint_steps = -2
    with pytest.raises(ValueError, match="checkpoint_steps must be a whole number >= 0"):
        cell.forward_sequence(torch.zeros(4, 2, cell.input_size))
