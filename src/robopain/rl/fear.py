"""Fear: the collision anticipator's "hit soon" probability as a learned reward signal.

The anticipator of chapter 4 (:class:`robopain.anticipate.anticipator.CollisionAnticipator`,
stateful mode) learns from the perturbation detector's labels alone which camera
frames come shortly before a hit. Trained on videos of the task a learner faces (the
robot moving, every ball in view; ``robopain anticipate run --profile fear-thesis``),
its probability ``P_t = P(hit soon | frames up to t)`` is the robot's fear, and
:class:`VecFear` adds it to the pain reward in one of two forms:

* ``"potential"`` (the default): potential-based shaping (Ng, Harada & Russell 1999)
  with ``Phi(s_t) = -weight * P_t``,

      F_t = gamma * Phi(s_{t+1}) - Phi(s_t)     (Phi of a terminal state: 0),

  which rewards every step that lowers the fear and charges every step that raises
  it, and, with ``gamma`` the learner's discount per control step, leaves the optimal
  policy of the pain reward unchanged: the shaping only tells the learner sooner
  what the pain will tell it later.
* ``"penalty"``: ``-weight * P_{t+1}`` on every step (a plain fear cost; it changes the
  task: a policy may trade some pain for less fear).

Nothing here reads ``info``'s ground truth: the anticipator sees the policy's own
camera frames (the latest of :class:`robopain.rl.observations.PolicyObservation`'s two)
and was trained on the detector's flags. ``info["fear"]`` carries ``P_{t+1}`` for logs.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from robopain.anticipate.anticipator import CollisionAnticipator, load_anticipator

FearForm = Literal["potential", "penalty"]


@dataclass(frozen=True)
class FearConfig:
    """Whether and how the anticipator's fear enters a learner's reward."""

    anticipator: str = ""
    """Path of a stateful anticipator (``anticipators/stateful.pt`` of a ``robopain
    anticipate run``) trained on videos of the learner's task; empty: no fear (the thesis)."""
    weight: float = 20.0
    """``k`` of ``Phi = -k * P``: what a full rise of the fear (0 to 1) costs, in the pain
    reward's units (a hit costs the detector scores of its flagged steps: about 55 in all on
    the thesis task's videos, ``reward.form="score"``)."""
    form: FearForm = "potential"
    """``potential`` (shaping that keeps the pain reward's optimal policy) or ``penalty``."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.weight) and self.weight > 0):
            raise ValueError(f"fear.weight must be a finite number > 0, got {self.weight!r}")
        if self.form not in ("potential", "penalty"):
            raise ValueError(f"fear.form must be 'potential' or 'penalty', got {self.form!r}")

    @property
    def enabled(self) -> bool:
        return bool(self.anticipator)

    def fingerprint(self) -> str:
        """SHA-256 of the anticipator file (a learner's settings record it: another file is another reward)."""
        return hashlib.sha256(Path(self.anticipator).read_bytes()).hexdigest()


def load_fear_anticipator(config: FearConfig, image_size: int) -> CollisionAnticipator:
    """The anticipator ``config`` names, checked to be stateful and to take ``image_size`` frames."""
    path = Path(config.anticipator)
    if not path.is_file():
        raise FileNotFoundError(
            f"fear.anticipator {path} does not exist: train one on the task's videos "
            "(robopain anticipate run --profile fear-thesis) or leave fear.anticipator empty"
        )
    model, _ = load_anticipator(path)
    if model.mode != "stateful":
        raise ValueError(f"fear.anticipator {path} is a {model.mode!r} anticipator; fear needs a stateful one")
    if model.spec.image_size != image_size:
        raise ValueError(
            f"fear.anticipator {path} takes {model.spec.image_size}x{model.spec.image_size} frames, "
            f"the task's camera gives {image_size}x{image_size}: train it on this task's videos"
        )
    return model


def _latest_frames(frames: np.ndarray) -> torch.Tensor:
    """``uint8 (B, 6, H, W)`` stacked policy frames -> the latest RGB frame ``uint8 (B, H, W, 3)``."""
    return torch.from_numpy(np.ascontiguousarray(np.moveaxis(frames[:, -3:], 1, -1)))


class VecFear(VecEnvWrapper):
    """Adds the fear term (module docstring) to a vector env's reward, one batched
    anticipator step per env step; each env's recurrent state restarts with its episode.

    ``venv``'s observations must hold ``"frames"`` (:class:`robopain.rl.observations.PolicyObservation`);
    ``gamma`` is the discount per control step of the learner the shaping is for.
    """

    def __init__(self, venv: VecEnv, model: CollisionAnticipator, config: FearConfig, gamma: float) -> None:
        super().__init__(venv)
        if "frames" not in getattr(venv.observation_space, "spaces", {}):
            raise ValueError("fear needs the camera frames in the observation (a learner that sees)")
        if not 0 <= gamma <= 1:
            raise ValueError(f"gamma must be in [0, 1], got {gamma}")
        self.model, self.config, self.gamma = model.eval(), config, gamma
        self._states: list | None = None
        self._fear = np.zeros(self.num_envs)

    @torch.no_grad()
    def _step_model(self, frames: torch.Tensor, states: list | None) -> tuple[np.ndarray, list]:
        logits, states = self.model(frames[None], states)
        return torch.softmax(logits[0], -1)[:, 1].numpy().astype(np.float64), states

    def reset(self):
        observations = self.venv.reset()
        self._fear, self._states = self._step_model(_latest_frames(observations["frames"]), None)
        return observations

    def step_wait(self):
        if self._states is None:
            raise RuntimeError("call reset() before step()")
        observations, rewards, dones, infos = self.venv.step_wait()
        ended = np.flatnonzero(dones)
        frames = observations["frames"]
        if len(ended):  # an ended episode's last frame is its terminal observation's (copy, then patch)
            frames = np.array(frames)
            for i in ended:
                frames[i] = infos[i]["terminal_observation"]["frames"]
        fear, states = self._step_model(_latest_frames(frames), self._states)
        if self.config.form == "potential":
            next_potential = -self.config.weight * fear
            for i in ended:  # a terminal state's potential is 0; a time limit's end is no terminal state
                if not infos[i].get("TimeLimit.truncated", False):
                    next_potential[i] = 0.0
            shaping = self.gamma * next_potential + self.config.weight * self._fear
        else:
            shaping = -self.config.weight * fear
        for i, info in enumerate(infos):
            info["fear"] = float(fear[i])
        if len(ended):  # the new episodes' first frames, from a fresh state
            first = _latest_frames(np.asarray(observations["frames"])[ended])
            first_fear, first_states = self._step_model(first, None)
            fear[ended] = first_fear
            for layer, fresh in zip(states, first_states, strict=True):
                for tensor, rows in zip(layer, fresh, strict=True):
                    tensor[ended] = rows
        self._fear, self._states = fear, states
        return observations, (rewards + shaping).astype(np.float32), dones, infos
