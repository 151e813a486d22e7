"""An oracle planner: the fewest hits Dodge Ball allows, found by looking ahead in copies of the simulator.

Not a learner and not a fair opponent: it reads the simulator's full state, the
balls' flight included, and the episode's random generator, so it knows the wheel
noise to come and its look-ahead is exact. What it reaches is the physical limit
of the task as configured (within its plan family): a learner cannot do better.

Every ``replan_every`` control steps it copies the episode (:meth:`DodgeBallEnv.snapshot`)
into a state-only planning env and plays candidate plans for ``horizon`` steps:
hold action ``a`` for ``k`` steps, then action ``b`` (``k`` in ``switch_steps``; the
constant plans too), and the rest of its current plan. It keeps the plan with the
fewest ground-truth hits, then the least contact impulse, then the current plan.
The current plan is always a candidate, played first, and its look-ahead is exact,
so replanning never makes the outcome worse; a plan without any contact ends the
search, and a candidate stops as soon as it has more hits than the best so far.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from robopain.sim.dodgeball import ACTION_NAMES, DodgeBallEnv
from robopain.sim.policies import STOP_ACTION


@dataclass(frozen=True)
class OracleConfig:
    """The oracle's look-ahead."""

    horizon: int = 80
    """Control steps each candidate plan is played for (80 = 2 s: past every ball of an 8-ball volley)."""
    replan_every: int = 4
    """Control steps between two searches (1: search at every step)."""
    switch_steps: tuple[int, ...] = (6, 16)
    """Steps after which a two-action plan switches from its first action to its second."""

    def __post_init__(self) -> None:
        if self.horizon < 1 or self.replan_every < 1:
            raise ValueError(f"horizon and replan_every must be >= 1, got {self.horizon} and {self.replan_every}")
        if any(not 0 < k < self.horizon for k in self.switch_steps):
            raise ValueError(f"switch_steps must lie in (0, horizon={self.horizon}), got {self.switch_steps}")

    def candidate_plans(self) -> list[np.ndarray]:
        """The plan family: every constant plan, then every two-action plan, ``int (horizon,)`` each."""
        actions = range(len(ACTION_NAMES))
        plans = [np.full(self.horizon, a) for a in actions]
        for k in self.switch_steps:
            for first in actions:
                for second in actions:
                    if first != second:
                        plans.append(np.concatenate((np.full(k, first), np.full(self.horizon - k, second))))
        return plans


class OracleAgent:
    """The oracle for a batch of envs (the :class:`robopain.rl.agents.Agent` protocol).

    :meth:`attach` gives it the evaluated envs, index for index with the batch.
    """

    name = "oracle"
    needs_camera = False

    def __init__(self, config: OracleConfig | None = None) -> None:
        self.config = config or OracleConfig()
        self._candidates = self.config.candidate_plans()
        self._envs: list[DodgeBallEnv] = []
        self._planner: DodgeBallEnv | None = None
        self.searches = 0
        """Searches run so far (a cost figure)."""
        self.planned_steps = 0
        """Control steps simulated in look-ahead so far (a cost figure)."""

    def attach(self, envs: Sequence[gym.Env]) -> None:
        """Plan for ``envs`` (read through ``env.unwrapped``, a :class:`DodgeBallEnv` under any wrappers)."""
        self._envs = [getattr(env, "unwrapped", env) for env in envs]
        for env in self._envs:
            if not isinstance(env, DodgeBallEnv):
                raise TypeError(f"the oracle plans in Dodge Ball envs, got {type(env).__name__}")
        if self._envs and (self._planner is None or self._planner.physics_settings != self._envs[0].physics_settings):
            self._planner = DodgeBallEnv(**self._envs[0].physics_settings, camera_observation=False)
        self._plans = [np.empty(0, dtype=np.int64) for _ in self._envs]
        self._since_search = [0 for _ in self._envs]

    def seed(self, seed: int) -> None:
        """The oracle is deterministic; nothing to seed."""

    def act(self, observations, episode_starts: np.ndarray) -> np.ndarray:
        actions = np.empty(len(episode_starts), dtype=np.int64)
        for i, env in enumerate(self._envs[: len(episode_starts)]):  # a short last round uses the first envs
            if episode_starts[i]:
                self._plans[i], self._since_search[i] = np.empty(0, dtype=np.int64), self.config.replan_every
            if self._since_search[i] >= self.config.replan_every or len(self._plans[i]) == 0:
                self._plans[i] = self._search(env, self._plans[i])
                self._since_search[i] = 0
            actions[i] = self._plans[i][0]
            self._plans[i] = self._plans[i][1:]
            self._since_search[i] += 1
        return actions

    def _search(self, env: DodgeBallEnv, current: np.ndarray) -> np.ndarray:
        """The best plan from ``env``'s current state (see the module docstring)."""
        snapshot = env.snapshot()
        horizon = self.config.horizon
        candidates = list(self._candidates)
        if len(current):  # the rest of the current plan, padded by stopping
            candidates.insert(0, np.concatenate((current, np.full(max(horizon - len(current), 0), STOP_ACTION))))
        best, best_key = candidates[0], (np.inf, np.inf)
        for plan in candidates:
            if best_key == (0.0, 0.0):  # no contact at all: nothing can beat it
                break
            key = self._play(snapshot, plan, best_hits=best_key[0])
            if key < best_key:
                best, best_key = plan, key
        self.searches += 1
        return best

    def _play(self, snapshot, plan: np.ndarray, best_hits: float) -> tuple[float, float]:
        """``(hits, contact impulse)`` of ``plan`` from ``snapshot``; stops early once hits > ``best_hits``."""
        planner = self._planner
        planner.restore(snapshot)
        hits, impulse = 0, 0.0
        for action in plan:
            _, _, terminated, truncated, info = planner.step(int(action))
            self.planned_steps += 1
            hits += info["hits"]
            impulse += float(np.sum(info["contact_impulse"]))
            if hits > best_hits:
                return np.inf, np.inf
            if terminated or truncated:
                break
        return float(hits), impulse
