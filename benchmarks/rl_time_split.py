"""Where PPO's end-to-end training time goes on Dodge Ball: envs, rendering, physics, pain, updates.

    python benchmarks/rl_time_split.py [--detector runs/default/detect/detector.pt] [--steps 8192]
                                       [--threads 2] [--task tracking]

The envs of ``rl_throughput.py``'s sync rows (its ``pain_venv``: 8 eight-ball envs, 64x64
frames, stepped in this process). (1) cProfile of the envs with the detector's pain
reward under its random-action loop (``steps_per_second``): milliseconds per env step in
MuJoCo's renderer (``mjr_render`` + ``mjr_readPixels``), in ``mj_step``, and in the
detector's batched scoring. (2) PPO with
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

import torch
from stable_baselines3 import PPO

from rl_throughput import pain_venv, steps_per_second  # this folder (the script's own) is on sys.path
from robopain.detect.detector import PerturbationDetector
from robopain.rl.ppo import PPOConfig, train_ppo
from robopain.rl.tasks import TaskConfig

PROFILED = {  # label: function names in cProfile's table (cumulative time)
    "rendering (mjr_render + mjr_readPixels)": ("mjr_render", "mjr_readPixels"),
    "physics (mj_step)": ("mj_step",),
    "pain reward (detector.raw_scores)": ("raw_scores",),
}


def _profile_envs(venv, steps: int) -> dict[str, float]:
    profile = cProfile.Profile()
    per_step = {"envs + pain reward, all": 1e3 / profile.runcall(steps_per_second, venv, steps)}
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

    task = TaskConfig(task=args.task)
    figures = _profile_envs(pain_venv(detector, task), min(args.steps, 4096))  # cProfile's overhead inflates the total
    with tempfile.TemporaryDirectory() as out:
        figures.update(_split_ppo(pain_venv(detector, task), args.steps, Path(out)))
    for label, value in figures.items():
        print(f"{label:42s} {value:6.3f} ms per env step")


if __name__ == "__main__":
    main()
