"""Grade an SB3 learner's checkpoints (PPO or DQN) on the validation episodes: its training curve.

    python benchmarks/sb3_checkpoint_curve.py --run runs/dqn-thesis-seed0/learners/dqn_cnn \\
        --task thesis --env-steps 250000 500000 750000 [--seeds 4] [--json out.json]

For each of ``--env-steps``, the run's checkpoint nearest it (``checkpoints/model_<decisions>_steps.zip``,
whose count is SB3's decisions: env steps / the action repeat), and its ``model.zip``, are
graded greedily on the RL stage's validation episodes (reset seeds from 60,000), as
``robopain rl evaluate --episodes validation`` grades a saved policy (its weights only, with the
settings file the run wrote). Hits per simulation, mean and per validation seed.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

from robopain.atomic import write_json_atomic
from robopain.bodies import DodgeBallBody
from robopain.rl.evaluation import evaluate_agent
from robopain.rl.sb3_runs import checkpoint_decisions
from robopain.rl.tasks import TaskConfig, make_policy_env
from robopain.study.rl import RLConfig, load_agent, sb3_settings_file


def checkpoint_near(run: Path, env_steps: int, action_repeat: int) -> Path:
    """The checkpoint of ``run`` whose env steps are nearest ``env_steps``."""
    checkpoints = list((run / "checkpoints").glob("model_*_steps.zip"))
    if not checkpoints:
        raise SystemExit(f"{run}/checkpoints holds no model_<steps>_steps.zip")
    return min(checkpoints, key=lambda path: abs(checkpoint_decisions(path) * action_repeat - env_steps))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", type=Path, required=True, help="a learner's folder (learners/<name>)")
    parser.add_argument("--task", default="thesis", choices=("thesis", "tracking"))
    parser.add_argument("--env-steps", type=int, nargs="+", default=[], help="checkpoints nearest these env steps")
    parser.add_argument("--seeds", type=int, default=4, help="validation seeds of 50 simulations")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    try:
        settings = sb3_settings_file(args.run)
    except FileNotFoundError as error:
        raise SystemExit(str(error)) from error
    trained = json.loads(settings.read_text())
    config = RLConfig(task=TaskConfig(task=args.task))
    protocol = replace(config.validation, seeds=args.seeds)
    record = args.run / "learner.json"  # the body it was trained on
    body = DodgeBallBody(**json.loads(record.read_text())["body"]) if record.is_file() else DodgeBallBody()
    chosen = [checkpoint_near(args.run, steps, trained["action_repeat"]) for steps in args.env_steps]
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        shutil.copyfile(settings, Path(scratch) / settings.name)
        for path in [*chosen, args.run / "model.zip"]:
            graded = Path(scratch) / "model.zip"  # beside the settings, as rl evaluate reads a saved policy
            shutil.copyfile(path, graded)
            agent = load_agent("policy", graded, config, body)
            result = evaluate_agent(agent, lambda camera: make_policy_env(config.task, body, camera), protocol)
            env_steps = agent.model.num_timesteps * trained["action_repeat"]
            hits = float(result.hits.mean())
            rows.append({"checkpoint": path.name, "env_steps": env_steps, "hits per simulation": hits,
                         "per seed": [float(v) for v in result.seed_means()]})  # fmt: skip
            print(rows[-1], flush=True)
    if args.json:
        write_json_atomic(
            args.json, {"run": str(args.run), "task": args.task, "validation": vars(protocol), "rows": rows}
        )


if __name__ == "__main__":
    main()
