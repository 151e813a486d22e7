"""MuJoCo Warp worlds (state-only Dodge Ball) against one plain env, and where their time goes.

    python benchmarks/warp_worlds.py [--device cpu] [--worlds 1 16 64 256] [--seconds 3]
                                     [--env-id robopain/DodgeBall8-v0] [--json FILE]

Side by side in one run: control steps per second, summed over the worlds, of
:class:`robopain.sim.warp_vector.WarpDodgeBallVectorEnv` at each world count on ``--device``,
and of one plain state-only env of the same scene in this process (the baseline every ratio
is taken against). Each world count also splits a control step's time into the device's
``mujoco_warp.step`` calls (per physics sub-step) and the rest, the host's per-world
bookkeeping and the copies between host and device (per world and control step): the host
part bounds the worlds' speed however fast the device is, at ``1 / host seconds per world
step`` control steps per second. Held random actions, episodes autoreset.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import robopain.sim  # noqa: F401  (registers the environments)
from robopain.atomic import write_json_atomic
from robopain.provenance import machine
from robopain.sim.bench import time_plain_env
from robopain.sim.warp_vector import WarpDodgeBallVectorEnv


class _TimedSteps:
    """MuJoCo Warp with its ``step`` timed (synchronised, so that device time is counted)."""

    def __init__(self, mjw: Any, warp: Any) -> None:
        self._mjw, self._warp = mjw, warp
        self.seconds, self.calls = 0.0, 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._mjw, name)

    def step(self, model: Any, data: Any) -> None:
        start = time.perf_counter()
        self._mjw.step(model, data)
        self._warp.synchronize()
        self.seconds += time.perf_counter() - start
        self.calls += 1


def held_actions(worlds: int, seed: int = 0) -> np.ndarray:
    """``(1000, worlds)`` random actions, each held for 8 control steps."""
    return np.repeat(np.random.default_rng(seed).integers(0, 5, size=(125, worlds)), 8, axis=0)


def time_plain(env_id: str, seconds: float) -> float:
    env = gym.make(env_id, camera_observation=False)
    env.reset(seed=0)
    return time_plain_env(env, held_actions(1)[:, 0].tolist(), seconds)


def time_warp(env_id: str, worlds: int, device: str, seconds: float) -> dict[str, float]:
    envs = WarpDodgeBallVectorEnv(worlds, env_id=env_id, device=device, info_keys=("hits",))
    envs.reset(seed=0)
    actions = held_actions(worlds)
    for action in actions[:3]:  # kernels compiled and loaded before the clock starts
        envs.step(action)
    timed = envs.mjw = _TimedSteps(envs.mjw, envs.warp)
    steps, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        envs.step(actions[steps % 1000])
        steps += 1
    envs.close()
    return {
        "steps_per_s": worlds * steps / elapsed,
        "device_ms_per_substep": 1e3 * timed.seconds / timed.calls,
        "host_us_per_world_step": 1e6 * (elapsed - timed.seconds) / (worlds * steps),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--device", default="cpu", help="a Warp device: cpu, cuda:0")
    parser.add_argument("--worlds", type=int, nargs="+", default=[1, 16, 64, 256])
    parser.add_argument("--seconds", type=float, default=3.0, help="measured seconds per figure")
    parser.add_argument("--env-id", default="robopain/DodgeBall8-v0")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    if any(n < 1 for n in args.worlds):
        parser.error("--worlds takes world counts >= 1")

    plain = time_plain(args.env_id, args.seconds)
    print(f"one plain env (state only, {args.env_id}): {plain:,.0f} steps/s", flush=True)
    rows = {}
    for worlds in args.worlds:
        row = time_warp(args.env_id, worlds, args.device, args.seconds)
        row["vs_one_plain_env"] = row["steps_per_s"] / plain
        row["host_bound_steps_per_s"] = 1e6 / row["host_us_per_world_step"]
        rows[str(worlds)] = row
        print(
            f"{worlds:5d} worlds on {args.device}: {row['steps_per_s']:,.0f} steps/s "
            f"({row['vs_one_plain_env']:.2f}x one plain env); device {row['device_ms_per_substep']:.2f} ms "
            f"per sub-step, host {row['host_us_per_world_step']:.1f} us per world step "
            f"(bound {row['host_bound_steps_per_s']:,.0f} steps/s)",
            flush=True,
        )
    if args.json:
        write_json_atomic(
            args.json,
            {
                "env_id": args.env_id,
                "device": args.device,
                "seconds": args.seconds,
                "plain_env_steps_per_s": plain,
                "worlds": rows,
                "machine": machine(),
            },
        )


if __name__ == "__main__":
    main()
