"""How well a held-action Q network reads the thesis task's opening decisions from its frames.

    python benchmarks/opening_choice.py --policy runs/.../learners/heldq_cnn/checkpoint.pt \\
        [--detector runs/default/detect/detector.pt] [--decision-steps 0 4 8] [--episodes 200] \\
        [--first-seed 60000] [--switch-margin M] [--json FILE]

In the thesis task every ball is in flight from the first step, so the first decisions are
the ones that matter. For each of ``--episodes`` validation episodes (reset seeds from 60,000)
and each decision step ``k``, the policy acts greedily (at the margin it was kept with) for
the first ``k`` control steps; then this script reads the network's P(hurt | hold a) for each
of the actions it chooses among, and plays each of them held for the network's horizon from
there (the same reset, the same first ``k`` actions), rewarded by the detector's pain (the
detector it was trained with: pass it). The label of (episode, action) is the network's own:
whether the detector flagged a step of that hold. Per action it reports how often the hold
hurts and the AUROC of the network's P(hurt) against it (0.5: it tells these episodes apart
no better than chance); then the pain rate of the hold the network prefers, beside the best
single action and a clairvoyant choice (an action with no pain, where there is one). At step
0 both of the policy's frames are the first one, so no ball's motion is in view yet.

Ground truth is not read; the labels are the detector's pain, as in training.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from robopain.atomic import write_json_atomic
from robopain.detect.detector import PerturbationDetector
from robopain.detect.evaluation import auroc
from robopain.rl.held_q import HeldQAgent, load_heldq_network, safety_logits
from robopain.rl.rewards import IntrinsicReward
from robopain.rl.tasks import TaskConfig, make_policy_env
from robopain.study.rl import RLConfig
from robopain.tables import markdown_table

VALIDATION_SEED = RLConfig().validation.seed
"""The first of the RL stage's validation episodes."""


def decision_point(network, config, env, seed: int, step: int):
    """The network's P(hurt | hold a) ``(A,)`` at control step ``step`` of episode ``seed`` of
    ``env`` (a policy-observation env with its camera), the greedy policy having acted until
    then, and the actions it took."""
    agent = HeldQAgent(network, "policy", config)
    agent.attach(None)
    observation, _ = env.reset(seed=seed)
    taken: list[int] = []
    for k in range(step):
        batch = {key: value[None] for key, value in observation.items()}
        taken.append(int(agent.act(batch, np.array([k == 0]))[0]))
        observation, _, terminated, truncated, _ = env.step(taken[-1])
        if terminated or truncated:
            raise ValueError(f"episode {seed} ended before control step {step}; choose earlier decision steps")
    with torch.no_grad():
        return torch.sigmoid(-safety_logits(network, observation)).numpy(), taken


def hold_hurts(env: IntrinsicReward, before: list[int], action: int, steps: int, seed: int) -> bool:
    """Whether the detector flags a step of ``action`` held for ``steps`` control steps after
    the actions ``before`` from reset ``seed`` (their own flags not counted)."""
    env.reset(seed=seed)
    for taken in before:
        env.step(taken)
    for _ in range(steps):
        _, reward, terminated, truncated, _ = env.step(action)
        if reward < 0:
            return True
        if terminated or truncated:
            return False
    return False


def grade_decision(network, config, camera_env, pain_env, seeds, step: int, actions: list[int]) -> dict:
    """The figures of one decision step (see the module docstring)."""
    predicted, hurt = [], []
    for seed in seeds:
        hurt_now, before = decision_point(network, config, camera_env, seed, step)
        predicted.append(hurt_now[actions])
        hurt.append([hold_hurts(pain_env, before, a, config.horizon, seed) for a in actions])
    predicted, hurt = np.array(predicted), np.array(hurt)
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
    return {
        "actions": rows,
        "preferred hurt": float(hurt[np.arange(len(hurt)), preferred].mean()),
        "best single action hurt": float(hurt.mean(0).min()),
        "clairvoyant hurt": float(hurt.all(1).mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", type=Path, required=True, help="a held-action Q checkpoint.pt or policy.pt")
    parser.add_argument("--detector", type=Path, default=Path("runs/default/detect/detector.pt"))
    parser.add_argument("--decision-steps", type=int, nargs="+", default=[0, 4, 8], help="control steps")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--first-seed", type=int, default=VALIDATION_SEED)
    parser.add_argument("--switch-margin", type=float, help="the greedy policy's margin (default: as saved)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    detector = PerturbationDetector.load(args.detector)
    body = detector.env_config()
    task = TaskConfig(task="thesis")
    size = task.image_size
    network, config = load_heldq_network(args.policy, (6, size, size), len(body.observed_state_labels), 5)
    if args.switch_margin is not None:
        config = replace(config, switch_margin=args.switch_margin)
    actions = list(config.policy_actions or range(5))
    pain_env = IntrinsicReward(task.make_env(body, camera=False), detector)
    camera_env = make_policy_env(task, body, camera=True)
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    report = {"policy": str(args.policy), "detector": str(args.detector), "first_seed": args.first_seed,
              "episodes": args.episodes, "horizon": config.horizon, "switch_margin": config.switch_margin,
              "decision_steps": {}}  # fmt: skip
    for step in args.decision_steps:
        figures = grade_decision(network, config, camera_env, pain_env, seeds, step, actions)
        report["decision_steps"][str(step)] = figures
        lines = [(a, f"{r['hurt']:.3f}", "-" if r["auroc"] is None else f"{r['auroc']:.3f}",
                  f"{r['mean predicted']:.3f}", f"{100 * r['preferred']:.0f} %")
                 for a, r in figures["actions"].items()]  # fmt: skip
        print(f"decision at control step {step}:")
        columns = ("action", "hold hurts", "AUROC of P(hurt)", "mean P(hurt)", "preferred")
        print("\n".join(markdown_table(columns, lines)))
        print(
            f"the preferred hold hurts in {figures['preferred hurt']:.3f} of the episodes; "
            f"the best single action's in {figures['best single action hurt']:.3f}; "
            f"a clairvoyant choice's in {figures['clairvoyant hurt']:.3f}"
        )
    camera_env.close()
    if args.json:
        write_json_atomic(args.json, report)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
