"""How early an anticipator must know the outcome to reach a per-frame accuracy target.

    python benchmarks/anticipation_ceiling.py runs/anticipate-800/videos.h5 [--split test] [--json FILE]

Per-frame accuracy averages over every frame of every video, and a video's early
frames are many. This script grades an *oracle that wakes up at frame k*: before
frame ``k`` it answers the more frequent ground-truth label of that frame index among
the training videos (the best answer without looking), from ``k`` on the ground truth
itself. Its per-frame accuracy on the graded split is the most any anticipator can
reach that knows nothing of the outcome before frame ``k``; the table gives it for
each ``k``, and the latest ``k`` that still reaches each target (97 %, the issue's;
91.183 %, the thesis').

It then says how little the frames show by then: the image displacement (pixels) at
frame ``k`` between a ball fired with the nominal velocity (at the robot's start) and
one fired with the largest velocity offset of the launch in x (sideways), y (along
the flight: faster or slower) or z (up), all from the launch point, in the body
camera of the file's env (pinhole projection, ballistic flight, no bounce yet). Every
launch of the benchmark departs less than that from the collision course, and a
launch near the hit/miss boundary much less. And how much of the flight the camera
sees: the share of the graded hit videos and of the miss videos whose frame ``k``
shows the ball (red pixels, as ``anticipation_cue.py`` finds them). Last, which part of
the launch decides the outcome: the share of all the file's videos that are hits, by
thirds of each velocity offset's range (the launch redrawn from each video's seed).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import mujoco
import numpy as np

from anticipation_cue import ball_mask  # this folder (the script's own) is on sys.path
from robopain.anticipate.evaluation import ground_truth_labels
from robopain.anticipate.videos import (
    VideoConfig,
    VideoData,
    VideoGroundTruth,
    load_video_ground_truth,
    load_videos,
    make_camera_env,
)
from robopain.atomic import write_json_atomic
from robopain.bodies import DodgeBallBody
from robopain.config import build
from robopain.sim.launch import GRAVITY, BallLaunch, aimed_velocities

TARGETS = {"issue": 0.97, "thesis": 0.91183}


def frame_labels(data: VideoData, truth: VideoGroundTruth, split: str) -> list[np.ndarray]:
    """Ground-truth future-collision labels of every frame of each video of ``split``."""
    return [ground_truth_labels(video, data, truth, None) for video in data.videos(split)]


def prior_by_frame(labels: list[np.ndarray]) -> np.ndarray:
    """bool ``(T_max,)``: the more frequent label of each frame index (False where no video is that long)."""
    length = max(len(x) for x in labels)
    positives, counts = np.zeros(length), np.zeros(length)
    for x in labels:
        positives[: len(x)] += x
        counts[: len(x)] += 1
    return positives > counts / 2


def oracle_accuracy(labels: list[np.ndarray], prior: np.ndarray, wake: int) -> float:
    """Per-frame accuracy of ``prior`` (one answer per frame index, as long as the longest video)
    before frame ``wake`` and of the truth from it on."""
    correct = 0
    for x in labels:
        early = x[:wake]
        correct += int((early == prior[: len(early)]).sum()) + len(x) - len(early)
    return correct / sum(len(x) for x in labels)


def image_drift(env, frames: list[int]) -> dict[str, list[float | None]]:
    """Pixels between the nominal ball's image and the largest x / y / z velocity offset's at each
    frame; None once either ball's centre has left the image (or passed the camera)."""
    env.reset(seed=0)
    launch, model, data = env.launch, env.model, env.data
    camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, env.camera_name)
    mujoco.mj_forward(model, data)
    position, rotation = data.cam_xpos[camera].copy(), data.cam_xmat[camera].reshape(3, 3).copy()
    height = env.image_size[0]
    focal = height / 2 / math.tan(math.radians(model.cam_fovy[camera]) / 2)
    start = np.array([0.0, launch.distance, launch.height])
    nominal = aimed_velocities(launch, start, (0.0, 0.0))[0]

    def pixel(velocity: np.ndarray, t: float) -> np.ndarray | None:
        ball = start + velocity * t + 0.5 * np.array([0.0, 0.0, -GRAVITY]) * t**2
        x, y, z = rotation.T @ (ball - position)  # camera frame: looks along -z, y up
        image = focal * np.array([x, y]) / -z if z < 0 else None
        return image if image is not None and np.abs(image).max() <= height / 2 else None

    def distance(velocity: np.ndarray, k: int) -> float | None:
        a, b = pixel(velocity, k * env.control_period), pixel(nominal, k * env.control_period)
        return None if a is None or b is None else float(np.linalg.norm(a - b))

    drift = {}
    for axis, name in ((0, "sideways (x)"), (1, "along the flight (y)"), (2, "up (z)")):
        offset = np.zeros(3)
        offset[axis] = launch.velocity_spread[axis]
        drift[name] = [distance(nominal + offset, k) for k in frames]
    return drift


def ball_in_view(data: VideoData, truth: VideoGroundTruth, split: str, frames: list[int]) -> dict[str, list]:
    """Share of ``split``'s hit videos and of its miss videos whose frame ``k`` shows the ball,
    for each ``k`` of ``frames`` (None where no such video is that long)."""
    shown: dict[str, list[list[bool]]] = {"hit videos": [[] for _ in frames], "miss videos": [[] for _ in frames]}
    for video in data.videos(split):
        visible = ball_mask(video.frames).any(axis=(1, 2))
        group = shown["hit videos" if truth.of(video, data)[0].any() else "miss videos"]
        for index, k in enumerate(frames):
            if k < len(visible):
                group[index].append(bool(visible[k]))
    return {name: [float(np.mean(x)) if x else None for x in values] for name, values in shown.items()}


def hit_share_by_offset(
    env_config: DodgeBallBody, launch: BallLaunch, data: VideoData, truth: VideoGroundTruth
) -> dict[str, list[float | None]]:
    """Share of hit videos among all of ``data``'s videos whose launch velocity offset along x, y or z
    lies in the low, middle or high third of its range (None for an empty third). The launches are
    redrawn by resetting a state-only env with each video's seed: the camera draws no random numbers."""
    spread = np.asarray(launch.velocity_spread)
    env = env_config.make_env(num_balls=1, launch=launch)
    offsets, hits = [], []
    for split in ("train", "validation", "test"):
        for video in data.videos(split):
            env.reset(seed=video.seed)
            offsets.append(env.launch_draw().velocity_offsets[0])
            hits.append(bool(truth.of(video, data)[0].any()))
    env.close()
    offsets, hits = np.array(offsets), np.array(hits)
    thirds = np.clip(np.floor((offsets / np.where(spread > 0, spread, 1) + 1) * 1.5), 0, 2).astype(int)
    return {
        axis: [
            float(hits[thirds[:, i] == third].mean()) if (thirds[:, i] == third).any() else None for third in range(3)
        ]
        for i, axis in enumerate(("x", "y", "z"))
    }


def _percent(share: float | None) -> str:
    return "-" if share is None else f"{100 * share:.0f} %"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("videos", type=Path, help="a video file of robopain anticipate run (stationary robot)")
    parser.add_argument("--split", default="test", choices=("validation", "test"), help="videos graded (default test)")
    parser.add_argument(
        "--frames", type=int, nargs="+", default=[0, 2, 4, 6, 8, 10, 12, 15, 20, 25, 30, 35, 40, 45, 50, 60]
    )
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/anticipation_ceiling.json"))
    args = parser.parse_args()
    data, truth = load_videos(args.videos), load_video_ground_truth(args.videos)  # read once
    prior = prior_by_frame(frame_labels(data, truth, "train"))
    graded = frame_labels(data, truth, args.split)
    longest = max(len(x) for x in graded)
    prior = np.pad(prior, (0, max(longest - len(prior), 0)))  # no training video that long: answer "no hit"
    env_config, video_config = build(DodgeBallBody, data.attrs["env"]), build(VideoConfig, data.attrs["config"])
    env = make_camera_env(env_config, video_config)
    latest = {
        name: max((k for k in range(longest + 1) if oracle_accuracy(graded, prior, k) >= target), default=None)
        for name, target in TARGETS.items()
    }
    frames = sorted(set(args.frames) | {k for k in latest.values() if k is not None})
    drift = image_drift(env.unwrapped, frames)
    by_offset = hit_share_by_offset(env_config, video_config.launch, data, truth)
    env.close()
    in_view = ball_in_view(data, truth, args.split, frames)
    first_contacts = [
        int(np.argmax(hits > 0)) for hits in (truth.of(v, data)[0] for v in data.videos(args.split)) if hits.any()
    ]
    rows = []
    print(f"{args.videos}: {len(graded)} {args.split} videos, {sum(len(x) for x in graded)} frames; "
          f"control period {env.control_period} s; {env.image_size[0]}x{env.image_size[1]} body camera")  # fmt: skip
    print("| wakes at frame | time (s) | oracle per-frame accuracy | widest drift (px): "
          + " | ".join(drift) + " | ball in view: " + " | ".join(in_view) + " |")  # fmt: skip
    print("|---" * (3 + len(drift) + len(in_view)) + "|")  # fmt: skip
    for index, k in enumerate(frames):
        row = {"frame": k, "time_s": k * env.control_period, "oracle_accuracy": oracle_accuracy(graded, prior, k)}
        row |= {f"drift {name} px": values[index] for name, values in drift.items()}
        row |= {f"ball in view, {name}": values[index] for name, values in in_view.items()}
        rows.append(row)
        cells = ["-" if drift[name][index] is None else f"{drift[name][index]:.2f}" for name in drift]
        cells += [_percent(in_view[name][index]) for name in in_view]
        print(f"| {k} | {row['time_s']:.3f} | {100 * row['oracle_accuracy']:.2f} % | " + " | ".join(cells) + " |")
    for name, target in TARGETS.items():
        print(f"{name} target {100 * target:g} %: the outcome must be known from frame {latest[name]} on")
    print(f"median first contact of the {len(first_contacts)} hit videos: frame {np.median(first_contacts):g}")
    print("\nhit videos among all videos, by third of the launch's velocity offset range (low / middle / high):")
    for axis, shares in by_offset.items():
        print(f"  {axis}: " + " / ".join(_percent(share) for share in shares))
    write_json_atomic(
        args.json,
        {"videos": str(args.videos), "split": args.split, "videos graded": len(graded), "latest wake": latest,
         "targets": TARGETS, "rows": rows, "hit share by velocity offset third": by_offset,
         "median first contact frame": float(np.median(first_contacts))},
    )  # fmt: skip
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
