"""How well defined SVDRNN's gradient is: its norm and its agreement across precisions, SVD paths and tie broadenings.

    python benchmarks/svdrnn_gradient.py [--batch 32] [--seed 0] [--broadenings 1e-6 1e-4 1e-2] [--json FILE]

The ``paper`` profile's add-task model (two SVDRNN layers of 50 units) at its initial
weights, on the first ``batch`` training sequences: the gradient of the MSE in float32
and float64, through :func:`robopain.cells.svdrnn.square_svd`'s default path and through
LAPACK's SVD at every step, each differentiated by autograd through the decomposition
(``tie_broadening=0``) and by the broadened backward pass at each ``--broadenings``
value; each one's norm and its relative difference from the float64 LAPACK gradient by
autograd (the exact gradient). Also the smallest gap between neighbouring singular values
of the cell states (relative to the largest), which the exact backward pass divides by.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from robopain.cells import svdrnn
from robopain.cells.benchmark.config import BENCH_PROFILES
from robopain.cells.benchmark.harness import SequenceModel, load_data


def gradient(x, y, seed: int, dtype: torch.dtype, gram_min_ratio: float | None, tie_broadening: float) -> torch.Tensor:
    torch.manual_seed(seed)
    model = SequenceModel("svdrnn", 2, 50, 1, 2).to(dtype)
    for cell in model.stack.cells:
        cell.gram_min_ratio, cell.tie_broadening = gram_min_ratio, tie_broadening
    torch.nn.functional.mse_loss(model(x.to(dtype)), y.to(dtype)).backward()
    return torch.cat([p.grad.flatten() for p in model.parameters()]).double()


def smallest_relative_gap(x, seed: int) -> float:
    gaps = []
    real = svdrnn.square_svd

    def watched(c, *args):
        singular = torch.linalg.svdvals(c.detach().double())
        gaps.append(((singular[:, :-1] - singular[:, 1:]).min(1).values / singular[:, 0]).min().item())
        return real(c, *args)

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
    parser.add_argument("--broadenings", type=float, nargs="+", default=[1e-6, 1e-4, 1e-2])
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    if min(args.broadenings) <= 0:
        parser.error("--broadenings must be > 0")
    torch.set_num_threads(1)
    train_x, train_y, _, _ = load_data(BENCH_PROFILES.load("paper", None, []), "add", 0)
    x, y = train_x[: args.batch], train_y[: args.batch]
    paths = {"eigh of C^T C (default)": svdrnn.GRAM_MIN_RATIO, "LAPACK SVD": None}
    backwards = {"autograd": 0.0, **{f"broadened {b:g}": b for b in args.broadenings}}
    grads = {
        f"{path}, {str(dtype).removeprefix('torch.')}, {backward}": gradient(x, y, args.seed, dtype, ratio, width)
        for backward, width in backwards.items()
        for dtype in (torch.float32, torch.float64)
        for path, ratio in paths.items()
    }
    reference = grads["LAPACK SVD, float64, autograd"]
    results = {
        name: {"norm": g.norm().item(), "relative_difference": ((g - reference).norm() / reference.norm()).item()}
        for name, g in grads.items()
    }
    gap = smallest_relative_gap(x, args.seed)
    print(f"SVDRNN add-task model at initialisation, batch {args.batch}, seed {args.seed}")
    print(f"{'gradient':<54} {'norm':>10} {'vs float64 LAPACK autograd':>27}")
    for name, figures in results.items():
        print(f"{name:<54} {figures['norm']:10.3g} {figures['relative_difference']:27.3g}")
    print(f"smallest gap between neighbouring singular values of a cell state: {gap:.2g} x the largest")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        settings = {"batch": args.batch, "seed": args.seed, "broadenings": args.broadenings}
        payload = {"args": settings, "gradients": results, "smallest_gap": gap}
        args.json.write_text(json.dumps(payload, indent=2) + "\n")


if __name__ == "__main__":
    main()
