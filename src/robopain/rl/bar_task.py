"""The Rotating Bar task the arm learners face, and their vector envs.

The arm must reach its target (``RotatingBarEnv``'s task reward: distance and a
success bonus) while the bar sweeps through it. Two learners: PPO on the task
reward alone, and PPO on the task reward plus the pain signal of a detector that
was calibrated on the arm's safe motion (:class:`robopain.rl.rewards.VecIntrinsicReward`
with ``task_weight=1``). Neither reward reads the bar's contacts.

What the policies see (``observation``):

* ``"state"``: the arm's proprioception, its target, and the ``bar`` sensor (cos and
  sin of the bar's angle, its angular velocity), a cheap stand-in for vision that
  lets an MLP policy learn in minutes on a CPU;
* ``"image"``: the 64x64 workspace camera, proprioception and target (SB3's
  NatureCNN over the image): what the thesis asks for; slower to train (every step
  renders), and not yet measured against the state observation.

The body (link lengths, joint noise, control period, bar speed) is the one the
detector was calibrated on (``detector.env_config()``, a
:class:`robopain.bodies.ArmBody`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from robopain.bodies import ArmBody


@dataclass(frozen=True)
class BarTaskConfig:
    """Which Rotating Bar task, and what the policies observe."""

    task: Literal["fixed", "sequence", "moving"] = "fixed"
    """Task level of ``RotatingBarEnv``."""
    observation: Literal["state", "image"] = "state"
    """``state`` (proprioception, target, bar sensor) or ``image`` (camera, proprioception, target)."""
    image_size: int = 64
    """Camera resolution with ``observation="image"`` (pixels, square)."""
    hold_time: float = 1.0
    """How long the end effector must stay at the target (s). The env's default (0.2 s)
    leaves a policy blind to the bar struck in ~0.5 of its episodes, too few to
    compare; holding 1 s at a point the bar sweeps every ~2 s makes timing matter
    (the blind inverse-kinematics reach: ~0.9 strikes per episode)."""

    def __post_init__(self) -> None:
        if self.task not in ("fixed", "sequence", "moving"):
            raise ValueError(f"task must be fixed, sequence or moving, got {self.task!r}")
        if self.observation not in ("state", "image"):
            raise ValueError(f"observation must be 'state' or 'image', got {self.observation!r}")
        if self.image_size < 8:
            raise ValueError(f"image_size must be >= 8 pixels, got {self.image_size}")
        if not self.hold_time > 0:
            raise ValueError(f"hold_time must be > 0 s, got {self.hold_time}")

    @property
    def camera(self) -> bool:
        return self.observation == "image"

    def make_env(self, body: ArmBody, camera: bool | None = None) -> gym.Env:
        """One env of this task with ``body``'s physics and the bar turning."""
        camera = self.camera if camera is None else camera
        return body.make_env(
            bar=True,
            camera=camera,
            task=self.task,
            observe_bar=not self.camera,
            image_size=self.image_size,
            hold_time=self.hold_time,
        )


def make_bar_vec_env(task: BarTaskConfig, body: ArmBody, num_envs: int, seed: int) -> VecEnv:
    """``num_envs`` envs of ``task`` as one SB3 ``DummyVecEnv``, seeded ``seed, seed + 1, ...``."""
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    venv = DummyVecEnv([functools.partial(task.make_env, body)] * num_envs)
    venv.seed(seed)
    return venv
