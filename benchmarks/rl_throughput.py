"""End-to-end throughput of intrinsic-reward training: simulation + detector reward + policy update.

    python benchmarks/rl_throughput.py [--detector runs/default/detect/detector.pt] [--steps 8192]
                                       [--task tracking] [--threads 2] [--json FILE]

In one run, side by side, on the same vector env of 8 eight-ball envs with
:mod:`robopain.rl.observations` (64x64 frames): env steps per second of (1) the
envs alone under random actions, (2) the envs with the detector's pain reward
(:class:`VecIntrinsicReward`), (3) PPO with the CNN policy training end to end
(SB3, the stage's default settings), (4) Monte-Carlo policy gradient with the
variant-1 CNN. Target (issue 6): (3) >= 500 env steps/s on 2 CPU cores.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from robopain.atomic import write_json_atomic
from robopain.perception.detector import PerturbationDetector
from robopain.rl.ppo import PPOConfig, train_ppo
from robopain.rl.reinforce import ReinforceConfig, train_reinforce
from robopain.rl.rewards import VecIntrinsicReward
from robopain.rl.tasks import TaskConfig, make_policy_vec_env


def _stepping(venv, steps: int) -> float:
    venv.reset()
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps // venv.num_envs):
        venv.step(rng.integers(5, size=venv.num_envs))
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--detector", type=Path, default=Path("runs/default/detect/detector.pt"))
    parser.add_argument("--steps", type=int, default=8192, help="env steps per figure")
    parser.add_argument("--task", default="tracking")
    parser.add_argument("--threads", type=int, default=2, help="torch threads")
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/rl_throughput.json"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    detector = PerturbationDetector.load(args.detector)
    task, body, envs = TaskConfig(task=args.task), detector.env_config(), 8

    def venv(pain: bool):
        plain = make_policy_vec_env(task, body, envs, 0)
        return VecIntrinsicReward(plain, detector) if pain else plain

    figures = {"envs only": _stepping(venv(False), args.steps), "envs + pain reward": _stepping(venv(True), args.steps)}
    with tempfile.TemporaryDirectory() as out:
        config = PPOConfig(env_steps=args.steps, num_envs=envs, checkpoint_every=10 * args.steps)
        start = time.perf_counter()
        train_ppo(venv(True), config, Path(out) / "ppo")
        figures["PPO CNN training, end to end"] = args.steps / (time.perf_counter() - start)
        config = ReinforceConfig(network="cnn", env_steps=args.steps, num_envs=envs)
        start = time.perf_counter()
        train_reinforce(venv(True), config, Path(out) / "reinforce")
        figures["policy gradient CNN training, end to end"] = args.steps / (time.perf_counter() - start)
    for name, value in figures.items():
        print(f"{name:44s} {value:8,.0f} env steps/s")
    print("target: PPO CNN end to end >= 500 env steps/s on 2 cores")
    report = {
        "env_steps_per_s": figures,
        "steps": args.steps,
        "task": args.task,
        "threads": args.threads,
        "detector": str(args.detector),
        "machine": {"processor": platform.processor() or platform.machine(), "python": platform.python_version()},
    }
    write_json_atomic(args.json, report)
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
