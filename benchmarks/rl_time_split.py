"""Where PPO's end-to-end training time goes on Dodge Ball: envs, rendering, physics, pain, updates.

    python benchmarks/rl_time_split.py [--detector runs/default/detect/detector.pt] [--steps 8192]
                                       [--threads 2] [--task tracking]

8 eight-ball envs with 64x64 frames, stepped in this process (as ``rl_throughput.py``'s
sync rows). (1) cProfile of the envs with the detector's pain reward under random
actions: milliseconds per env step in MuJoCo's renderer (``mjr_render`` +
``mjr_readPixels``), in ``mj_step``, and in the detector's batched scoring. (2) PPO with
the CNN policy, one decision per step (the stage's defaults): seconds in SB3's
``collect_rollouts`` (envs, pain, policy forward, buffer) and ``train`` (the minibatch
updates), per env step.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO

from robopain.perception.detector import PerturbationDetector
from robopain.rl.ppo import PPOConfig, train_ppo
from robopain.rl.rewards import VecIntrinsicReward
from robopain.rl.tasks import TaskConfig, make_policy_vec_env

PROFILED = {  # label: function names in cProfile's table (cumulative time)
    "rendering (mjr_render + mjr_readPixels)": ("mjr_render", "mjr_readPixels"),
    "physics (mj_step)": ("mj_step",),
    "pain reward (detector.raw_scores)": ("raw_scores",),
}


def _profile_envs(venv, steps: int) -> dict[str, float]:
    venv.reset()
    rng = np.random.default_rng(0)
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    for _ in range(steps // venv.num_envs):
        venv.step(rng.integers(5, size=venv.num_envs))
    profile.disable()
    per_step = {"envs + pain reward, all": (time.perf_counter() - start) / steps * 1e3}
    stats = pstats.Stats(profile).stats  # {(file, line, name): (calls, primitive, tottime, cumtime, callers)}
    for label, names in PROFILED.items():
        # a built-in's name reads "<built-in method mujoco._render.mjr_render>"
        seconds = sum(entry[3] for key, entry in stats.items() if any(name in key[2] for name in names))
        per_step[label] = seconds / steps * 1e3
    return per_step


def _split_ppo(venv, steps: int, out: Path) -> dict[str, float]:
    seconds = {"collect_rollouts": 0.0, "train": 0.0}
    originals = {name: getattr(PPO, name) for name in seconds}

    def timed(name):
        def wrapper(self, *args, **kwargs):
            start = time.perf_counter()
            result = originals[name](self, *args, **kwargs)
            seconds[name] += time.perf_counter() - start
            return result

        return wrapper

    for name in seconds:
        setattr(PPO, name, timed(name))
    try:
        start = time.perf_counter()
        train_ppo(venv, PPOConfig(env_steps=steps, checkpoint_every=10 * steps), out)
        total = time.perf_counter() - start
    finally:
        for name, original in originals.items():
            setattr(PPO, name, original)
    return {
        "PPO end to end": total / steps * 1e3,
        "of which collect_rollouts": seconds["collect_rollouts"] / steps * 1e3,
        "of which train (minibatch updates)": seconds["train"] / steps * 1e3,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--detector", type=Path, default=Path("runs/default/detect/detector.pt"))
    parser.add_argument("--steps", type=int, default=8192, help="env steps per part")
    parser.add_argument("--threads", type=int, default=2, help="torch threads")
    parser.add_argument("--task", default="tracking")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    detector = PerturbationDetector.load(args.detector)

    def venv():
        plain = make_policy_vec_env(TaskConfig(task=args.task), detector.env_config(), 8, 0)
        return VecIntrinsicReward(plain, detector)

    figures = _profile_envs(venv(), min(args.steps, 4096))  # cProfile's own overhead inflates the total a little
    with tempfile.TemporaryDirectory() as out:
        figures.update(_split_ppo(venv(), args.steps, Path(out)))
    for label, value in figures.items():
        print(f"{label:42s} {value:6.3f} ms per env step")


if __name__ == "__main__":
    main()
