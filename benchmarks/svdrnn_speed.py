"""SVDRNN's SVD paths on the paper add task: eigh of C^T C (the default) against LAPACK's SVD.

    python benchmarks/svdrnn_speed.py [--batches 3] [--json FILE]

Times forward + backward + Adam step of the ``paper`` profile's add-task model (two
SVDRNN layers of 50 units, batch 128, T = 50) on its first training batches, once
with :func:`robopain.cells.svdrnn.square_svd`'s default (``GRAM_MIN_RATIO``) and once with
LAPACK's SVD at every step (``gram_min_ratio=None``), interleaved; prints the best
batch time of each and how many of the cell states (one per sequence, layer and step)
went to LAPACK (an ill-conditioned one does). One thread. The cell-speed benchmark's
Gaussian scalar input makes the first layer's cell states ill-conditioned at about
half the steps, so there the two paths cost the same (``cell_speed.py --cells svdrnn
svdrnn_lapack``); the add task's inputs do not.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from robopain.cells import svdrnn
from robopain.cells.benchmark.config import BENCH_PROFILES
from robopain.cells.benchmark.harness import SequenceModel, load_data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, default=3, help="batches timed per path (default 3)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = BENCH_PROFILES.load("paper", None, [])
    train_x, train_y, _, _ = load_data(config, "add", 0)
    paths = {"eigh of C^T C (default)": svdrnn.GRAM_MIN_RATIO, "LAPACK SVD every step": None}
    models, optimisers = {}, {}
    for name, ratio in paths.items():
        torch.manual_seed(0)
        models[name] = SequenceModel("svdrnn", 2, config.hidden_size, 1, config.layers)
        for cell in models[name].stack.cells:
            cell.gram_min_ratio = ratio
        optimisers[name] = torch.optim.Adam(models[name].parameters(), lr=config.learning_rate)
    lapack_calls = []
    real_svd = torch.linalg.svd
    torch.linalg.svd = lambda c, *a, **k: lapack_calls.append(c.shape[:-2].numel()) or real_svd(c, *a, **k)
    best = dict.fromkeys(paths, float("inf"))
    fallbacks = dict.fromkeys(paths, 0)
    try:
        for start in range(0, args.batches * config.batch_size, config.batch_size):
            x, y = train_x[start : start + config.batch_size], train_y[start : start + config.batch_size]
            for name in paths:
                lapack_calls.clear()
                began = time.perf_counter()
                loss = torch.nn.functional.mse_loss(models[name](x), y)
                optimisers[name].zero_grad(set_to_none=True)
                loss.backward()
                optimisers[name].step()
                best[name] = min(best[name], time.perf_counter() - began)
                fallbacks[name] += sum(lapack_calls)
    finally:
        torch.linalg.svd = real_svd
    matrices = args.batches * config.batch_size * config.steps * config.layers
    print(f"paper add task, batch {config.batch_size}, T={config.steps}, 2 SVDRNN layers of {config.hidden_size}, "
          f"1 thread, torch {torch.__version__}, best of {args.batches} batches")  # fmt: skip
    for name in paths:
        print(f"{name:<26} {best[name]:6.2f} s per batch   to LAPACK: {fallbacks[name]} of {matrices} cell states")
    first, second = best.values()
    print(f"speed-up {second / first:.2f}x")
    if args.json:
        record = {"args": {"batches": args.batches}, "seconds_per_batch": best, "lapack_matrices": fallbacks}
        record["matrices"] = matrices
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
