"""Fixed action policies for simulation runs: constant actions, uniform random, and held random.

A policy here is a callable ``policy(observation, rng) -> action``; learned policies
live in :mod:`robopain.rl`. :class:`HeldRandom` is the one random mover of robopain's
datasets (safe transitions, labelled videos) and of the arms' ``random`` policy.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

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


class HeldRandom:
    """Uniform random actions of ``action_space``, each held for a uniform 1..``max_hold``
    control steps: a discrete space's action is a uniform index, a box's is uniform within
    its bounds (a fresh float64 array each step). A policy that reads no observation.

    ``hold_first`` draws each hold's length before its action (the order the safe-transition
    collection has always used, kept so that its datasets stay the same); otherwise the
    action is drawn first. One instance per episode: it remembers the action it holds.
    """

    def __init__(self, action_space: spaces.Space, max_hold: int, hold_first: bool = False) -> None:
        if not isinstance(action_space, (spaces.Discrete, spaces.Box)):
            raise TypeError(f"held random actions need a Discrete or Box action space, got {action_space}")
        if max_hold < 1:
            raise ValueError(f"max_hold must be >= 1, got {max_hold}")
        self.action_space, self.max_hold, self.hold_first = action_space, max_hold, hold_first
        self._action: Any = None
        self._left = 0

    def __call__(self, observation: Any, rng: np.random.Generator) -> Any:
        if self._left == 0:
            if self.hold_first:
                self._left = int(rng.integers(1, self.max_hold + 1))
                self._action = self._draw(rng)
            else:
                self._action = self._draw(rng)
                self._left = int(rng.integers(1, self.max_hold + 1))
        self._left -= 1
        return self._action if isinstance(self._action, int) else self._action.copy()

    def _draw(self, rng: np.random.Generator) -> Any:
        if isinstance(self.action_space, spaces.Discrete):
            return int(rng.integers(int(self.action_space.n)))
        return rng.uniform(self.action_space.low, self.action_space.high)
