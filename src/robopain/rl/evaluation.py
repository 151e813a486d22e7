"""The thesis' evaluation protocol (figs 5.1, 5.3): hits per simulation over seeds x simulations.

Every agent plays the same episodes: simulation ``k`` of seed ``s`` resets its env
with ``config.seed + s * config.simulations + k``, and the agent is seeded with
``config.seed + s`` before seed ``s``'s simulations. Hits are the simulator's
ground truth at the episode's end (Dodge Ball: ``info["total_hits"]``; Rotating
Bar: ``info["total_strikes"]``, with the task's ``info["success"]``): this module
grades, it never trains.

Episodes run in rounds of ``num_envs``, one per env, in
:func:`robopain.sim.episodes.play_episodes`; an env whose episode has ended waits for the
round's others (its actions are ignored).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from robopain.rl.agents import Agent, frames_read_next
from robopain.sim.camera_env import CameraEnv
from robopain.sim.episodes import BatchPolicy, episode_seed, play_episodes


@dataclass(frozen=True)
class EvaluationConfig:
    """How many episodes every agent plays."""

    seeds: int = 10
    """Evaluation seeds (the thesis: 10)."""
    simulations: int = 50
    """Simulations per seed (the thesis: 50)."""
    num_envs: int = 5
    """Episodes run side by side (batched agent calls)."""
    seed: int = 40_000
    """Base seed of the episodes (away from the training seeds)."""

    def __post_init__(self) -> None:
        for name in ("seeds", "simulations", "num_envs"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    def episode_seed(self, seed: int, simulation: int) -> int:
        return episode_seed(self.seed, seed, simulation, stride=self.simulations)

    @property
    def reset_seeds(self) -> range:
        """Every episode's reset seed: ``seed`` to ``seed + seeds * simulations - 1``."""
        return range(self.seed, self.seed + self.seeds * self.simulations)


@dataclass(frozen=True)
class AgentEvaluation:
    """One agent's results: ``hits`` and ``damage`` (summed contact impulse, N s), ``(seeds, simulations)``;
    ``steps`` the episode lengths in control steps, and ``success`` whether the episode's
    task was completed (always False for Dodge Ball, which has no task), same shape."""

    name: str
    hits: np.ndarray
    damage: np.ndarray
    steps: np.ndarray
    success: np.ndarray

    def seed_means(self) -> np.ndarray:
        """Mean hits per simulation of each seed ``(seeds,)`` (the box plot's samples)."""
        return self.hits.mean(axis=1)


EnvFactory = Callable[[bool], gym.Env]
"""``make_env(camera) -> env``: one evaluation env, rendering only if ``camera``."""


def evaluate_agent(
    agent: Agent,
    make_env: EnvFactory,
    config: EvaluationConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> AgentEvaluation:
    """Play ``config.seeds x config.simulations`` episodes with ``agent``, which is
    attached to the evaluation envs first (the oracle plans in them; every other
    agent ignores them). ``progress(done, total)`` after each round."""
    config = config or EvaluationConfig()
    envs = [make_env(agent.needs_camera) for _ in range(config.num_envs)]
    try:
        agent.attach(envs)
        discrete = isinstance(envs[0].action_space, gym.spaces.Discrete)
        shape = (config.seeds, config.simulations)
        hits, damage, steps = np.zeros(shape, dtype=np.int64), np.zeros(shape), np.zeros(shape, dtype=np.int64)
        success = np.zeros(shape, dtype=bool)
        total, done = config.seeds * config.simulations, 0
        for seed in range(config.seeds):
            agent.seed(config.seed + seed)
            for first in range(0, config.simulations, config.num_envs):
                simulations = list(range(first, min(first + config.num_envs, config.simulations)))
                round_seeds = [config.episode_seed(seed, k) for k in simulations]
                results = play_episodes(envs[: len(simulations)], _batched(agent, discrete, envs), round_seeds)
                for k, result in zip(simulations, results, strict=True):
                    hits[seed, k], damage[seed, k] = result.hits, result.damage
                    steps[seed, k], success[seed, k] = result.steps, result.success
                done += len(simulations)
                if progress is not None:
                    progress(done, total)
        return AgentEvaluation(agent.name, hits, damage, steps, success)
    finally:
        for env in envs:
            env.close()


def _batched(agent: Agent, discrete: bool, envs: list[gym.Env]) -> BatchPolicy:
    """The agent as a :data:`BatchPolicy`: called for every env of the round (ended ones too),
    with each observation key stacked along a leading env axis. Camera envs render the next
    step's frames only where the agent may read them (:func:`robopain.rl.agents.frames_read_next`)."""
    cameras = [env.unwrapped for env in envs if isinstance(env.unwrapped, CameraEnv)]

    def act(observations: list[dict[str, np.ndarray]], starts: np.ndarray, running: np.ndarray) -> list:
        stacked = {key: np.stack([o[key] for o in observations]) for key in observations[0]}
        actions = np.asarray(agent.act(stacked, starts))
        wanted = frames_read_next(agent)
        for camera in cameras:
            camera.want_camera_frame(wanted)
        return [int(a) for a in actions] if discrete else list(actions)

    return act
