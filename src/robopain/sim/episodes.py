"""The one episode loop, the one rule for evaluation seeds, and ground-truth hit summaries.

:func:`play_episodes` runs one episode per env, side by side, for every evaluation
in robopain: detection grading, the one-ball task and reinforcement-learning grading
(:func:`run_episode` is its one-env form). :func:`episode_seed` numbers their episodes.

Works for both benchmarks: Dodge Ball's hits are ball-robot contacts, the Rotating
Bar's are bar strikes on the arms (:func:`episode_hits` reads either ``info``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from robopain.sim.dodgeball import DodgeBallEnv
from robopain.sim.policies import Policy
from robopain.sim.rotating_bar import RotatingBarEnv


@dataclass(frozen=True)
class EpisodeResult:
    """Ground-truth outcome of one episode (for evaluation, never for training)."""

    seed: int
    steps: int
    duration: float  # s of simulated time
    hits: int  # hit events (contacts of one ball, or of the bar with one arm, < 0.1 s apart are one)
    balls_hit: int  # distinct balls that touched the robot (Rotating Bar: arms the bar struck)
    damage: float  # summed contact impulse (N s)
    terminated: bool
    truncated: bool
    physics_unstable: bool
    success: bool = False  # the episode's task was completed (Rotating Bar tasks; Dodge Ball has none)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class StepRecord:
    """One control step as seen by a recorder: what the robot saw and what happened."""

    observation: dict[str, np.ndarray]
    action: int | np.ndarray | None  # None for the observation returned by reset
    info: dict[str, Any]


def episode_hits(info: dict[str, Any]) -> tuple[int, int]:
    """``(hit events, strikers that hit)`` so far in an episode, from either env's ``info``."""
    if "total_strikes" in info:  # Rotating Bar
        return int(info["total_strikes"]), int(info["arms_struck"])
    return int(info["total_hits"]), int(info["balls_hit"])


def episode_seed(first: int, seed: int, simulation: int, stride: int) -> int:
    """The reset seed of simulation ``simulation`` of evaluation seed ``seed``:
    ``first + stride * seed + simulation`` (``stride``: at least the simulations per seed,
    so that no two episodes share a seed)."""
    if not 0 <= simulation < stride:
        raise ValueError(f"simulation {simulation} is outside 0..{stride - 1}: episodes of two seeds would overlap")
    return first + stride * seed + simulation


BatchPolicy = Callable[[list[dict[str, np.ndarray]], np.ndarray, np.ndarray], Sequence[Any]]
"""``policy(observations, starts, running) -> actions``: an action per env from each env's
latest observation (as the env returned it); ``starts`` bool ``(B,)`` marks first steps of
episodes, ``running`` bool ``(B,)`` the envs still playing (the others' actions are ignored)."""


def each_env(policy: Policy, seeds: Sequence[int]) -> BatchPolicy:
    """A :data:`BatchPolicy` playing ``policy`` in every running env, with one random
    generator per episode seeded by the episode's reset seed."""
    rngs = [np.random.default_rng(seed) for seed in seeds]

    def act(observations: list[dict[str, np.ndarray]], starts: np.ndarray, running: np.ndarray) -> list[Any]:
        return [policy(o, rng) if alive else None for o, rng, alive in zip(observations, rngs, running, strict=True)]

    return act


def play_episodes(
    envs: Sequence[DodgeBallEnv | RotatingBarEnv],
    policy: BatchPolicy,
    seeds: Sequence[int],
    on_step: Callable[[int, StepRecord], None] | None = None,
) -> list[EpisodeResult]:
    """One episode per env, side by side: env ``i`` resets with ``seeds[i]``, then every
    control step ``policy`` acts for all envs and each running env steps, until all have
    terminated or truncated (an env that ended waits for the others). ``on_step(i, record)``
    after env ``i``'s reset and each of its steps. The results, env for env."""
    if len(envs) != len(seeds) or not envs:
        raise ValueError(f"play_episodes needs one seed per env, got {len(envs)} envs and {len(seeds)} seeds")
    observations, infos = [], []
    for i, (env, seed) in enumerate(zip(envs, seeds, strict=True)):
        observation, info = env.reset(seed=seed)
        observations.append(observation)
        infos.append(info)
        if on_step is not None:
            on_step(i, StepRecord(observation, None, info))
    running = np.ones(len(envs), dtype=bool)
    starts = np.ones(len(envs), dtype=bool)
    steps = np.zeros(len(envs), dtype=np.int64)
    ends = [(False, False)] * len(envs)
    while running.any():
        actions = policy(observations, starts.copy(), running.copy())
        starts[:] = False
        for i in np.flatnonzero(running):
            observations[i], _, terminated, truncated, infos[i] = envs[i].step(actions[i])
            steps[i] += 1
            if on_step is not None:
                on_step(i, StepRecord(observations[i], actions[i], infos[i]))
            if terminated or truncated:
                running[i] = False
                ends[i] = (bool(terminated), bool(truncated))
    return [_result(seed, int(n), info, *end) for seed, n, info, end in zip(seeds, steps, infos, ends, strict=True)]


def run_episode(
    env: DodgeBallEnv | RotatingBarEnv,
    policy: Policy,
    seed: int,
    on_step: Callable[[StepRecord], None] | None = None,
) -> EpisodeResult:
    """One episode of ``policy`` from ``env.reset(seed=seed)`` (:func:`play_episodes` with one env);
    ``on_step(record)`` after the reset and each step."""
    record = None if on_step is None else lambda _i, step: on_step(step)
    return play_episodes([env], each_env(policy, [seed]), [seed], record)[0]


def _result(seed: int, steps: int, info: dict[str, Any], terminated: bool, truncated: bool) -> EpisodeResult:
    hits, struck = episode_hits(info)
    return EpisodeResult(
        seed=seed,
        steps=steps,
        duration=float(info["time"]),
        hits=hits,
        balls_hit=struck,
        damage=float(info["damage"]),
        terminated=terminated,
        truncated=truncated,
        physics_unstable=bool(info["physics_unstable"]),
        success=bool(info.get("success", False)),
    )


@dataclass(frozen=True)
class HitSummary:
    """Hit statistics over a batch of episodes."""

    episodes: int
    num_balls: int
    mean_hits: float  # hit events per episode
    std_hits: float
    ball_hit_rate: float  # fraction of balls that touched the robot
    episode_hit_rate: float  # fraction of episodes with at least one hit
    mean_damage: float  # N s per episode
    mean_steps: float
    truncated: int
    physics_unstable: int

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def summarise(results: list[EpisodeResult], num_balls: int) -> HitSummary:
    if not results:
        raise ValueError("no episodes to summarise")
    hits = np.array([r.hits for r in results], dtype=float)
    balls = np.array([r.balls_hit for r in results], dtype=float)
    return HitSummary(
        episodes=len(results),
        num_balls=num_balls,
        mean_hits=float(hits.mean()),
        std_hits=float(hits.std()),
        ball_hit_rate=float(balls.sum() / (num_balls * len(results))) if num_balls else 0.0,
        episode_hit_rate=float(np.mean(balls > 0)),
        mean_damage=float(np.mean([r.damage for r in results])),
        mean_steps=float(np.mean([r.steps for r in results])),
        truncated=sum(r.truncated for r in results),
        physics_unstable=sum(r.physics_unstable for r in results),
    )
