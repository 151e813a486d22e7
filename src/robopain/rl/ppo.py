"""PPO from Stable-Baselines3 (feed-forward CNN) and sb3-contrib (recurrent, LSTM) on the pain reward.

The same vector env as Monte-Carlo policy gradient (:func:`robopain.rl.tasks.make_policy_vec_env`
under :class:`robopain.rl.rewards.VecIntrinsicReward`); the policy's features come
from :class:`PainFeatures`: the thesis' variant-1 trunk (three stride-2
convolutions on the two stacked frames, a three-layer MLP on state and last
action). ``recurrent=True`` adds sb3-contrib's LSTM on those features.

PPO's advantages need a reward at every step, so the thesis' "pain-free trajectory
earns +1 per step" rule (applied after the episode) does not carry over: the PPO
reward is the per-step pain (optionally with the wrapper's ``alive_bonus``), and
maximising it minimises pain just the same.

Run directories (settings in ``ppo_config.json``, checkpoints, logs, ``model.zip``),
resumption and loading without unpickling are :mod:`robopain.rl.sb3_runs`'.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import torch
from gymnasium import spaces
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecEnv

from robopain.devices import resolve_device
from robopain.rl.action_repeat import require_action_repeat
from robopain.rl.networks import NetworkConfig, encode, frame_encoder, variant1_body
from robopain.rl.sb3_runs import load_weights, sb3_finished, train_sb3


class PainFeatures(BaseFeaturesExtractor):
    """The variant-1 trunk as an SB3 features extractor for :mod:`robopain.rl.observations`.

    SB3 has already scaled the uint8 ``frames`` to [0, 1] (an image space).
    """

    def __init__(self, observation_space: spaces.Dict, channels=(16, 32, 32), body_hidden: int = 64) -> None:
        body_size = observation_space["state"].shape[0] + observation_space["last_action"].shape[0]
        encoder, flat = frame_encoder(observation_space["frames"].shape, tuple(channels))
        super().__init__(observation_space, features_dim=flat + body_hidden)
        self.encoder = encoder
        self.body = variant1_body(body_size, body_hidden)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        pictures = encode(self.encoder, observations["frames"])
        body = torch.cat((observations["state"], observations["last_action"]), -1)
        return torch.cat((pictures, self.body(body)), -1)


@dataclass(frozen=True)
class PPOConfig:
    """Settings of a PPO run (SB3's names; its defaults where not stated)."""

    recurrent: bool = False
    """sb3-contrib ``RecurrentPPO`` with an LSTM (True) or SB3 ``PPO`` (False)."""
    extractor: Literal["variant1", "combined"] = "variant1"
    """``variant1``: :class:`PainFeatures` on Dodge Ball's policy observation (frames, state,
    last action); ``combined``: SB3's own extractor (vector observations concatenated, an
    image through its NatureCNN) with two hidden layers of ``widths.hidden`` - for other
    observations, e.g. the Rotating Bar's."""
    widths: NetworkConfig = field(default_factory=NetworkConfig)
    env_steps: int = 100_000
    """Training length in env (control) steps; PPO makes ``env_steps / action_repeat``
    decisions (SB3's ``total_timesteps``)."""
    action_repeat: int = 1
    """Control steps each decision is held for (:mod:`robopain.rl.action_repeat`); 1 is
    the thesis' one decision per step. ``n_steps`` and ``gamma`` count decisions (and
    checkpoint names, SB3's ``num_timesteps``)."""
    num_envs: int = 8
    n_steps: int = 128
    """Steps per env per rollout."""
    batch_size: int = 256
    n_epochs: int = 4
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.01
    ent_anneal: float = 0.0
    """Anneal the entropy bonus linearly from ``ent_coef`` to 0 over this fraction of
    training (e.g. 0.7); 0 keeps it constant. A strong early bonus keeps every action
    sampled while the value function learns where each pays (see the README's
    exploration results)."""
    normalize_reward: bool = True
    """Scale rewards by a running estimate of the returns' spread (SB3's ``VecNormalize``,
    observations untouched): pain scores span two orders of magnitude."""
    checkpoint_every: int = 20_000
    """Env steps between checkpoints."""
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("env_steps", "num_envs", "n_steps", "batch_size", "n_epochs", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        require_action_repeat(self.action_repeat)
        if not 0 <= self.ent_anneal <= 1:
            raise ValueError(f"ent_anneal must be a fraction of training in [0, 1], got {self.ent_anneal!r}")
        if not self.learning_rate > 0 or not 0 <= self.gamma <= 1 or not 0 <= self.gae_lambda <= 1:
            raise ValueError("learning_rate must be > 0 and gamma, gae_lambda in [0, 1]")
        if self.extractor not in ("variant1", "combined"):
            raise ValueError(f"extractor must be 'variant1' or 'combined', got {self.extractor!r}")

    @property
    def decisions(self) -> int:
        """Policy decisions in ``env_steps`` (SB3's ``total_timesteps``): ``env_steps / action_repeat``, rounded up."""
        return -(-self.env_steps // self.action_repeat)

    @property
    def name(self) -> str:
        if self.extractor == "combined":
            return "ppo_lstm_mlp" if self.recurrent else "ppo_mlp"
        return "ppo_lstm" if self.recurrent else "ppo_cnn"

    def policy_kwargs(self) -> dict:
        """The policy network's settings for SB3."""
        widths = self.widths
        if self.extractor == "combined":
            return {"net_arch": [widths.hidden, widths.hidden]}
        return {
            "features_extractor_class": PainFeatures,
            "features_extractor_kwargs": {"channels": widths.channels, "body_hidden": widths.body_hidden},
            "net_arch": [widths.hidden],
        }


def _algorithm(config: PPOConfig):
    if config.recurrent:
        return RecurrentPPO, "MultiInputLstmPolicy"
    return PPO, "MultiInputPolicy"


def new_model(venv: VecEnv, config: PPOConfig, device: str = "cpu"):
    """A fresh SB3 (or sb3-contrib recurrent) model of ``config`` on ``venv``, its networks on
    ``device`` (:mod:`robopain.devices`; the CPU by default: where policies are graded)."""
    algorithm, policy = _algorithm(config)
    model = algorithm(
        policy,
        venv,
        n_steps=config.n_steps,
        batch_size=config.batch_size,
        n_epochs=config.n_epochs,
        learning_rate=config.learning_rate,
        gamma=config.gamma,
        gae_lambda=config.gae_lambda,
        clip_range=config.clip_range,
        ent_coef=config.ent_coef,
        seed=config.seed,
        device=resolve_device(device),
        policy_kwargs=config.policy_kwargs(),
    )
    model.action_repeat = config.action_repeat  # SB3Agent holds its decisions as trained
    return model


PPO_SETTINGS = "ppo_config.json"
"""The file of a PPO run directory that records its settings (read back to grade a saved model)."""


def train_ppo(venv: VecEnv, config: PPOConfig, out_dir: str | Path, device: str = "auto"):
    """Train PPO on ``venv`` (its reward is what PPO maximises) with its networks on ``device``
    (:mod:`robopain.devices`); returns the SB3 model (:func:`robopain.rl.sb3_runs.train_sb3`:
    checkpoints, resumption, the reward normaliser)."""
    callbacks = []
    if config.ent_anneal > 0:
        callbacks.append(AnnealEntropy(config.ent_coef, config.ent_anneal * config.decisions))
    return train_sb3(venv, config, out_dir, PPO_SETTINGS, lambda wrapped: new_model(wrapped, config, device), callbacks)


class AnnealEntropy(BaseCallback):
    """Sets the entropy bonus to ``start x (1 - t / span)``, floored at 0, at every step
    ``t`` (SB3's ``num_timesteps``, so a resumed run continues the schedule)."""

    def __init__(self, start: float, span: float) -> None:
        super().__init__()
        self.start, self.span = float(start), max(float(span), 1.0)

    def _on_step(self) -> bool:
        self.model.ent_coef = self.start * max(0.0, 1.0 - self.model.num_timesteps / self.span)
        return True


def ppo_finished(config: PPOConfig, out_dir: str | Path) -> bool:
    """Whether ``out_dir`` holds a finished PPO run of ``config`` (:func:`robopain.rl.sb3_runs.sb3_finished`)."""
    return sb3_finished(config, out_dir, PPO_SETTINGS)


def load_ppo(path: str | Path, config: PPOConfig, venv: VecEnv):
    """The policy trained with ``config`` and saved at ``path``, on ``venv``'s spaces, for grading
    (:func:`load_weights`: nothing is unpickled)."""
    model = new_model(venv, config)
    load_weights(model, path)
    return model
