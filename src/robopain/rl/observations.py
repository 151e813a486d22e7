"""What a policy sees: the two latest camera frames, proprioception and its last action.

Thesis section 5.3 feeds its policies the two most recent images, the robot's state
and its previous action. :class:`PolicyObservation` wraps a Dodge Ball env (camera
on) and returns

* ``frames``: ``uint8 (6, H, W)``, the previous and the current RGB frame stacked on
  the channel axis, channels first (on the first step both are the first frame);
* ``state``: ``float32 (S,)``, the env's proprioceptive state;
* ``last_action``: ``float32 (5,)``, one-hot of the previous action (zeros at the start);
* ``imu`` (only where the env has one): the env's physics-rate proprioception, passed on
  for the detector's pain (:func:`robopain.sim.imu.proprioception`); the policy networks
  do not read it.

``PolicyObservation(env, frames=False)`` leaves the frames out (a blind policy, on a
state-only env). Nothing from ``info`` enters the observation.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class PolicyView:
    """The policy's view of a stream of raw Dodge Ball observations (the module docstring's
    entries): call :meth:`reset` at an episode's start, then :meth:`observe` with each raw
    observation and the action that led to it (None for the first)."""

    def __init__(self, num_actions: int, frames: bool = True) -> None:
        self.num_actions, self.frames = num_actions, frames
        self._previous: np.ndarray | None = None

    def reset(self) -> None:
        self._previous = None

    def observe(self, observation: dict[str, np.ndarray], action: int | None) -> dict[str, np.ndarray]:
        observed = {}
        if self.frames:
            frame = np.transpose(observation["image"], (2, 0, 1))
            previous = frame if self._previous is None else self._previous
            self._previous = frame
            observed["frames"] = np.concatenate((previous, frame))
        last_action = np.zeros(self.num_actions, dtype=np.float32)
        if action is not None:
            last_action[action] = 1.0
        observed["state"] = np.asarray(observation["state"], dtype=np.float32)
        observed["last_action"] = last_action
        if "imu" in observation:
            observed["imu"] = observation["imu"]
        return observed


class PolicyObservation(gym.Wrapper):
    """See the module docstring."""

    def __init__(self, env: gym.Env, frames: bool = True) -> None:
        super().__init__(env)
        inner = env.observation_space
        self.frames = frames
        if frames and (not isinstance(inner, spaces.Dict) or "image" not in inner.spaces):
            raise ValueError("PolicyObservation needs an env with a camera image (camera_observation=True)")
        self.num_actions = int(env.action_space.n)
        observed: dict[str, spaces.Space] = {}
        if frames:
            height, width, channels = inner["image"].shape
            observed["frames"] = spaces.Box(0, 255, (2 * channels, height, width), np.uint8)
        observed["state"] = inner["state"]
        observed["last_action"] = spaces.Box(0.0, 1.0, (self.num_actions,), np.float32)
        if "imu" in inner.spaces:
            observed["imu"] = inner["imu"]
        self.observation_space = spaces.Dict(observed)
        self._view = PolicyView(self.num_actions, frames)

    def reset(self, **kwargs) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        observation, info = self.env.reset(**kwargs)
        self._view.reset()
        return self._view.observe(observation, None), info

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        return self._view.observe(observation, int(action)), reward, terminated, truncated, info
