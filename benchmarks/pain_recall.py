"""How many of an eight-ball task's hits the robot feels: the detector's recall per hit, by impulse.

    python benchmarks/pain_recall.py [--task thesis] [--policies 4 0 random] [--episodes 100] \\
        [--detector runs/default/detect/detector.pt] [--json benchmarks/results/pain_recall_thesis.json]

Each policy plays ``--episodes`` episodes of the task (reset seeds 900,000 on, apart from
every graded and validation range) with the detector's pain reward
(:class:`robopain.rl.rewards.IntrinsicReward`). A ground-truth hit counts as felt when the
detector flags a step from the hit's step to 5 steps after it. Ground truth is read here
to measure the reward, never to train: a learner rewarded by pain can only learn to avoid
the hits it feels.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from robopain.detect.detector import PerturbationDetector
from robopain.rl.rewards import IntrinsicReward
from robopain.rl.tasks import TaskConfig
from robopain.sim.policies import make_policy

FIRST_SEED = 900_000
FELT_WITHIN = 5
"""Control steps after a hit's first step in which a flag counts as feeling it."""
IMPULSE_BINS = ((0.0, 0.1), (0.1, 0.3), (0.3, 1.0), (1.0, None))
"""Contact impulse of a hit's first four steps (N s)."""


WALL_DISTANCE = 0.25
"""A flagged step away from the balls counts as at a wall when the robot is this close to an end wall (m)."""


def hits_felt(env: IntrinsicReward, policy_name: str, episodes: int) -> tuple[list[tuple[bool, float]], int, int]:
    """``(felt, impulse)`` of every ground-truth hit of ``episodes`` episodes of ``policy_name``; the
    number of flagged steps away from any ball (no ball touching, no hit in the 5 steps before), and
    how many of those came within :data:`WALL_DISTANCE` of an end wall."""
    policy, found, away, at_wall = make_policy(policy_name), [], 0, 0
    wall = env.unwrapped.lane_half_width - WALL_DISTANCE
    for episode in range(episodes):
        seed = FIRST_SEED + episode
        observation, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        hits, flags, impulses, xs, done = [], [], [], [], False
        while not done:
            observation, _, terminated, truncated, info = env.step(policy(observation, rng))
            xs.append(abs(float(observation["state"][0])))
            hits.append(info["hits"])
            flags.append(info["pain"])
            impulses.append(float(np.sum(info["contact_impulse"])))
            done = terminated or truncated
        for t in np.flatnonzero(hits):
            found.append((bool(np.any(flags[t : t + FELT_WITHIN + 1])), float(np.sum(impulses[t : t + 4]))))
        contact = np.convolve(np.asarray(hits) > 0, np.ones(FELT_WITHIN + 1), mode="full")[: len(hits)] > 0
        touching = contact | (np.asarray(impulses) > 0)
        lonely = np.asarray(flags) & ~touching
        away += int(lonely.sum())
        at_wall += int(np.sum(lonely & (np.asarray(xs) > wall)))
    return found, away, at_wall


def summarise(found: list[tuple[bool, float]], away: int, at_wall: int, episodes: int) -> dict:
    felt = np.array([f for f, _ in found], dtype=bool)
    impulse = np.array([i for _, i in found])
    bins = []
    for low, high in IMPULSE_BINS:
        inside = (impulse >= low) & (impulse < (np.inf if high is None else high))
        bins.append({"impulse_ns": [low, high], "hits": int(inside.sum()),
                     "felt": float(felt[inside].mean()) if inside.any() else None})  # fmt: skip
    return {
        "episodes": episodes,
        "hits_per_episode": len(found) / episodes,
        "felt": float(felt.mean()) if len(felt) else None,
        "felt_hits_per_episode": float(felt.sum()) / episodes,
        "flagged_steps_away_from_balls_per_episode": away / episodes,
        "of_them_at_a_wall": at_wall / away if away else None,
        "by_impulse": bins,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="thesis", choices=("thesis", "tracking"))
    parser.add_argument("--policies", nargs="+", default=["4", "0", "random"])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--detector", type=Path, default=Path("runs/default/detect/detector.pt"))
    parser.add_argument("--json", type=Path)
    parser.add_argument(
        "--threshold-scale", type=float, default=1.0, help="multiply the detector's threshold (a more sensitive pain)"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    detector = PerturbationDetector.load(args.detector)
    env = IntrinsicReward(TaskConfig(task=args.task).make_env(detector.env_config(), camera=False), detector)
    if args.threshold_scale != 1.0:
        detector.set_threshold(detector.threshold * args.threshold_scale)
    results = {name: summarise(*hits_felt(env, name, args.episodes), args.episodes) for name in args.policies}
    for name, result in results.items():
        bins = ", ".join(
            f"{b['impulse_ns'][0]}-{b['impulse_ns'][1] or 'inf'} N s: "
            + ("-" if b["felt"] is None else f"{100 * b['felt']:.0f} % of {b['hits']}")
            for b in result["by_impulse"]
        )
        print(
            f"{name}: {result['hits_per_episode']:.3f} hits per episode, "
            + ("none felt or missed" if result["felt"] is None else f"{100 * result['felt']:.0f} % felt")
            + f" ({bins}); "
            f"{result['flagged_steps_away_from_balls_per_episode']:.3f} flagged steps per episode away from any ball"
            + (
                ""
                if result["of_them_at_a_wall"] is None
                else f", {100 * result['of_them_at_a_wall']:.0f} % of them at a wall"
            )
        )
    if args.json:
        report = {"task": args.task, "detector": str(args.detector), "threshold_scale": args.threshold_scale,
                  "felt_within_steps": FELT_WITHIN, "first_seed": FIRST_SEED, "policies": results}  # fmt: skip
        args.json.write_text(json.dumps(report, indent=1) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
