"""Grade a held-action Q policy at several switch margins and decision periods on the validation episodes.

    python benchmarks/heldq_margins.py --policy runs/.../learners/heldq_cnn/checkpoint.pt \\
        --task thesis --margins 0 0.05 0.1 0.2 --decide-every 4 16 [--actions 0 4] [--seeds 4] [--json out.json]

The margin (``heldq.switch_margin``) is how much lower another action's P(hurt) must be
before the greedy policy gives up its last action; the decision period
(``heldq.action_repeat``) is how many control steps each decision is held. Choosing them
is a choice, so it is made here, on the RL stage's validation episodes (reset seeds from
60,000), never on the graded ones. Prints hits per simulation (mean over seeds, and each
seed's) for every pair, and with ``--blindfold`` the same policy with its camera frames zeroed.
``--actions`` restricts the greedy policy's choice to those actions (``heldq.policy_actions``).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from robopain.bodies import DodgeBallBody
from robopain.rl.agents import BlindfoldedAgent
from robopain.rl.evaluation import evaluate_agent
from robopain.rl.held_q import HeldQAgent, load_heldq_network
from robopain.rl.tasks import TaskConfig, make_policy_env
from robopain.study.rl import RLConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", type=Path, required=True, help="a held-action Q checkpoint.pt or policy.pt")
    parser.add_argument("--task", default="thesis", choices=("thesis", "tracking"))
    parser.add_argument("--margins", type=float, nargs="+", default=[0.0, 0.05, 0.1, 0.2])
    parser.add_argument("--decide-every", type=int, nargs="+", default=[], help="control steps (default: trained)")
    parser.add_argument("--actions", type=int, nargs="+", help="the actions the greedy policy chooses among (all)")
    parser.add_argument("--seeds", type=int, default=4, help="validation seeds of 50 simulations")
    parser.add_argument("--blindfold", action="store_true", help="also grade each with its camera frames zeroed")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    config = RLConfig(task=TaskConfig(task=args.task))
    protocol = replace(config.validation, seeds=args.seeds)
    record = args.policy.with_name("learner.json")  # the body it was trained on, beside it
    body = DodgeBallBody(**json.loads(record.read_text())["body"]) if record.is_file() else DodgeBallBody()
    size = config.task.image_size
    network, learner = load_heldq_network(args.policy, (6, size, size), len(body.observed_state_labels), 5)
    rows = []
    for repeat in args.decide_every or [learner.action_repeat]:
        for margin in args.margins:
            settings = replace(learner, switch_margin=margin, action_repeat=repeat)
            if args.actions:
                settings = replace(settings, policy_actions=tuple(args.actions))
            seeing = HeldQAgent(network, f"margin {margin}, every {repeat}", settings)
            for agent in (seeing, BlindfoldedAgent(seeing)) if args.blindfold else (seeing,):
                result = evaluate_agent(agent, lambda camera: make_policy_env(config.task, body, camera), protocol)
                rows.append({"switch_margin": margin, "decide_every": repeat,
                             "policy_actions": list(settings.policy_actions),
                             "blindfolded": isinstance(agent, BlindfoldedAgent),
                             "hits per simulation": float(result.hits.mean()),
                             "per seed": [float(v) for v in result.seed_means()]})  # fmt: skip
                print(rows[-1], flush=True)
    if args.json:
        payload = {"policy": str(args.policy), "task": args.task, "validation": vars(protocol), "rows": rows}
        args.json.write_text(json.dumps(payload, indent=2) + "\n")


if __name__ == "__main__":
    main()
