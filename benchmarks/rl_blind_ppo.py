"""How far does PPO get on the eight-ball task without a camera? An exploration diagnostic.

PPO (Stable-Baselines3, its default MLP policy) on the robot's proprioception and its
last action only - no frames, so no rendering and no CNN: about 2,400 env steps/s on
the 2-core VM, eight times the camera learners' rate - rewarded by a saved detector's
pain (:class:`robopain.rl.rewards.VecIntrinsicReward`, the learners' reward), with
the learners' exploration options: action repeat, exploring starts, an entropy bonus
annealed linearly to 0. It then grades the policy greedily and by sampling on the
evaluation protocol's episodes (the first ``--seeds`` seeds x 50 of ``robopain rl
evaluate``, which starts from the origin) and prints where its actions go, by
position along the lane. A blind policy can do well here (the scripted weave,
:class:`robopain.rl.agents.WeaveAgent`), so this separates what the learning
finds from what the pixels add.

    python benchmarks/rl_blind_ppo.py --detector runs/default/detect/detector.pt \\
        --env-steps 1000000 --action-repeat 4 --start-spread 1.2 --ent-coef 0.05 --anneal
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

import robopain  # noqa: F401  (headless GL before MuJoCo)
from robopain.perception.detector import PerturbationDetector
from robopain.rl.action_repeat import VecActionRepeat
from robopain.rl.agents import WeaveAgent
from robopain.rl.evaluation import EvaluationConfig, evaluate_agent
from robopain.rl.observations import PolicyObservation
from robopain.rl.ppo import AnnealEntropy, SB3Agent
from robopain.rl.rewards import VecIntrinsicReward
from robopain.rl.tasks import TaskConfig
from robopain.sim.dodgeball import ACTION_NAMES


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
    parser.add_argument("--seeds", type=int, default=4, help="evaluation seeds (x 50 simulations)")
    parser.add_argument("--save", help="where to save the trained model (.zip)")
    args = parser.parse_args()

    detector = PerturbationDetector.load(args.detector)
    task, body = TaskConfig(), detector.env_config()

    def training_env():
        return PolicyObservation(task.make_env(body, False, start_x_spread=args.start_spread), frames=False)

    venv = DummyVecEnv([training_env] * 8)
    venv.seed(args.seed)
    venv = VecIntrinsicReward(venv, detector)
    if args.action_repeat > 1:
        venv = VecActionRepeat(venv, args.action_repeat)
    venv = VecNormalize(VecMonitor(venv), norm_obs=False, norm_reward=True)
    model = PPO("MultiInputPolicy", venv, n_steps=128, batch_size=256, n_epochs=4, ent_coef=args.ent_coef,
                learning_rate=args.learning_rate, seed=args.seed, device="cpu")  # fmt: skip
    model.action_repeat = args.action_repeat
    decisions = -(-args.env_steps // args.action_repeat)
    started = time.perf_counter()
    model.learn(decisions, callback=AnnealEntropy(args.ent_coef, 0.7 * decisions) if args.anneal else None)
    seconds = time.perf_counter() - started
    if args.save:
        model.save(args.save)

    def grading_env(camera: bool = False):
        return PolicyObservation(task.make_env(body, False), frames=False)

    protocol = EvaluationConfig(seeds=args.seeds, simulations=50)
    hits = {
        "greedy": evaluate_agent(SB3Agent(model, "blind", True), grading_env, protocol).hits.mean(),
        "sampling": evaluate_agent(SB3Agent(model, "blind", False), grading_env, protocol).hits.mean(),
        "weave": evaluate_agent(WeaveAgent(), grading_env, protocol).hits.mean(),
    }
    result = {
        "settings": vars(args),
        "training_seconds": round(seconds, 1),
        "env_steps_per_s": round(args.env_steps / seconds),
        "hits_per_simulation": {name: round(float(value), 3) for name, value in hits.items()},
        "action_mix_sampled": action_mix(model, grading_env),
        "actions": list(ACTION_NAMES),
    }
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
