"""How well defined SVDRNN's gradient is: its norm and its agreement across precisions and SVD paths.

    python benchmarks/svdrnn_gradient.py [--batch 32] [--seed 0] [--json FILE]

The ``paper`` profile's add-task model (two SVDRNN layers of 50 units) at its initial
weights, on the first ``batch`` training sequences: the gradient of the MSE in float32
and float64, through :func:`robopain.cells.svdrnn.square_svd`'s default path and through
LAPACK's SVD at every step; each one's norm and its relative difference from the
float64 LAPACK gradient. Also the smallest gap between neighbouring singular values of
the cell states (relative to the largest), which the SVD's backward pass divides by.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from robopain.cells import svdrnn
from robopain.cells.benchmark.config import BENCH_PROFILES
from robopain.cells.benchmark.harness import SequenceModel, load_data


def gradient(x, y, seed: int, dtype: torch.dtype, gram_min_ratio: float | None) -> torch.Tensor:
    torch.manual_seed(seed)
    model = SequenceModel("svdrnn", 2, 50, 1, 2).to(dtype)
    for cell in model.stack.cells:
        cell.gram_min_ratio = gram_min_ratio
    torch.nn.functional.mse_loss(model(x.to(dtype)), y.to(dtype)).backward()
    return torch.cat([p.grad.flatten() for p in model.parameters()]).double()


def smallest_relative_gap(x, seed: int) -> float:
    gaps = []
    real = svdrnn.square_svd

    def watched(c, min_ratio=svdrnn.GRAM_MIN_RATIO):
        singular = torch.linalg.svdvals(c.detach().double())
        gaps.append(((singular[:, :-1] - singular[:, 1:]).min(1).values / singular[:, 0]).min().item())
        return real(c, min_ratio)

    svdrnn.square_svd = watched
    try:
        torch.manual_seed(seed)
        with torch.no_grad():
            SequenceModel("svdrnn", 2, 50, 1, 2)(x)
    finally:
        svdrnn.square_svd = real
    return min(gaps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    train_x, train_y, _, _ = load_data(BENCH_PROFILES.load("paper", None, []), "add", 0)
    x, y = train_x[: args.batch], train_y[: args.batch]
    paths = {"eigh of C^T C (default)": svdrnn.GRAM_MIN_RATIO, "LAPACK SVD": None}
    grads = {
        f"{path}, {str(dtype).removeprefix('torch.')}": gradient(x, y, args.seed, dtype, ratio)
        for dtype in (torch.float32, torch.float64)
        for path, ratio in paths.items()
    }
    reference = grads["LAPACK SVD, float64"]
    results = {
        name: {"norm": g.norm().item(), "relative_difference": ((g - reference).norm() / reference.norm()).item()}
        for name, g in grads.items()
    }
    gap = smallest_relative_gap(x, args.seed)
    print(f"SVDRNN add-task model at initialisation, batch {args.batch}, seed {args.seed}")
    print(f"{'gradient':<34} {'norm':>10} {'vs float64 LAPACK':>18}")
    for name, figures in results.items():
        print(f"{name:<34} {figures['norm']:10.3g} {figures['relative_difference']:18.3g}")
    print(f"smallest gap between neighbouring singular values of a cell state: {gap:.2g} x the largest")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {"args": {"batch": args.batch, "seed": args.seed}, "gradients": results, "smallest_gap": gap}
        args.json.write_text(json.dumps(payload, indent=2) + "\n")


if __name__ == "__main__":
    main()
