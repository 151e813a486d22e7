"""Policy frames further apart in time: a stack of ``count`` camera frames, ``stride`` control steps apart.

A policy observation (:mod:`robopain.rl.observations`) holds the previous and the current
frame, one control step (25 ms) apart: a ball 3 m away moving at 1 m/s moves less than a
pixel of a 64 x 64 frame between them. :class:`FrameStacker` rebuilds a batch of those
observations' frames as the current frame and the ``count - 1`` frames before it, each
``stride`` control steps before the next (``count=4, stride=4``: frames 0, 100, 200 and
300 ms old), oldest first on the channel axis. Before an episode has that many steps, its
first frame stands in for the missing ones, as the observation's previous frame does at
the first step. ``FrameStacker(2, 1)`` gives the observation's own frames back.

:class:`VecFrameStacker` applies it to an SB3 vector env's observations, for training;
an agent applies it to what it is shown, for grading (:class:`robopain.rl.held_q.HeldQAgent`).
Either way every step's current frame is read, so none may be left unrendered.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

RGB = 3
"""Channels of one camera frame."""


def stacked_frame_shape(frame_shape: tuple[int, ...], count: int) -> tuple[int, int, int]:
    """The shape of ``count`` stacked frames, from a policy observation's ``frames`` shape ``(6, H, W)``."""
    _, height, width = frame_shape
    return (RGB * count, height, width)


class FrameStacker:
    """See the module docstring: call with each step's ``frames uint8 (B, 6, H, W)`` (a batch of
    policy observations) and ``starts bool (B,)`` (True where the observation is an episode's
    first); returns ``uint8 (B, 3 * count, H, W)``. A batch of another size starts every episode
    anew (all ``starts`` must then be True)."""

    def __init__(self, count: int, stride: int) -> None:
        for name, value in (("count", count), ("stride", stride)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"a frame stack's {name} must be a whole number >= 1, got {value!r}")
        self.count, self.stride = count, stride
        self.span = (count - 1) * stride + 1
        """Steps of history kept: the current frame's and the oldest stacked one's, and those between."""
        self._history: np.ndarray | None = None  # (span, B, 3, H, W), a ring over its first axis
        self._position = 0  # the ring slot of the current frame

    def __call__(self, frames: np.ndarray, starts: np.ndarray) -> np.ndarray:
        frames, starts = np.asarray(frames), np.asarray(starts, dtype=bool)
        current = frames[:, -RGB:]
        if self._history is None or self._history.shape[1:] != current.shape:
            if not starts.all():
                raise ValueError(
                    "a frame stack's batch changed size or shape mid-episode; "
                    "start every episode of a new batch (episode starts all True)"
                )
            self._history = np.repeat(current[None], self.span, axis=0)
            self._position = 0
        else:
            self._position = (self._position + 1) % self.span
            self._history[self._position] = current
            self._history[:, starts] = current[starts]
        slots = [(self._position - k * self.stride) % self.span for k in range(self.count - 1, -1, -1)]
        stacked = self._history[slots]  # (count, B, 3, H, W), oldest first
        batch, _, height, width = current.shape
        return np.ascontiguousarray(stacked.transpose(1, 0, 2, 3, 4)).reshape(batch, RGB * self.count, height, width)


class VecFrameStacker(VecEnvWrapper):
    """``venv`` (policy observations with ``frames``) with each observation's frames restacked by
    :class:`FrameStacker` ``(count, stride)``; an episode's end (SB3's autoreset) starts its
    env's stack anew. ``infos[i]["terminal_observation"]`` is passed on as the env gave it."""

    def __init__(self, venv: VecEnv, count: int, stride: int) -> None:
        frames = venv.observation_space["frames"]
        observed = dict(venv.observation_space.spaces)
        observed["frames"] = spaces.Box(0, 255, stacked_frame_shape(frames.shape, count), np.uint8)
        super().__init__(venv, observation_space=spaces.Dict(observed))
        self.stacker = FrameStacker(count, stride)

    def _restacked(self, observations: dict[str, np.ndarray], starts: np.ndarray) -> dict[str, np.ndarray]:
        return {**observations, "frames": self.stacker(observations["frames"], starts)}

    def reset(self) -> dict[str, np.ndarray]:
        return self._restacked(self.venv.reset(), np.ones(self.num_envs, dtype=bool))

    def step_wait(self):
        observations, rewards, dones, infos = self.venv.step_wait()
        return self._restacked(observations, np.asarray(dones, dtype=bool)), rewards, dones, infos
