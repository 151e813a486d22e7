"""How a learned policy drives on a task's validation episodes: which actions it takes, how often
it is slow, and where and how fast it is when hit.

    python benchmarks/policy_motion.py --policy benchmarks/results/rl_policies/tracking/heldq_cnn/seed2/policy.pt \\
        [--task tracking] [--episodes 50] [--actions 0 4] [--switch-margin 0.45] [--json FILE]

Plays the first ``--episodes`` validation episodes (reset seeds from 60,000) with the kept
policy as it acts (a held-action Q ``policy.pt`` or ``checkpoint.pt``: its switch margin unless
``--switch-margin``, ``--actions``: choosing among those actions only; any other saved policy,
e.g. a DQN or PPO ``model.zip``, as ``robopain rl evaluate --policy`` loads it) and
reports, over all control steps: the share of each action, the share of steps at a lateral
speed below 0.2 m/s and beyond 1.2 m from the lane's centre, and the hits per simulation,
with how many came while the robot was slow. Ground truth (positions, speeds, hits) is read
for this analysis only.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from robopain.atomic import write_json_atomic
from robopain.bodies import DodgeBallBody
from robopain.rl.held_q import HeldQAgent, is_heldq_checkpoint, load_heldq_network
from robopain.rl.tasks import TaskConfig, make_policy_env
from robopain.study.rl import RLConfig, load_agent
from robopain.tables import markdown_table

SLOW = 0.2  # m/s
NEAR_WALL = 1.2  # m from the lane's centre, where the weave turns


def drive(agent, env, seeds: list[int]) -> dict[str, np.ndarray]:
    """Per control step of the episodes of ``seeds``: action, robot x (m), lateral speed (m/s), hits."""
    log = {"action": [], "x": [], "speed": [], "hits": []}
    core = env.unwrapped
    agent.attach([env])
    for seed in seeds:
        observation, _ = env.reset(seed=seed)
        starts, done = np.array([True]), False
        while not done:
            batch = {key: value[None] for key, value in observation.items()}
            action = int(np.asarray(agent.act(batch, starts))[0])
            starts = np.array([False])
            observation, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            for key, value in (("action", action), ("x", core._robot_qpos[0]), ("speed", core._robot_qvel[0]),
                               ("hits", info["hits"])):  # fmt: skip
                log[key].append(float(value))
    return {key: np.asarray(values) for key, values in log.items()}


def summary(log: dict[str, np.ndarray], episodes: int, num_actions: int) -> dict[str, object]:
    slow = np.abs(log["speed"]) < SLOW
    hits = log["hits"]
    return {
        "action_share": (np.bincount(log["action"].astype(int), minlength=num_actions) / len(hits)).tolist(),
        "slow_share": float(slow.mean()),
        "near_wall_share": float((np.abs(log["x"]) > NEAR_WALL).mean()),
        "hits_per_simulation": float(hits.sum() / episodes),
        "hits_while_slow": int(hits[slow].sum()),
        "hits": int(hits.sum()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", type=Path, required=True, help="a saved policy (as rl evaluate --policy takes)")
    parser.add_argument("--task", default="tracking", choices=("thesis", "tracking"))
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--actions", type=int, nargs="+", help="choose among these actions only")
    parser.add_argument("--switch-margin", type=float, help="act with this margin (default: the policy's own)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = RLConfig(task=TaskConfig(task=args.task))
    record = args.policy.with_name("learner.json")
    body = DodgeBallBody(**json.loads(record.read_text())["body"]) if record.is_file() else DodgeBallBody()
    size = config.task.image_size
    env = make_policy_env(config.task, body, True)
    seeds = [config.validation.episode_seed(0, k) for k in range(args.episodes)]
    heldq = args.policy.suffix != ".zip" and is_heldq_checkpoint(args.policy)
    if not heldq and (args.actions or args.switch_margin is not None):
        parser.error("--actions and --switch-margin apply to a held-action Q policy only")
    if heldq:
        network, acting = load_heldq_network(args.policy, (6, size, size), len(body.observed_state_labels), 5)
        if args.actions:
            acting = replace(acting, policy_actions=tuple(args.actions))
        if args.switch_margin is not None:
            acting = replace(acting, switch_margin=args.switch_margin)
        agent = HeldQAgent(network, "policy", acting)
        acts_as = {"switch_margin": acting.switch_margin, "policy_actions": list(acting.policy_actions)}
    else:
        agent, acts_as = load_agent("policy", args.policy, config, body), {"switch_margin": None}
    try:
        figures = summary(drive(agent, env, seeds), args.episodes, 5)
    finally:
        env.close()
    figures = {"policy": str(args.policy), **acts_as, "episodes": args.episodes, **figures}
    shares = ", ".join(f"{share:.0%}" for share in figures["action_share"])
    margin = "-" if figures["switch_margin"] is None else f"{figures['switch_margin']:g}"
    print("\n".join(markdown_table(
        ("policy", "margin", "actions 0-4", "slow", "beyond 1.2 m", "hits/sim", "hits while slow"),
        [(args.policy.parent.name, margin, shares, f"{figures['slow_share']:.0%}",
          f"{figures['near_wall_share']:.0%}", f"{figures['hits_per_simulation']:.2f}",
          f"{figures['hits_while_slow']} of {figures['hits']}")],
    )))  # fmt: skip
    if args.json:
        write_json_atomic(args.json, figures)


if __name__ == "__main__":
    main()
