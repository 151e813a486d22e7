"""Recurrent cells of the thesis (chapters 2, 4 and 5) behind one interface.

``make_cell(name, input_size, hidden_size)`` builds any vector cell by name;
:class:`RecurrentStack` runs several layers over a sequence. See
:mod:`robopain.cells.base` for the interface and shapes.
"""

from robopain.cells.base import RecurrentCell, RecurrentStack, State
from robopain.cells.conv import ConvIRNN, ConvLSTM
from robopain.cells.svdrnn import SVDRNN
from robopain.cells.vector import GRU, IRNN, LSTM, UGRNN, IndRNN, PeepholeLSTM, PlusRNN, VanillaRNN

#: The vector cells of the sequence benchmark, by the names used in configs.
VECTOR_CELLS: dict[str, type[RecurrentCell]] = {
    "rnn": VanillaRNN,
    "lstm": LSTM,
    "peephole_lstm": PeepholeLSTM,
    "gru": GRU,
    "ugrnn": UGRNN,
    "plus_rnn": PlusRNN,
    "irnn": IRNN,
    "indrnn": IndRNN,
    "svdrnn": SVDRNN,
}


def make_cell(name: str, input_size: int, hidden_size: int, **options) -> RecurrentCell:
    """A vector cell by name (see :data:`VECTOR_CELLS`); ``options`` go to its constructor
    (e.g. ``tie_broadening`` for ``svdrnn``)."""
    try:
        cls = VECTOR_CELLS[name]
    except KeyError:
        raise ValueError(f"unknown cell {name!r}; choose one of {', '.join(VECTOR_CELLS)}") from None
    return cls(input_size, hidden_size, **options)


__all__ = [
    "GRU", "IRNN", "LSTM", "SVDRNN", "UGRNN", "ConvIRNN", "ConvLSTM", "IndRNN", "PeepholeLSTM", "PlusRNN",
    "RecurrentCell", "RecurrentStack", "State", "VECTOR_CELLS", "VanillaRNN", "make_cell",
]  # fmt: skip
