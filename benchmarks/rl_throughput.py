"""End-to-end throughput of intrinsic-reward training: simulation + detector reward + policy update.

    python benchmarks/rl_throughput.py [--detector runs/default/detect/detector.pt] [--steps 8192]
                                       [--task tracking] [--threads 2] [--json FILE]

In one run, side by side, on vector envs of 8 eight-ball envs with
:mod:`robopain.rl.observations` (64x64 frames), stepped in this process (sync),
in one worker process each (async) and in blocks, one worker per core (batched,
:class:`robopain.rl.batched_vec_env.BatchedVecEnv`): env steps per second of (1) the envs alone
under random actions, (2) the envs with the detector's pain reward
(:class:`VecIntrinsicReward`), (3) PPO with the CNN policy training end to end
(SB3, the stage's default settings), and sync also with an action repeat of 4
(:mod:`robopain.rl.action_repeat`; env steps counted below the repeat); and (4)
Monte-Carlo policy gradient with the variant-1 CNN, sync. Target: (3) >= 1,000 env steps/s on 2 CPU
cores (batched).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnvWrapper

from robopain.atomic import write_json_atomic
from robopain.detect.detector import PerturbationDetector
from robopain.provenance import machine
from robopain.rl.ppo import PPOConfig, train_ppo
from robopain.rl.reinforce import ReinforceConfig, train_reinforce
from robopain.rl.rewards import VecIntrinsicReward
from robopain.rl.tasks import TaskConfig, make_policy_vec_env

ENVS = 8


def pain_venv(detector: PerturbationDetector, task: TaskConfig, vectorization: str = "sync", pain: bool = True):
    """The benchmark's vector env: ``ENVS`` policy-observation envs of ``task`` (64x64 frames), with the
    detector's pain reward unless ``pain`` is False."""
    plain = make_policy_vec_env(task, detector.env_config(), ENVS, 0, vectorization)
    return VecIntrinsicReward(plain, detector) if pain else plain


def steps_per_second(venv, steps: int) -> float:
    venv.reset()
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps // venv.num_envs):
        venv.step(rng.integers(5, size=venv.num_envs))
    return steps / (time.perf_counter() - start)


ACTION_REPEAT = 4


class CountSteps(VecEnvWrapper):
    """Counts the env (control) steps taken, whatever steps it from above."""

    def __init__(self, venv) -> None:
        super().__init__(venv)
        self.steps = 0

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        result = self.venv.step_wait()
        self.steps += self.num_envs
        return result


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
    task = TaskConfig(task=args.task)

    figures = {}
    with tempfile.TemporaryDirectory() as out:
        for mode in ("sync", "async", "batched"):
            for pain, label in ((False, "envs only"), (True, "envs + pain reward")):
                stepped = pain_venv(detector, task, mode, pain)
                figures[f"{label} ({mode})"] = steps_per_second(stepped, args.steps)
                stepped.close()
            config = PPOConfig(env_steps=args.steps, num_envs=ENVS, checkpoint_every=10 * args.steps)
            start = time.perf_counter()
            train_ppo(pain_venv(detector, task, mode), config, Path(out) / f"ppo_{mode}")
            figures[f"PPO CNN training, end to end ({mode})"] = args.steps / (time.perf_counter() - start)
            if mode == "sync":  # decisions held for 4 control steps (the pain reward still scores every step)
                config = replace(config, action_repeat=ACTION_REPEAT)
                counted = CountSteps(pain_venv(detector, task, mode))
                start = time.perf_counter()
                train_ppo(counted, config, Path(out) / "ppo_repeat")
                label = f"PPO CNN training, action repeat {ACTION_REPEAT}, end to end (sync)"
                figures[label] = counted.steps / (time.perf_counter() - start)
        config = ReinforceConfig(network="cnn", env_steps=args.steps, num_envs=ENVS)
        start = time.perf_counter()
        train_reinforce(pain_venv(detector, task), config, Path(out) / "reinforce")
        figures["policy gradient CNN training, end to end (sync)"] = args.steps / (time.perf_counter() - start)
    for name, value in figures.items():
        print(f"{name:52s} {value:8,.0f} env steps/s")
    print("target: PPO CNN end to end >= 1,000 env steps/s on 2 cores (batched)")
    report = {
        "env_steps_per_s": figures,
        "steps": args.steps,
        "task": args.task,
        "threads": args.threads,
        "detector": str(args.detector),
        "machine": machine(),
    }
    write_json_atomic(args.json, report)
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
