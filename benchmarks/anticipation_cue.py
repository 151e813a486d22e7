"""How early the camera can tell a hit from a miss: a reference for the anticipator.

    python benchmarks/anticipation_cue.py runs/default/anticipate/videos.h5 [--frames 5 10 20 30 40] [--json FILE]

A ball on a collision course keeps a constant bearing: its image position barely
moves while it grows, whereas a miss drifts sideways, by an amount that grows as
1/distance - sub-pixel early in the flight at 64x64. This script measures how much
of the outcome the pixels hold at frame ``t``: from the ball's centroid and size
(pixels where red exceeds blue by 40) at frames 0, t/2 and t, a small MLP trained on
the training videos predicts "a hit starts after frame t" (ground truth), graded on
the validation and test videos. It is a hand-engineered reference, not a bound.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from robopain.anticipate.videos import load_video_ground_truth, load_videos
from robopain.atomic import write_json_atomic
from robopain.tables import markdown_table


def ball_mask(frames: np.ndarray) -> np.ndarray:
    """bool ``(..., H, W)``: the red ball's pixels of uint8 RGB ``frames`` ``(..., H, W, 3)``."""
    pixels = frames.astype(np.int16)
    return pixels[..., 0] - pixels[..., 2] > 40


def ball_features(frame: np.ndarray) -> list[float]:
    """Centroid column and row offsets from the image centre (pixels) and area of the red ball."""
    rows, columns = np.nonzero(ball_mask(frame))
    if not len(rows):
        return [0.0, 0.0, 0.0]
    centre = (frame.shape[0] - 1) / 2
    return [float(columns.mean() - centre), float(rows.mean() - centre), float(len(rows))]


def dataset(videos, data, truth, t: int) -> tuple[torch.Tensor, torch.Tensor]:
    features, labels = [], []
    for video in videos:
        if len(video) <= t:
            continue
        features.append(sum((ball_features(video.frames[k]) for k in (0, t // 2, t)), []))
        labels.append(bool(truth.of(video, data)[0][t + 1 :].any()))
    return torch.tensor(features), torch.tensor(labels, dtype=torch.float32)


def held_out_accuracy(train, test, seed: int = 0) -> float:
    (x, y), (x_test, y_test) = train, test
    mean, std = x.mean(0), x.std(0) + 1e-6
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 32), torch.nn.Tanh(), torch.nn.Linear(32, 1))
    optimiser = torch.optim.Adam(net.parameters(), lr=1e-2, weight_decay=1e-3)
    for _ in range(1000):
        optimiser.zero_grad()
        torch.nn.functional.binary_cross_entropy_with_logits(net((x - mean) / std)[:, 0], y).backward()
        optimiser.step()
    with torch.no_grad():
        return float(((net((x_test - mean) / std)[:, 0] > 0).float() == y_test).float().mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("videos", type=Path, help="a video file of robopain anticipate run (stationary robot)")
    parser.add_argument("--frames", type=int, nargs="+", default=[5, 10, 15, 20, 30, 40])
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/anticipation_cue.json"))
    args = parser.parse_args()
    data, truth = load_videos(args.videos), load_video_ground_truth(args.videos)
    train, held_out = data.videos("train"), data.videos("validation") + data.videos("test")
    rows = []
    print(f"{args.videos}: {len(train)} training, {len(held_out)} held-out videos")
    for t in args.frames:
        test = dataset(held_out, data, truth, t)
        accuracy = held_out_accuracy(dataset(train, data, truth, t), test)
        majority = float(max(test[1].mean(), 1 - test[1].mean()))
        rows.append({"frame": t, "held-out accuracy": accuracy, "majority class": majority, "videos": len(test[1])})
    cells = ((r["frame"], f"{100 * r['held-out accuracy']:.1f} %", f"{100 * r['majority class']:.1f} %") for r in rows)
    print("\n".join(markdown_table(("frame", "held-out accuracy", "majority class"), cells)))
    write_json_atomic(args.json, {"videos": str(args.videos), "rows": rows})
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
