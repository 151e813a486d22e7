"""Run episodes with a fixed policy and summarise their ground-truth hits.

Works for both benchmarks: Dodge Ball's hits are ball-robot contacts, the Rotating
Bar's are bar strikes on the arms (:func:`episode_hits` reads either ``info``).
"""

from __future__ import annotations

from collections.abc import Callable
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


def run_episode(
    env: DodgeBallEnv | RotatingBarEnv,
    policy: Policy,
    seed: int,
    on_step: Callable[[StepRecord], None] | None = None,
) -> EpisodeResult:
    """Run one episode from ``env.reset(seed=seed)`` until it terminates or truncates."""
    rng = np.random.default_rng(seed)
    observation, info = env.reset(seed=seed)
    if on_step is not None:
        on_step(StepRecord(observation, None, info))
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        action = policy(observation, rng)
        observation, _, terminated, truncated, info = env.step(action)
        steps += 1
        if on_step is not None:
            on_step(StepRecord(observation, action, info))
    hits, struck = episode_hits(info)
    return EpisodeResult(
        seed=seed,
        steps=steps,
        duration=float(info["time"]),
        hits=hits,
        balls_hit=struck,
        damage=float(info["damage"]),
        terminated=bool(terminated),
        truncated=bool(truncated),
        physics_unstable=bool(info["physics_unstable"]),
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
