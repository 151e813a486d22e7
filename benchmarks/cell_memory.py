"""Peak memory and time of one forward + backward pass of a cell, with and without activation checkpointing.

    python benchmarks/cell_memory.py [--steps 784] [--batch 128] [--hidden 50] \\
        [--runs svdrnn:28 lstm:0 torch.nn.LSTM:0] [--json FILE]

The sequential-MNIST shape of the thesis' benchmark, as ``benchmarks/cell_speed.py``: two
layers of ``hidden`` units over ``steps`` steps of a scalar input, loss on the last step.
Each ``CELL:K`` run (``K``: ``checkpoint_steps``, 0 for none; ``torch.nn.LSTM`` takes 0)
is one pass in a fresh process, so that its peak resident memory (``ru_maxrss``) is its
own; the figure reported is the peak minus the process's memory before the pass. One
torch thread. SVDRNN without checkpointing at 784 x 128 needs more than this machine's
24 GB: give it a shorter sequence or batch.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import resource
import time
from pathlib import Path


def one_pass(name: str, chunk: int, steps: int, batch: int, hidden: int) -> dict[str, float]:
    import torch

    from cell_speed import two_layers  # this folder is on a spawned worker's path too

    torch.set_num_threads(1)
    torch.manual_seed(0)
    x = torch.randn(steps, batch, 1)
    if name == "torch.nn.LSTM":
        model = torch.nn.LSTM(1, hidden, num_layers=2)
    else:
        model = two_layers(name, hidden)
        for cell in model.cells:
            cell.checkpoint_steps = chunk
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    output, _ = model(x)
    output[-1].sum().backward()
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"seconds": seconds, "peak_mb": (peak - before) / 1024}  # ru_maxrss is in KiB on Linux


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=784)
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--hidden", type=int, default=50)
    parser.add_argument("--runs", nargs="+", default=["svdrnn:28", "lstm:0", "torch.nn.LSTM:0"], metavar="CELL:K")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    runs = []
    for entry in args.runs:
        name, sep, chunk = entry.partition(":")
        if not sep or not chunk.isdigit():
            parser.error(f"--runs takes CELL:K with K a whole number of steps (0: no checkpointing), got {entry!r}")
        runs.append((name, int(chunk)))
    context = multiprocessing.get_context("spawn")
    results = []
    for name, chunk in runs:
        with context.Pool(1) as pool:
            figures = pool.apply(one_pass, (name, chunk, args.steps, args.batch, args.hidden))
        results.append({"cell": name, "checkpoint_steps": chunk, **figures})
        print(f"{name}, checkpoint_steps {chunk}: {figures['seconds']:.1f} s, {figures['peak_mb']:,.0f} MB peak")
    if args.json:
        payload = {"steps": args.steps, "batch": args.batch, "hidden": args.hidden, "runs": results}
        args.json.write_text(json.dumps(payload, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
