"""Action repeat: a policy that decides every ``k`` control steps (Atari's frame skip).

At 40 Hz a policy that samples a fresh action each 25 ms step explores by a random
walk: the robot jitters in place and never learns what driving somewhere for a
second does. Holding each decision for ``k`` steps makes exploration move the robot
and shortens the credit-assignment horizon by ``k``; the policy still sees every
frame it decides on, and the reward still comes from every control step.

:class:`VecActionRepeat` sits *above* the reward wrapper
(:class:`robopain.rl.rewards.VecIntrinsicReward`), so the detector still scores the
one-step transitions its dynamics model was trained on, and the rewards of the
``k`` steps are summed. A decision ends early, for every env of the batch, at a step
where any env's episode ends: no step's reward is credited to the wrong episode and
no step of a new episode goes unseen. :class:`RepeatedActions` does the same for an
evaluation agent acting on a batch of envs.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper


def require_action_repeat(action_repeat: int) -> int:
    """``action_repeat`` as an int >= 1, or a ValueError naming it."""
    if isinstance(action_repeat, bool) or not isinstance(action_repeat, (int, np.integer)) or action_repeat < 1:
        raise ValueError(f"action_repeat must be an integer >= 1 (control steps per decision), got {action_repeat!r}")
    return int(action_repeat)


class VecActionRepeat(VecEnvWrapper):
    """Step ``venv`` with each action for ``action_repeat`` control steps; rewards summed.

    The returned observation, done flags and infos are those of the last step taken,
    except ``info["pain"]`` (where the reward wrapper reports it): whether any step of
    the decision hurt. ``info["control_steps"]`` is how many steps the decision lasted
    (``action_repeat``, or fewer when an episode of the batch ended).
    """

    def __init__(self, venv: VecEnv, action_repeat: int) -> None:
        super().__init__(venv)
        self.action_repeat = require_action_repeat(action_repeat)
        self._actions: np.ndarray | None = None

    def reset(self):
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("call step_async() before step_wait()")
        total = np.zeros(self.num_envs, dtype=np.float32)
        hurt = np.zeros(self.num_envs, dtype=bool)
        taken = 0
        while taken < self.action_repeat:
            observations, rewards, dones, infos = self.venv.step(self._actions)
            total += rewards
            hurt |= [bool(info.get("pain", False)) for info in infos]
            taken += 1
            if np.any(dones):
                break
        for info, pain in zip(infos, hurt, strict=True):
            info["control_steps"] = taken
            if "pain" in info:
                info["pain"] = bool(pain)
        self._actions = None
        return observations, total, dones, infos


class RepeatedActions:
    """Hold each decision of ``decide(observations, episode_starts) -> actions (B,)`` for
    ``action_repeat`` steps of a batch of envs, deciding afresh for every env at a step
    where any env of the batch starts an episode (as :class:`VecActionRepeat` trains)."""

    def __init__(self, action_repeat: int) -> None:
        self.action_repeat = require_action_repeat(action_repeat)
        self._actions: np.ndarray | None = None
        self._held = 0

    def reset(self) -> None:
        self._actions, self._held = None, 0

    def decides_within(self, calls: int) -> bool:
        """Whether one of the next ``calls`` calls of :meth:`act` decides afresh (not counting
        the fresh decisions that episode starts bring)."""
        return self._actions is None or self._held + calls > self.action_repeat

    def act(self, decide, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        episode_starts = np.asarray(episode_starts, dtype=bool)
        fresh = (
            self._actions is None
            or len(self._actions) != len(episode_starts)
            or self._held >= self.action_repeat
            or bool(episode_starts.any())
        )
        if fresh:
            self._actions, self._held = decide(observations, episode_starts), 0
        self._held += 1
        return self._actions
