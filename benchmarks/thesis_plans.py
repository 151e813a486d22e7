"""What the thesis task asks of a learner: one choice of direction at the start, measured with plans.

    python benchmarks/thesis_plans.py [--detector runs/default/detect/detector.pt] [--episodes 200] \\
        [--first-seed 60000] [--stop-after 40 60] [--horizons 48 64 96] [--threshold-scale 1.0] \\
        [--num-balls 8] [--json FILE]

Plays the thesis task's first ``--episodes`` validation episodes (reset seeds from 60,000;
``--first-seed 40000 --episodes 500``: the graded episodes, for a plan chosen on the
validation ones) with
open-loop plans on a state-only env rewarded by the detector's pain: full right and full left
held to the end, and full right or full left for ``--stop-after`` control steps, then standing
still, and standing still throughout. ``--num-balls`` plays the task with fewer (or more)
balls, the scenes of a curriculum over the number of balls (``heldq.curriculum_balls``).
For each plan: ground-truth hits per simulation, the detector's flagged steps per
episode and when they come. Then, for each mirrored pair (right or left), two per-episode
choices of direction, both clairvoyant, as bounds:

* by ground truth: the direction with fewer hits in that episode, the best any choice made
  at the start could do with these plans (with how often both directions are hit);
* by pain within ``h`` steps: the direction that the detector's flags in the first ``h``
  control steps favour (the one with none where only the other has some; full right on a
  tie), which is what a learner that predicted its own pain perfectly from the first frames
  would choose, with ``h`` its horizon (held-action Q's ``heldq.horizon``).

Ground truth is read here to grade the plans, never to train.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from robopain.atomic import write_json_atomic
from robopain.detect.detector import PerturbationDetector
from robopain.rl.rewards import IntrinsicReward, IntrinsicRewardConfig
from robopain.rl.tasks import TaskConfig
from robopain.tables import markdown_table

VALIDATION_SEED = 60_000  # the validation episodes (robopain.study.rl's validation range)
FULL_RIGHT, STOP, FULL_LEFT = 0, 2, 4  # DodgeBallEnv's actions


def plan_actions(direction: int, stop_after: int | None, steps: int) -> np.ndarray:
    """``direction`` for ``stop_after`` control steps (all ``steps`` if None), then :data:`STOP`."""
    actions = np.full(steps, direction)
    if stop_after is not None:
        actions[stop_after:] = STOP
    return actions


def play(env: IntrinsicReward, actions: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """One episode of an open-loop plan: per control step, flagged by the detector (bool) and ground-truth hits."""
    env.reset(seed=seed)
    flags, hits = [], []
    for action in actions:
        _, reward, terminated, truncated, info = env.step(int(action))
        flags.append(reward < 0)
        hits.append(info["hits"])
        if terminated or truncated:
            return np.asarray(flags), np.asarray(hits)
    raise ValueError(f"a plan of {len(actions)} steps is shorter than the episode; pass more steps")


def choose_by_pain(flags_right: list[np.ndarray], flags_left: list[np.ndarray], horizon: int) -> np.ndarray:
    """Per episode, True where the pain in the first ``horizon`` steps picks full left: the
    left plan felt nothing there while the right plan did (full right on a tie)."""
    right = np.array([f[:horizon].any() for f in flags_right])
    left = np.array([f[:horizon].any() for f in flags_left])
    return right & ~left


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--detector", type=Path, default=Path("runs/default/detect/detector.pt"))
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--first-seed", type=int, default=VALIDATION_SEED, help="reset seed of the first episode")
    parser.add_argument("--stop-after", type=int, nargs="+", default=[40, 60], help="control steps before stopping")
    parser.add_argument("--horizons", type=int, nargs="+", default=[48, 64, 96], help="pain horizons (control steps)")
    parser.add_argument("--threshold-scale", type=float, default=1.0, help="IntrinsicRewardConfig.threshold_scale")
    parser.add_argument("--num-balls", type=int, default=8, help="balls per episode (the task has 8)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    if args.episodes < 1 or args.num_balls < 1 or min(args.stop_after) < 1 or min(args.horizons) < 1:
        parser.error("--episodes, --num-balls, --stop-after and --horizons take positive counts")
    torch.set_num_threads(1)
    detector = PerturbationDetector.load(args.detector)
    task = TaskConfig(task="thesis", num_balls=args.num_balls)
    env = IntrinsicReward(task.make_env(detector.env_config(), camera=False), detector,
                          IntrinsicRewardConfig(threshold_scale=args.threshold_scale))  # fmt: skip
    steps = int(np.ceil(env.unwrapped.config.time_limit / env.unwrapped.config.control_period)) + 10
    seeds = range(args.first_seed, args.first_seed + args.episodes)

    def played(actions: np.ndarray) -> dict[str, list | np.ndarray]:
        episodes = [play(env, actions, seed) for seed in seeds]
        return {"flags": [f for f, _ in episodes], "hits": np.array([h.sum() for _, h in episodes]),
                "hit steps": np.concatenate([np.flatnonzero(h) for _, h in episodes])}  # fmt: skip

    plans, pairs = {}, []
    for stop_after in (None, *args.stop_after):
        suffix = "" if stop_after is None else f" for {stop_after} steps, then stop"
        names = (f"full right{suffix}", f"full left{suffix}")
        for name, direction in zip(names, (FULL_RIGHT, FULL_LEFT), strict=True):
            plans[name] = played(plan_actions(direction, stop_after, steps))
        pairs.append(names)
    plans["stand still"] = played(plan_actions(STOP, None, steps))
    report = {"task": task.describe(), "detector": str(args.detector), "threshold_scale": args.threshold_scale,
              "first_seed": args.first_seed, "episodes": args.episodes, "plans": {}, "choices": []}  # fmt: skip
    for name, plan in plans.items():
        flag_steps = np.concatenate([np.flatnonzero(f) for f in plan["flags"]])
        report["plans"][name] = {
            "hits per simulation": float(plan["hits"].mean()),
            "simulations hit": float(np.mean(plan["hits"] > 0)),
            "hit steps, 10th/50th/90th percentile": np.percentile(plan["hit steps"], [10, 50, 90]).tolist()
            if len(plan["hit steps"])
            else None,
            "flagged steps per episode": float(np.mean([f.sum() for f in plan["flags"]])),
            "flagged steps, median step": float(np.median(flag_steps)) if len(flag_steps) else None,
        }
    for right, left in pairs:
        hits_right, hits_left = plans[right]["hits"], plans[left]["hits"]
        choice = {
            "pair": [right, left],
            "both hit": float(np.mean((hits_right > 0) & (hits_left > 0))),
            "by ground truth": float(np.minimum(hits_right, hits_left).mean()),
        }
        for horizon in args.horizons:
            picks_left = choose_by_pain(plans[right]["flags"], plans[left]["flags"], horizon)
            choice[f"by pain within {horizon} steps"] = float(np.where(picks_left, hits_left, hits_right).mean())
        report["choices"].append(choice)
    for name, plan in report["plans"].items():
        print(f"{name}: {plan['hits per simulation']:.3f} hits/sim ({100 * plan['simulations hit']:.1f} % hit, "
              f"hit steps {plan['hit steps, 10th/50th/90th percentile']}), {plan['flagged steps per episode']:.2f} "
              f"flagged steps per episode (median step {plan['flagged steps, median step']})")  # fmt: skip
    keys = [key for key in report["choices"][0] if key != "pair"]  # "both hit", then the choices
    print("\n".join(markdown_table(("plans", *keys), [(" / ".join(c["pair"]), *(f"{c[k]:.3f}" for k in keys))
                                                       for c in report["choices"]])))  # fmt: skip
    if args.json:
        write_json_atomic(args.json, report)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
