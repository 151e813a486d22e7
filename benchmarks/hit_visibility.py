"""Whether the robot's camera could have seen each ball that hit it, in the moments before the hit.

    python benchmarks/hit_visibility.py [--task thesis] [--policies 4 0] [--episodes 200]
        [--json benchmarks/results/hit_visibility_thesis.json]

Plays each fixed policy (:mod:`robopain.sim.policies`) on an eight-ball task, state only,
and for every ground-truth hit looks back over the control steps before it: was the
centre of the ball that hit inside the robot camera's field of view (``fovy`` of the
``robot_camera``, square images), in front of the camera? A hit whose ball was out of
view for the whole warning window (by default 0.1-0.5 s before the hit: enough time to
drive out of the way, not so early that the ball's path was still to change) cannot be
foreseen from the current frames alone; a policy could foresee it only from memory of
the ball's earlier flight, if at all. Ground truth is read here to measure, never to train.
Reset seeds from 900,000 (outside every training, validation and graded range).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from robopain.bodies import DodgeBallBody
from robopain.rl.tasks import TaskConfig
from robopain.sim.dodgeball_scene import ROBOT_CAMERA
from robopain.sim.policies import make_policy

FIRST_SEED = 900_000


def _in_view(env, ball_ids: np.ndarray) -> np.ndarray:
    """Whether each ball's centre projects inside the robot camera's image, bool ``(N,)``."""
    model, data = env.model, env.data
    camera = model.camera(ROBOT_CAMERA).id
    half = np.tan(np.radians(model.cam_fovy[camera]) / 2)
    rotation = data.cam_xmat[camera].reshape(3, 3)  # columns: the camera's x (right), y (up), z (backward)
    local = (data.xpos[ball_ids] - data.cam_xpos[camera]) @ rotation
    depth = -local[:, 2]
    return (depth > 0) & (np.abs(local[:, 0]) < half * depth) & (np.abs(local[:, 1]) < half * depth)


def measure(task: TaskConfig, policy_name: str, episodes: int, window: tuple[float, float]) -> dict:
    """Hits of ``policy_name`` and how many had their ball in view during ``window`` (s before the hit)."""
    env = task.make_env(DodgeBallBody(), camera=False).unwrapped
    policy = make_policy(policy_name)
    rng = np.random.default_rng(0)
    early, late = (round(seconds / env.control_period) for seconds in (window[1], window[0]))
    hits, seen = 0, 0
    for episode in range(episodes):
        observation, _ = env.reset(seed=FIRST_SEED + episode)
        history: list[np.ndarray] = []  # in view, per step, bool (N,)
        touching = np.zeros(env.num_balls, dtype=bool)
        while True:
            observation, _, terminated, truncated, info = env.step(policy(observation, rng))
            history.append(_in_view(env, env._ball_body_ids))
            started = np.asarray(info["hit_balls"]) & ~touching
            touching = np.asarray(info["hit_balls"])
            for ball in np.flatnonzero(started)[: info["hits"]]:  # a ball touching again within 0.1 s is no new hit
                hits += 1
                views = [h[ball] for h in history[max(len(history) - 1 - early, 0) : max(len(history) - late, 0)]]
                seen += bool(np.any(views))
            if terminated or truncated:
                break
    return {
        "policy": policy_name,
        "episodes": episodes,
        "hits": hits,
        "hits seen in the window": seen,
        "seen %": 100.0 * seen / hits if hits else float("nan"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="thesis", choices=("thesis", "tracking"))
    parser.add_argument("--policies", nargs="+", default=["4", "0"])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--window", type=float, nargs=2, default=(0.1, 0.5), help="seconds before the hit")
    parser.add_argument("--json", type=Path, help="write the figures here")
    args = parser.parse_args()
    rows = [measure(TaskConfig(task=args.task), p, args.episodes, tuple(args.window)) for p in args.policies]
    for row in rows:
        print(row)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {"task": args.task, "window_seconds": list(args.window), "first_seed": FIRST_SEED, "rows": rows}
        args.json.write_text(json.dumps(payload, indent=2) + "\n")


if __name__ == "__main__":
    main()
