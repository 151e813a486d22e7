"""How well a held-action Q network reads the thesis task's opening decision from its first frames.

    python benchmarks/opening_choice.py --policy runs/.../learners/heldq_cnn/checkpoint.pt \\
        [--detector runs/default/detect/detector.pt] [--episodes 200] [--first-seed 60000] [--json FILE]

In the thesis task every ball is in flight from the first step, so the first decision is the
one that matters. For each of ``--episodes`` validation episodes (reset seeds from 60,000),
this script reads the network's P(hurt | hold a) at the first decision, for each of the
actions it chooses among, and then plays each of those actions held for the network's
horizon from the same reset, rewarded by the detector's pain (the detector it was trained
with: pass it). The label of (episode, action) is the network's own: whether the detector
flagged a step of that hold. Per action it reports how often the hold hurts and the AUROC of
the network's P(hurt) against it (0.5: it tells these episodes apart no better than chance);
then the pain rate of the action the network prefers at the first decision, beside the best
single action and the clairvoyant choice (an action with no pain, where there is one).

Ground truth is not read; the labels are the detector's pain, as in training.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from robopain.atomic import write_json_atomic
from robopain.bodies import DodgeBallBody
from robopain.detect.detector import PerturbationDetector
from robopain.detect.evaluation import auroc
from robopain.rl.held_q import load_heldq_network, safety_logits
from robopain.rl.rewards import IntrinsicReward
from robopain.rl.tasks import TaskConfig, make_policy_env
from robopain.tables import markdown_table

VALIDATION_SEED = 60_000  # the validation episodes (robopain.study.rl's validation range)


def opening_hurt(network, task: TaskConfig, body: DodgeBallBody, seed: int) -> np.ndarray:
    """The network's P(hurt | hold a) ``(A,)`` at the first decision of episode ``seed``."""
    env = make_policy_env(task, body, camera=True)
    try:
        observation, _ = env.reset(seed=seed)
        with torch.no_grad():
            return torch.sigmoid(-safety_logits(network, observation)).numpy()
    finally:
        env.close()


def hold_hurts(env: IntrinsicReward, action: int, steps: int, seed: int) -> bool:
    """Whether the detector flags a step of ``action`` held for ``steps`` control steps from reset ``seed``."""
    env.reset(seed=seed)
    for _ in range(steps):
        _, reward, terminated, truncated, _ = env.step(action)
        if reward < 0:
            return True
        if terminated or truncated:
            return False
    return False


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", type=Path, required=True, help="a held-action Q checkpoint.pt or policy.pt")
    parser.add_argument("--detector", type=Path, default=Path("runs/default/detect/detector.pt"))
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--first-seed", type=int, default=VALIDATION_SEED)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    detector = PerturbationDetector.load(args.detector)
    body = detector.env_config()
    task = TaskConfig(task="thesis")
    size = task.image_size
    network, config = load_heldq_network(args.policy, (6, size, size), len(body.observed_state_labels), 5)
    actions = list(config.policy_actions or range(5))
    pain_env = IntrinsicReward(task.make_env(body, camera=False), detector)
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    predicted = np.array([opening_hurt(network, task, body, seed)[actions] for seed in seeds])
    hurt = np.array([[hold_hurts(pain_env, a, config.horizon, seed) for a in actions] for seed in seeds])
    preferred = predicted.argmin(1)
    rows = {
        str(a): {
            "hurt": float(hurt[:, k].mean()),
            "auroc": float(auroc(predicted[:, k], hurt[:, k])) if 0 < hurt[:, k].sum() < len(hurt) else None,
            "mean predicted": float(predicted[:, k].mean()),
            "preferred": float((preferred == k).mean()),
        }
        for k, a in enumerate(actions)
    }
    report = {
        "policy": str(args.policy),
        "detector": str(args.detector),
        "first_seed": args.first_seed,
        "episodes": args.episodes,
        "horizon": config.horizon,
        "actions": rows,
        "preferred hurt": float(hurt[np.arange(len(hurt)), preferred].mean()),
        "best single action hurt": float(hurt.mean(0).min()),
        "clairvoyant hurt": float(hurt.all(1).mean()),
    }
    lines = [(a, f"{r['hurt']:.3f}", "-" if r["auroc"] is None else f"{r['auroc']:.3f}",
              f"{r['mean predicted']:.3f}", f"{100 * r['preferred']:.0f} %") for a, r in rows.items()]  # fmt: skip
    print("\n".join(markdown_table(("action", "hold hurts", "AUROC of P(hurt)", "mean P(hurt)", "preferred"), lines)))
    print(
        f"the preferred action's hold hurts in {report['preferred hurt']:.3f} of the episodes; "
        f"the best single action's in {report['best single action hurt']:.3f}; "
        f"a clairvoyant choice's in {report['clairvoyant hurt']:.3f}"
    )
    if args.json:
        write_json_atomic(args.json, report)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
