"""Whether the thesis task's opening pain can be foreseen from the simulator's state: a classifier as a reference.

    python benchmarks/opening_predictability.py [--detector runs/default/detect/detector.pt] \\
        [--decision-steps 0 8] [--episodes 3000] [--first-seed 900000] [--json FILE]

A reference for the camera learners, not a learner: for each of ``--episodes`` episodes (reset
seeds from 900,000, apart from every graded and validation range) and each decision step
``k``, the robot drives full right for ``k`` control steps (what the kept policies do first),
and then each of full right and full left is held for 64 control steps (held-action Q's
horizon) from there, rewarded by the detector's pain; the label of (episode, action) is
whether the detector flagged a step of that hold, as in training. The features are the
simulator's whole state at step ``k`` (MuJoCo's ``qpos`` and ``qvel``: the robot's and every
ball's position and velocity), which no policy sees. A small MLP is fitted per action on 80 %
of the episodes and scored on the rest (AUROC; 0.5 is chance): how much of the opening choice
this model finds in the world's exact state at that step (one small model: a low AUROC says
that it finds no signal at this size of data, not that there is none). Ground truth is read
here to measure the learning problem, never to train a policy or label its data.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from opening_choice import hold_hurts  # this folder (the script's own) is on sys.path
from robopain.atomic import write_json_atomic
from robopain.detect.detector import PerturbationDetector
from robopain.detect.evaluation import auroc
from robopain.rl.rewards import IntrinsicReward
from robopain.rl.tasks import TaskConfig
from robopain.tables import markdown_table

FULL_RIGHT, FULL_LEFT = 0, 4  # DodgeBallEnv's actions
HORIZON = 64
"""Control steps of each hold (held-action Q's ``heldq.horizon`` on the thesis task)."""
TEST_FRACTION = 0.2


def world_state(env: IntrinsicReward) -> np.ndarray:
    """The simulator's ``qpos`` and ``qvel``, concatenated (float64)."""
    data = env.unwrapped.data
    return np.concatenate((data.qpos, data.qvel)).copy()


def sample(env: IntrinsicReward, seed: int, step: int) -> tuple[np.ndarray, list[bool]]:
    """The world's state after ``step`` control steps of full right from reset ``seed``, and per
    held action (full right, full left) whether the detector flags one of its steps."""
    env.reset(seed=seed)
    for _ in range(step):
        env.step(FULL_RIGHT)
    features = world_state(env)
    before = [FULL_RIGHT] * step
    return features, [hold_hurts(env, before, action, HORIZON, seed) for action in (FULL_RIGHT, FULL_LEFT)]


def held_out_auroc(features: np.ndarray, labels: np.ndarray, seed: int = 0) -> float:
    """A two-layer MLP fitted by cross-entropy on the first 80 % of the episodes, its AUROC on the rest."""
    split = int(len(features) * (1 - TEST_FRACTION))
    mean, std = features[:split].mean(0), features[:split].std(0) + 1e-6
    x = torch.as_tensor((features - mean) / std, dtype=torch.float32)
    y = torch.as_tensor(labels, dtype=torch.float32)
    torch.manual_seed(seed)
    model = torch.nn.Sequential(
        torch.nn.Linear(x.shape[1], 128),
        torch.nn.ReLU(),
        torch.nn.Linear(128, 128),
        torch.nn.ReLU(),
        torch.nn.Linear(128, 1),
    )
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3, weight_decay=1e-4)
    for _ in range(300):
        optimiser.zero_grad()
        loss = torch.nn.functional.binary_cross_entropy_with_logits(model(x[:split])[:, 0], y[:split])
        loss.backward()
        optimiser.step()
    with torch.no_grad():
        scores = model(x[split:])[:, 0].numpy()
    return auroc(scores, labels[split:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--detector", type=Path, default=Path("runs/default/detect/detector.pt"))
    parser.add_argument("--decision-steps", type=int, nargs="+", default=[0, 8], help="control steps")
    parser.add_argument("--episodes", type=int, default=3000)
    parser.add_argument("--first-seed", type=int, default=900_000)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    detector = PerturbationDetector.load(args.detector)
    env = IntrinsicReward(TaskConfig(task="thesis").make_env(detector.env_config(), camera=False), detector)
    report = {"detector": str(args.detector), "first_seed": args.first_seed, "episodes": args.episodes,
              "horizon": HORIZON, "decision_steps": {}}  # fmt: skip
    lines = []
    for step in args.decision_steps:
        drawn = [sample(env, seed, step) for seed in range(args.first_seed, args.first_seed + args.episodes)]
        features = np.stack([f for f, _ in drawn])
        labels = np.array([hurt for _, hurt in drawn], dtype=bool)
        figures = {}
        for k, name in enumerate(("full right", "full left")):
            figures[name] = {
                "hurt": float(labels[:, k].mean()),
                "held-out auroc": held_out_auroc(features, labels[:, k]),
            }
            lines.append((str(step), name, f"{figures[name]['hurt']:.3f}", f"{figures[name]['held-out auroc']:.3f}"))
        report["decision_steps"][str(step)] = figures
        print(lines[-2], lines[-1], flush=True)
    print(
        "\n".join(
            markdown_table(("decision step", "hold", "hold hurts", "held-out AUROC from the world's state"), lines)
        )
    )
    if args.json:
        write_json_atomic(args.json, report)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
