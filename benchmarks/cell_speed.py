"""Speed of every cell of the zoo against ``torch.nn.LSTM``, forward + backward.

    python benchmarks/cell_speed.py [--steps 784] [--batch 128] [--hidden 50] [--rounds 3] [--json FILE]

The sequential-MNIST shape of the thesis' benchmark: two layers of ``hidden`` units
over ``steps`` time steps of a scalar input, loss on the last step. Each round times
``torch.nn.LSTM`` and then every cell once (interleaved, so machine noise hits all
alike); the best round per model is reported with its ratio to ``torch.nn.LSTM``.
Targets: the zoo's LSTM within 2x of ``torch.nn.LSTM``, every cell within 4x.

SVDRNN is not in the default list: its state is an m x m matrix per sequence, and
backpropagating 784 steps of it at batch 128 needs far more than 24 GB without
activation checkpointing (``benchmarks/cell_memory.py`` measures it with). Time it at
a batch or length that fits, beside ``torch.nn.LSTM`` at the same shape:
``python benchmarks/cell_speed.py --cells svdrnn lstm --batch 4`` or
``--cells svdrnn svdrnn_lapack lstm --steps 50`` (``svdrnn_lapack``: the same cell with
LAPACK's SVD at every step instead of the eigendecomposition of ``C^T C``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from robopain.cells import VECTOR_CELLS, RecurrentStack, make_cell
from robopain.cells.svdrnn import SVDRNN


def two_layers(name: str, hidden: int) -> RecurrentStack:
    if name == "svdrnn_lapack":
        return RecurrentStack([SVDRNN(1, hidden, gram_min_ratio=None), SVDRNN(hidden, hidden, gram_min_ratio=None)])
    return RecurrentStack([make_cell(name, 1, hidden), make_cell(name, hidden, hidden)])


def time_model(model: torch.nn.Module, x: torch.Tensor) -> float:
    model.zero_grad(set_to_none=True)
    start = time.perf_counter()
    output, _ = model(x)
    output[-1].sum().backward()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=784)
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--hidden", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--cells", nargs="*", default=[name for name in VECTOR_CELLS if name != "svdrnn"])
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.manual_seed(0)
    x = torch.randn(args.steps, args.batch, 1)
    models: dict[str, torch.nn.Module] = {"torch.nn.LSTM": torch.nn.LSTM(1, args.hidden, num_layers=2)}
    for name in args.cells:
        models[name] = two_layers(name, args.hidden)
    for model in models.values():  # warm-up
        time_model(model, x[:10])
    best = {name: float("inf") for name in models}
    for _ in range(args.rounds):
        for name, model in models.items():
            best[name] = min(best[name], time_model(model, x))
    reference = best["torch.nn.LSTM"]
    print(f"T={args.steps} B={args.batch} hidden={args.hidden}, 2 layers, forward+backward, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads, best of {args.rounds}")  # fmt: skip
    print(f"{'model':<16} {'seconds':>9} {'x torch.nn.LSTM':>16}")
    for name, seconds in best.items():
        print(f"{name:<16} {seconds:>9.3f} {seconds / reference:>16.2f}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"args": vars(args) | {"json": str(args.json)}, "seconds": best}, indent=2))


if __name__ == "__main__":
    main()
