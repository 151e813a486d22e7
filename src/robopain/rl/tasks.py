"""The eight-ball tasks the learners face, and the vector envs they train on.

Two launch schedules (both also registered as Gymnasium ids, see :mod:`robopain.sim`):

* ``"thesis"``: the thesis' eight-ball scenario as this benchmark reproduces it -
  eight balls fired together at t = 0, aimed at the robot's start
  (``robopain/DodgeBall8-v0``). Driving away at full speed from the first step
  dodges nearly all of them, so the best constant action is a strong baseline.
* ``"tracking"``: the refined task - the eight balls launch 0.6 s apart and each is
  aimed, as it launches, at where the robot is then
  (``robopain/DodgeBall8Tracking-v0``). A robot that keeps driving one way reaches
  an end wall and is hit there; standing still is hit most; the oracle
  (:mod:`robopain.rl.oracle`) still avoids every ball, so it is hard but solvable.

The robot's body (wheel noise, friction, control period, wheel encoders) is the
one the perturbation detector was calibrated on (``detector.env_config()``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal

import gymnasium as gym
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from robopain.bodies import DodgeBallBody
from robopain.rl.batched_vec_env import BatchedVecEnv
from robopain.rl.observations import PolicyObservation
from robopain.sim.launch import TRACKING_LAUNCH, BallLaunch

TASK_LAUNCHES: dict[str, BallLaunch] = {
    "thesis": BallLaunch(),
    "tracking": TRACKING_LAUNCH,
}

TaskName = Literal["thesis", "tracking"]


@dataclass(frozen=True)
class TaskConfig:
    """Which eight-ball task, and the camera the policies see it with."""

    task: TaskName = "tracking"
    """``"thesis"`` or ``"tracking"`` (see the module docstring)."""
    num_balls: int = 8
    """Balls per episode."""
    image_size: int = 64
    """Camera resolution (pixels, square)."""

    def __post_init__(self) -> None:
        if self.task not in TASK_LAUNCHES:
            raise ValueError(f"unknown task {self.task!r}; choose one of {', '.join(TASK_LAUNCHES)}")
        if self.num_balls < 1:
            raise ValueError(f"num_balls must be >= 1, got {self.num_balls}")
        if self.image_size < 8:
            raise ValueError(f"image_size must be >= 8 pixels, got {self.image_size}")

    def make_env(self, body: DodgeBallBody, camera: bool = True, **kwargs) -> gym.Env:
        """One env of this task with ``body``'s physics (state only unless ``camera``)."""
        return body.make_env(
            self.num_balls, camera, launch=TASK_LAUNCHES[self.task], image_size=self.image_size, **kwargs
        )

    def describe(self) -> dict:
        return {**asdict(self), "launch": asdict(TASK_LAUNCHES[self.task])}


def make_policy_env(task: TaskConfig, body: DodgeBallBody, camera: bool = True, **env_kwargs) -> gym.Env:
    """One env of ``task`` with :class:`robopain.rl.observations.PolicyObservation`
    observations (frames only, and rendering only, if ``camera``)."""
    return PolicyObservation(task.make_env(body, camera, **env_kwargs), frames=camera)


class _PolicyEnvFactory:
    """Builds one policy-observation env (picklable, for worker processes)."""

    def __init__(self, task: TaskConfig, body: DodgeBallBody, camera: bool, env_kwargs: dict) -> None:
        self.task, self.body, self.camera, self.env_kwargs = task, body, camera, env_kwargs

    def __call__(self) -> gym.Env:
        return make_policy_env(self.task, self.body, self.camera, **self.env_kwargs)


Vectorization = Literal["sync", "async", "batched"]
VECTORIZATIONS: tuple[Vectorization, ...] = ("sync", "async", "batched")


def make_policy_vec_env(
    task: TaskConfig,
    body: DodgeBallBody,
    num_envs: int,
    seed: int,
    vectorization: Vectorization = "sync",
    camera: bool = True,
    **env_kwargs,
) -> VecEnv:
    """``num_envs`` envs of ``task`` with :class:`robopain.rl.observations.PolicyObservation`
    observations (without frames, and without rendering, unless ``camera``) as one SB3
    vector env, seeded ``seed, seed + 1, ...`` at its first reset:
    ``"sync"`` steps them in this process (``DummyVecEnv``), ``"async"`` in one worker
    process each (``SubprocVecEnv``, started by forkserver: safe after this process made
    a GL context), ``"batched"`` in blocks, one worker process per CPU core
    (:class:`robopain.rl.batched_vec_env.BatchedVecEnv`, the same episodes as ``"sync"``)."""
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    factories = [_PolicyEnvFactory(task, body, camera, env_kwargs) for _ in range(num_envs)]
    if vectorization == "sync":
        venv = DummyVecEnv(factories)
    elif vectorization == "async":
        venv = SubprocVecEnv(factories, start_method="forkserver")
    elif vectorization == "batched":
        venv = BatchedVecEnv(factories)
    else:
        raise ValueError(f"vectorization must be one of {', '.join(VECTORIZATIONS)}, got {vectorization!r}")
    venv.seed(seed)
    return venv
