"""Fixed action policies for simulation runs: constant actions and uniform random.

A policy here is a callable ``policy(observation, rng) -> action``; learned policies
live in :mod:`robopain.rl`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from robopain.sim.dodgeball import ACTION_NAMES

Policy = Callable[[dict[str, np.ndarray], np.random.Generator], int]
STOP_ACTION = ACTION_NAMES.index("stop")
POLICY_NAMES = ("stationary", "random", *(str(i) for i in range(len(ACTION_NAMES))))


def make_policy(name: str) -> Policy:
    """``"stationary"`` (always stop), ``"random"`` (uniform), or an action index ``"0"``-``"4"``."""
    if name == "stationary":
        return _constant(STOP_ACTION)
    if name == "random":
        return _uniform_random
    if name.isdigit() and int(name) < len(ACTION_NAMES):
        return _constant(int(name))
    raise ValueError(f"unknown policy {name!r}: choose one of {', '.join(POLICY_NAMES)}")


def _constant(action: int) -> Policy:
    def policy(observation: Any, rng: np.random.Generator) -> int:
        return action

    return policy


def _uniform_random(observation: Any, rng: np.random.Generator) -> int:
    return int(rng.integers(len(ACTION_NAMES)))
