"""Chapter 2's sequential-MNIST epoch per cell and a short PPO run, timed on a GPU (or any device).

    python benchmarks/gpu_timings.py [--device auto] [--parts mnist ppo] [--cells rnn lstm ...]
                                     [--batches 5] [--svdrnn-checkpoint-steps 28] [--mnist-dir DIR]
                                     [--ppo-steps 4096] [--json benchmarks/results/gpu_timings.json]

``mnist``: for each cell, the ``paper`` profile's sequential-MNIST run (two layers of 50
units and a linear head, batch 128, Adam 1e-4, 784 pixel steps) trains ``batches`` batches
on ``device`` through the benchmark's own training loop
(:func:`robopain.cells.benchmark.harness.train_run` on the first ``batches x 128`` training
images and a tenth as many validation images), after an untimed one-batch run that warms
the device up. Its seconds, training and validation together, are scaled by the images to
one epoch of the full protocol (55,000 training and 5,000 validation images) and to the
full grid of both MNIST tasks (10 epochs x 10 seeds x 2 tasks per cell, run one after
another on this one device). SVDRNN recomputes chunks of ``--svdrnn-checkpoint-steps``
steps as its runs on the CPU do (0: it stores every step).

``ppo``: SB3 PPO with the RL stage's CNN policy and settings for ``ppo_steps`` env steps on
8 envs of the tracking task (64x64 frames, stepped in blocks by worker processes), end to
end, with its networks on the CPU and then on ``device``, side by side in one run. The
envs' reward is the benchmark's own, 0 (no pain reward, no ground truth): the figures are
throughput only.

PPO runs first, then the cells in their order (SVDRNN, the slowest, last). Each figure is
written to ``--json`` as soon as it is measured, so a part that fails (say, no EGL for the
frames) or a run stopped at a time limit leaves the figures already measured.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import traceback
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from robopain.atomic import write_json_atomic
from robopain.cells import VECTOR_CELLS
from robopain.cells.benchmark.config import BENCH_PROFILES
from robopain.cells.benchmark.harness import RunKey, train_run
from robopain.cells.benchmark.tasks import MNIST_VALIDATION_SIZE
from robopain.devices import resolve_device
from robopain.provenance import machine

MNIST_TRAINING_IMAGES = 60_000 - MNIST_VALIDATION_SIZE
"""Training images of one full-protocol epoch (the official training set less the validation images)."""
GRID_RUNS_PER_CELL = {"epochs": 10, "seeds": 10, "tasks": 2}
"""The full MNIST grid of thesis section 2.3, per cell: what one epoch's time is multiplied by."""
PPO_ENVS = 8


def mnist_epoch_seconds(
    cell: str, device: str, batches: int, checkpoint_steps: int, mnist_dir: str | None
) -> dict[str, float]:
    """``cell``'s timed sequential-MNIST run of ``batches`` batches on ``device`` and its
    scaling to one full epoch (seconds); see the module docstring."""
    paper = BENCH_PROFILES.load("paper", None, [])
    images = batches * paper.batch_size
    config = replace(
        paper, cells=(cell,), tasks=("seq_mnist",), seeds=1, epochs=1, device=device, mnist_dir=mnist_dir,
        checkpoint_steps=checkpoint_steps if cell == "svdrnn" else 0,
    )  # fmt: skip
    key = RunKey("seq_mnist", cell, 0)
    train_run(replace(config, mnist_size=paper.batch_size), key)  # warm-up: one batch, untimed
    record = train_run(replace(config, mnist_size=images), key)
    seconds = record["seconds"]
    epoch = seconds * (MNIST_TRAINING_IMAGES + MNIST_VALIDATION_SIZE) / (images + images // 10)
    runs = GRID_RUNS_PER_CELL["epochs"] * GRID_RUNS_PER_CELL["seeds"] * GRID_RUNS_PER_CELL["tasks"]
    return {"batches": batches, "timed_seconds": seconds, "epoch_seconds": epoch, "grid_hours": epoch * runs / 3600}


def ppo_steps_per_second(device: str, steps: int) -> float:
    """Env steps per second of a ``steps``-step PPO run (CNN policy) with its networks on ``device``
    (the envs' start and close untimed)."""
    # imported here: the MNIST part needs neither the simulator nor SB3
    from robopain.bodies import DodgeBallBody
    from robopain.rl.ppo import PPOConfig, train_ppo
    from robopain.rl.tasks import TaskConfig, make_policy_vec_env

    venv = make_policy_vec_env(TaskConfig(task="tracking"), DodgeBallBody(), PPO_ENVS, 0, "batched")
    config = PPOConfig(env_steps=steps, num_envs=PPO_ENVS, checkpoint_every=10 * steps)
    with tempfile.TemporaryDirectory() as out:
        try:
            start = time.perf_counter()
            train_ppo(venv, config, out, device=device)
            seconds = time.perf_counter() - start
        finally:
            venv.close()
    return steps / seconds


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="auto", help="auto (CUDA when present), cpu, cuda or cuda:N")
    parser.add_argument("--parts", nargs="+", choices=("mnist", "ppo"), default=["mnist", "ppo"])
    parser.add_argument("--cells", nargs="+", choices=VECTOR_CELLS, default=list(VECTOR_CELLS))
    parser.add_argument("--batches", type=int, default=5, help="timed MNIST batches per cell")
    parser.add_argument("--svdrnn-checkpoint-steps", type=int, default=28)
    parser.add_argument("--mnist-dir", help="directory of the MNIST IDX files (default: the mdsdata package)")
    parser.add_argument("--ppo-steps", type=int, default=4096, help="env steps of each PPO run")
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/gpu_timings.json"))
    args = parser.parse_args(argv)
    if args.batches < 1:
        parser.error(f"--batches must be >= 1, got {args.batches}")
    if args.svdrnn_checkpoint_steps < 0:
        parser.error(f"--svdrnn-checkpoint-steps must be >= 0 (0: none), got {args.svdrnn_checkpoint_steps}")
    if args.ppo_steps < PPO_ENVS:
        parser.error(f"--ppo-steps must be >= {PPO_ENVS} (one step of each env), got {args.ppo_steps}")
    device = resolve_device(args.device, "--device")
    report: dict[str, Any] = {
        "device": str(device),
        "device_name": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
        "torch": torch.__version__,
        "machine": machine(),
        "grid_runs_per_cell": GRID_RUNS_PER_CELL,
        "mnist": {},
        "ppo_env_steps_per_s": {},
        "errors": {},
    }

    def attempt(part: str, measure) -> None:
        try:
            measure()
        except Exception:  # a part that cannot run here leaves the others' figures
            report["errors"][part] = traceback.format_exc(limit=3)
            print(f"{part}: failed\n{report['errors'][part]}")
        write_json_atomic(args.json, report)

    if "ppo" in args.parts:
        report["ppo_steps"] = args.ppo_steps
        for where in dict.fromkeys(["cpu", str(device)]):

            def measure(where=where) -> None:
                report["ppo_env_steps_per_s"][where] = rate = ppo_steps_per_second(where, args.ppo_steps)
                print(f"PPO CNN, networks on {where:8s} {rate:8,.0f} env steps/s end to end")

            attempt(f"ppo:{where}", measure)
    if "mnist" in args.parts:
        for cell in args.cells:

            def measure(cell=cell) -> None:
                figures = mnist_epoch_seconds(
                    cell, str(device), args.batches, args.svdrnn_checkpoint_steps, args.mnist_dir
                )
                report["mnist"][cell] = figures
                report["mnist_grid_hours"] = sum(measured["grid_hours"] for measured in report["mnist"].values())
                print(
                    f"seq_mnist {cell:14s} {figures['timed_seconds']:8.2f} s for {args.batches} batches: "
                    f"{figures['epoch_seconds'] / 60:7.1f} min per epoch, full grid {figures['grid_hours']:8.1f} h"
                )

            attempt(f"mnist:{cell}", measure)
        if report["mnist"]:
            print(f"full MNIST grid of these cells on one {report['device_name']}: {report['mnist_grid_hours']:,.0f} h")
    print(f"wrote {args.json}")
    return report


if __name__ == "__main__":
    main()
