"""How far does PPO get on the eight-ball task without a camera? An exploration diagnostic.

Trains the ``ppo_blind`` learner of ``robopain rl`` (PPO with an MLP of two 64-unit
layers on the robot's proprioception and its last action only - no frames, so no
rendering and no CNN: about 2,200 env steps/s on the 2-core reference machine, eight times the camera
learners' rate - rewarded by a saved detector's pain) with the learners' exploration
options: action repeat, exploring starts, an entropy bonus annealed linearly to 0 over
70 % of training. It then grades the policy greedily and by sampling on the validation
episodes (the first ``--seeds`` seeds x 50 of the RL stage's validation range, reset
seeds from 60,000, where choices are made; the graded episodes are left to ``robopain rl
evaluate``), from the origin, beside the scripted weave
(:class:`robopain.rl.agents.WeaveAgent`) and prints where its actions go, by position
along the lane. ``--out DIR`` keeps the learner there (a finished one of the same
settings is loaded, not trained again: ``--out runs/rl-blind/learners/ppo_blind`` with
the ``--profile blind`` recipe's flags below inspects that profile's learner). ``--variants
DIR`` compares the exploration options of ``EXPLORATION_VARIANTS`` side by side, one result
file each (``benchmarks/results/rl_blind_ppo_exploration/``, the docs' table of them).

    python benchmarks/rl_blind_ppo.py --detector runs/default/detect/detector.pt \\
        --env-steps 3000000 --action-repeat 4 --start-spread 1.2 --ent-coef 0.05 --anneal
    python benchmarks/rl_blind_ppo.py --detector runs/default/detect/detector.pt \\
        --variants benchmarks/results/rl_blind_ppo_exploration
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import robopain.sim  # noqa: F401  (headless GL before MuJoCo)
from robopain.atomic import write_json_atomic
from robopain.detect.detector import PerturbationDetector
from robopain.rl.agents import FixedAgent, WeaveAgent
from robopain.rl.evaluation import evaluate_agent
from robopain.rl.networks import NetworkConfig
from robopain.rl.ppo import PPOConfig
from robopain.rl.sb3_runs import SB3Agent
from robopain.rl.tasks import make_policy_env
from robopain.sim.dodgeball import ACTION_NAMES
from robopain.study.rl import RLConfig, train_learner


def action_mix(model, make_env, episodes: int = 20) -> dict[str, list[float]]:
    """Share of each action, sampled, where the robot is left of -1 m, between, right of +1 m."""
    counts = {zone: np.zeros(5) for zone in ("x < -1", "|x| <= 1", "x > 1")}
    agent = SB3Agent(model, "blind", deterministic=False)
    env = make_env()
    agent.attach([env])
    for episode in range(episodes):
        observation, _ = env.reset(seed=10_000 + episode)
        start, done = True, False
        while not done:
            batch = {key: value[None] for key, value in observation.items()}
            action = int(agent.act(batch, np.array([start]))[0])
            x = observation["state"][0]
            counts["x < -1" if x < -1 else "x > 1" if x > 1 else "|x| <= 1"][action] += 1
            observation, _, terminated, truncated, _ = env.step(action)
            start, done = False, terminated or truncated
    return {zone: (c / max(c.sum(), 1)).round(3).tolist() for zone, c in counts.items()}


def blind_config(args: argparse.Namespace) -> RLConfig:
    """The ``rl`` stage's settings for the ``ppo_blind`` learner these flags describe."""
    ppo = PPOConfig(
        widths=NetworkConfig(hidden=64),
        env_steps=args.env_steps,
        action_repeat=args.action_repeat,
        ent_coef=args.ent_coef,
        ent_anneal=0.7 if args.anneal else 0.0,
        learning_rate=args.learning_rate,
        checkpoint_every=250_000,  # as --profile blind, so that --out can name that profile's learner
        seed=args.seed,
    )
    return RLConfig(learners=("ppo_blind",), ppo=ppo, training_start_spread=args.start_spread)


#: The exploration options compared side by side (``--variants DIR``), each a change to the
#: defaults of the flags below: 1,000,000 env steps, action repeat 4, entropy bonus 0.01, no
#: exploring starts, learning rate 3e-4, training seed 0.
EXPLORATION_VARIANTS: dict[str, dict] = {
    "repeat4_ent0.01_400k": {"env_steps": 400_000},
    "repeat4_ent0": {"ent_coef": 0.0},
    "repeat8_ent0": {"action_repeat": 8, "ent_coef": 0.0},
    "repeat4_ent0.05": {"ent_coef": 0.05},
    "repeat4_lr1e-4_starts1.2": {"learning_rate": 1e-4, "start_spread": 1.2},
    "repeat4_starts1.2": {"start_spread": 1.2},
    "repeat4_starts1.2_ent0.05_anneal": {"start_spread": 1.2, "ent_coef": 0.05, "anneal": True},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--detector", default="runs/default/detect/detector.pt")
    parser.add_argument("--env-steps", type=int, default=1_000_000)
    parser.add_argument("--action-repeat", type=int, default=4)
    parser.add_argument("--start-spread", type=float, default=0.0, help="exploring starts, +- metres")
    parser.add_argument("--ent-coef", type=float, default=0.01)
    parser.add_argument("--anneal", action="store_true", help="entropy bonus to 0 over 70 %% of training")
    parser.add_argument("--learning-rate", type=float, default=3e-4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seeds", type=int, default=4, help="validation seeds (x 50 simulations)")
    parser.add_argument("--out", type=Path, help="the learner's directory (default: a temporary one)")
    parser.add_argument(
        "--variants",
        type=Path,
        metavar="DIR",
        help="train and grade every one of EXPLORATION_VARIANTS in turn (the other flags are their "
        "defaults), each result into DIR/<variant>.json; variants whose file exists are skipped, "
        "so an interrupted comparison resumes",
    )
    args = parser.parse_args()
    if args.variants is None:
        print(json.dumps(train_and_grade(args), indent=1))
        return
    if args.out is not None:
        parser.error("--out keeps one learner: leave it out with --variants")
    args.variants.mkdir(parents=True, exist_ok=True)
    references = None  # the weave's and the constants' hits: the same for every variant
    for name, changes in EXPLORATION_VARIANTS.items():
        path = args.variants / f"{name}.json"
        if path.exists():
            print(f"{name}: {path} exists, skipped")
            continue
        variant = argparse.Namespace(**{**vars(args), **changes})
        references = references or blind_references(
            blind_config(variant), PerturbationDetector.load(args.detector), args.seeds
        )
        result = train_and_grade(variant, references)
        write_json_atomic(path, result)  # whole or not at all: a half-written file would be skipped
        print(f"{name}: {result['hits_per_simulation']} -> {path}")


def train_and_grade(args: argparse.Namespace, references: dict | None = None) -> dict:
    """Train the learner the flags describe (or load the finished one in ``args.out``), grade
    it; ``references`` are :func:`blind_references` of the same episodes (measured if None)."""
    detector = PerturbationDetector.load(args.detector)
    config = blind_config(args)
    references = references or blind_references(config, detector, args.seeds)
    with tempfile.TemporaryDirectory() as scratch:
        started = time.perf_counter()
        model = train_learner(config, "ppo_blind", detector, args.out or Path(scratch)).model
        seconds = time.perf_counter() - started
        result = grade(model, config, detector, args.seeds, references)
    settings = {key: str(value) if isinstance(value, Path) else value for key, value in vars(args).items()}
    return {"settings": settings, "seconds": round(seconds, 1), **result}


def _protocol_and_env(config: RLConfig, detector: PerturbationDetector, seeds: int):
    """The first ``seeds`` x 50 validation episodes, and the state-only env to play them in."""
    body = detector.env_config()

    def grading_env(camera: bool = False):
        return make_policy_env(config.task, body, camera=False)

    return replace(config.validation, seeds=seeds, simulations=50), grading_env


def blind_references(config: RLConfig, detector: PerturbationDetector, seeds: int) -> dict:
    """The weave's hits per simulation and the best constant action's (and which it is) on
    the episodes :func:`grade` plays."""
    protocol, grading_env = _protocol_and_env(config, detector, seeds)
    constants = {a: evaluate_agent(FixedAgent(str(a)), grading_env, protocol).hits.mean() for a in range(5)}
    best = min(constants, key=constants.get)
    weave = evaluate_agent(WeaveAgent(), grading_env, protocol).hits.mean()
    return {"weave": weave, "best constant": constants[best], "best_constant_action": ACTION_NAMES[best]}


def grade(model, config: RLConfig, detector: PerturbationDetector, seeds: int, references: dict) -> dict:
    """Greedy and sampled hits per simulation beside ``references`` (:func:`blind_references`),
    and the sampled action mix."""
    protocol, grading_env = _protocol_and_env(config, detector, seeds)
    hits = {
        "greedy": evaluate_agent(SB3Agent(model, "blind", True), grading_env, protocol).hits.mean(),
        "sampling": evaluate_agent(SB3Agent(model, "blind", False), grading_env, protocol).hits.mean(),
        "weave": references["weave"],
        "best constant": references["best constant"],
    }
    episodes = protocol.reset_seeds
    return {
        "episodes": f"validation, reset seeds {episodes.start}-{episodes.stop - 1}",
        "hits_per_simulation": {name: round(float(value), 3) for name, value in hits.items()},
        "best_constant_action": references["best_constant_action"],
        "action_mix_sampled": action_mix(model, grading_env),
        "actions": list(ACTION_NAMES),
    }


if __name__ == "__main__":
    main()
