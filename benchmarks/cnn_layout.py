"""The policy CNN's forward + backward pass on NCHW against channels-last (NHWC) frames.

    python benchmarks/cnn_layout.py [--batch 256] [--threads 2] [--rounds 5]

The variant-1 frame encoder of the PPO features extractor and the policy-gradient
networks (:func:`robopain.rl.networks.frame_encoder`: three stride-2 convolutions,
16/32/32 channels) on a minibatch of two stacked 64x64 RGB frames ``(batch, 6, 64, 64)``,
as PPO's update sees it, in both memory layouts, interleaved rounds, median per layout.
:func:`robopain.rl.networks.encode` hands the encoder channels-last frames.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from robopain.rl.networks import frame_encoder


def _milliseconds(encoder, frames: torch.Tensor, repeats: int) -> float:
    start = time.perf_counter()
    for _ in range(repeats):
        encoder(frames).sum().backward()
    return (time.perf_counter() - start) / repeats * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    encoder, _ = frame_encoder((6, 64, 64), (16, 32, 32))
    nchw = torch.rand(args.batch, 6, 64, 64)
    layouts = {"NCHW": nchw, "channels-last": nchw.contiguous(memory_format=torch.channels_last)}
    for frames in layouts.values():  # warm-up: oneDNN picks and caches its kernels
        _milliseconds(encoder, frames, 3)
    times = {name: [] for name in layouts}
    for _ in range(args.rounds):
        for name, frames in layouts.items():
            times[name].append(_milliseconds(encoder, frames, 10))
    medians = {name: statistics.median(values) for name, values in times.items()}
    for name, value in medians.items():
        print(f"{name:14s} {value:7.1f} ms per forward + backward of {args.batch} frames ({args.threads} threads)")
    print(f"channels-last speed-up: {medians['NCHW'] / medians['channels-last']:.2f}x")


if __name__ == "__main__":
    main()
