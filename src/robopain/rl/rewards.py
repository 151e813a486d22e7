"""The thesis' intrinsic reward: pain from the perturbation detector, nothing hand-designed.

:class:`IntrinsicReward` wraps a Dodge Ball env and replaces its reward. At every
step the detector scores the transition ``(s_t, a_t, s_{t+1})`` from proprioception
(``observation["state"]``) and the action alone; the reward is

    r_t = -scale * score_t   if score_t > threshold (the robot felt pain)
    r_t = 0                  otherwise
    (+ alive_bonus every step, an optional variant; 0 in the thesis)

The thesis' rule that a trajectory without pain earns +1 at every step applies when
returns are computed, after the episode: :func:`thesis_returns`. The wrapper never
reads ``info`` (where the simulator's contact ground truth lives) and discards the
wrapped env's reward; it adds ``info["pain_score"]`` and ``info["pain"]`` for logs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from robopain.perception.detector import PerturbationDetector


@dataclass(frozen=True)
class IntrinsicRewardConfig:
    """Variants of the intrinsic reward."""

    scale: float = 1.0
    """Pain reward = -scale * detector score (the thesis' "scaled" output)."""
    alive_bonus: float = 0.0
    """Added to every step's reward (0: the thesis)."""
    pain_free_bonus: float = 1.0
    """:func:`thesis_returns`: the reward of every step of a trajectory with no pain (the thesis: +1)."""

    def __post_init__(self) -> None:
        if not self.scale > 0:
            raise ValueError(f"scale must be > 0, got {self.scale}")
        if not (np.isfinite(self.alive_bonus) and np.isfinite(self.pain_free_bonus)):
            raise ValueError("alive_bonus and pain_free_bonus must be finite numbers")


class IntrinsicReward(gym.Wrapper):
    """Replaces the env's reward by the detector's pain (see the module docstring)."""

    def __init__(self, env: gym.Env, detector: PerturbationDetector, config: IntrinsicRewardConfig | None = None):
        super().__init__(env)
        if not np.isfinite(detector.threshold):
            raise ValueError("the detector has no threshold: calibrate it first (robopain detect run)")
        self.detector = detector
        self.config = config or IntrinsicRewardConfig()
        self._state: np.ndarray | None = None

    def reset(self, **kwargs) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(**kwargs)
        self.detector.reset()
        self._state = np.asarray(observation["state"])
        return observation, info

    def step(self, action) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        observation, _, terminated, truncated, info = self.env.step(action)
        state = np.asarray(observation["state"])
        score, flagged = self.detector.step(self._state, int(action), state)
        self._state = state
        reward = (-self.config.scale * score if flagged else 0.0) + self.config.alive_bonus
        return observation, float(reward), terminated, truncated, {**info, "pain_score": score, "pain": flagged}


def thesis_returns(rewards: np.ndarray, pain: np.ndarray, gamma: float, pain_free_bonus: float = 1.0) -> np.ndarray:
    """Discounted returns ``G_t = sum_k gamma^k r_{t+k}`` of one episode's intrinsic rewards
    ``(T,)``, after the thesis' rule: if no step hurt (``pain``, bool ``(T,)``, all False),
    every step's reward is ``pain_free_bonus`` instead."""
    rewards, pain = np.asarray(rewards, dtype=np.float64), np.asarray(pain, dtype=bool)
    if rewards.shape != pain.shape:
        raise ValueError(f"rewards and pain must have the same shape, got {rewards.shape} and {pain.shape}")
    if not 0 <= gamma <= 1:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    if rewards.size and not pain.any():
        rewards = np.full_like(rewards, pain_free_bonus)
    returns = np.empty_like(rewards)
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns
