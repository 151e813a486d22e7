"""Off-policy value learning on the pain reward: SB3's ``DQN`` and sb3-contrib's ``QRDQN``.

Beyond the thesis. The same vector env as PPO (:func:`robopain.rl.tasks.make_policy_vec_env`
under :class:`robopain.rl.rewards.VecIntrinsicReward`) and the same features
(:class:`robopain.rl.ppo.PainFeatures`, the variant-1 trunk), with a Q head of one output
per action (QRDQN: ``quantiles`` per action). Every decision is held for ``action_repeat``
control steps (:class:`robopain.rl.action_repeat.VecActionRepeat`), each decision's reward
the sum of its steps' pain; the targets bootstrap over ``n_steps`` decisions
(:class:`DictNStepReplayBuffer`: SB3's own n-step buffer does not take the policy's
dictionary observations).

Where held-action Q (:mod:`robopain.rl.held_q`) values one action held for a fixed
horizon, a bootstrapped value is that of acting greedily afterwards, so it can credit a
reaction that comes later (drive on, then stop when a ball rolls into the path).

The replay buffer holds ``buffer_size`` decisions, observation and next observation each:
about 49 kB per decision at 64x64 pixels (5 GB for 100,000). It is not checkpointed: a
resumed run refills it (:mod:`robopain.rl.sb3_runs`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
from sb3_contrib import QRDQN
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from robopain.devices import resolve_device
from robopain.rl.action_repeat import require_action_repeat
from robopain.rl.networks import NetworkConfig
from robopain.rl.ppo import PainFeatures
from robopain.rl.sb3_runs import load_weights, sb3_finished, train_sb3

DQN_SETTINGS = "dqn_config.json"
"""The file of a DQN run directory that records its settings (read back to grade a saved model)."""


@dataclass(frozen=True)
class DQNConfig:
    """Settings of a DQN or QRDQN run (SB3's names). Counts of decisions unless said:
    ``buffer_size``, ``learning_starts``, ``target_update_interval``, ``train_freq`` (vector
    steps, each one decision of every env) and ``gamma`` (per decision)."""

    algorithm: Literal["dqn", "qrdqn"] = "dqn"
    """SB3 ``DQN`` or sb3-contrib ``QRDQN`` (a distribution of ``quantiles`` returns per action)."""
    quantiles: int = 25
    """QRDQN: quantiles per action."""
    widths: NetworkConfig = field(default_factory=NetworkConfig)
    """The trunk (``channels``, ``body_hidden``) and one hidden layer of ``hidden`` in the Q head."""
    env_steps: int = 100_000
    """Training length in env (control) steps; ``env_steps / action_repeat`` decisions."""
    action_repeat: int = 4
    num_envs: int = 8
    buffer_size: int = 100_000
    learning_starts: int = 5_000
    batch_size: int = 64
    train_freq: int = 1
    gradient_steps: int = 1
    target_update_interval: int = 4_000
    learning_rate: float = 1e-4
    gamma: float = 0.97
    n_steps: int = 3
    """Decisions each target sums rewards over before it bootstraps (1: one-step TD)."""
    exploration_fraction: float = 0.2
    """Fraction of training over which epsilon falls from ``exploration_initial_eps`` to ``exploration_final_eps``."""
    exploration_initial_eps: float = 1.0
    exploration_final_eps: float = 0.02
    max_grad_norm: float = 10.0
    normalize_reward: bool = False
    """Scale rewards by a running estimate of the returns' spread (SB3's ``VecNormalize``)."""
    checkpoint_every: int = 50_000
    """Env steps between checkpoints."""
    log_episodes: int = 16
    """Episodes (over all envs) between rows of the training log (SB3's ``log_interval``)."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.algorithm not in ("dqn", "qrdqn"):
            raise ValueError(f"algorithm must be 'dqn' or 'qrdqn', got {self.algorithm!r}")
        positive = ("quantiles", "env_steps", "num_envs", "buffer_size", "batch_size", "train_freq")
        positive += ("gradient_steps", "target_update_interval", "n_steps", "checkpoint_every", "log_episodes")
        for name, least in {**dict.fromkeys(positive, 1), "learning_starts": 0}.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"dqn.{name} must be an integer >= {least}, got {value!r}")
        require_action_repeat(self.action_repeat)
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"dqn.learning_rate must be > 0, got {self.learning_rate!r}")
        if not 0 <= self.gamma <= 1:
            raise ValueError(f"dqn.gamma must be in [0, 1], got {self.gamma!r}")
        if not 0 < self.exploration_fraction <= 1:
            raise ValueError(f"dqn.exploration_fraction must be in (0, 1], got {self.exploration_fraction!r}")
        for name in ("exploration_initial_eps", "exploration_final_eps"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"dqn.{name} must be a probability in [0, 1], got {getattr(self, name)!r}")
        if not self.max_grad_norm > 0:
            raise ValueError(f"dqn.max_grad_norm must be > 0, got {self.max_grad_norm!r}")

    @property
    def decisions(self) -> int:
        """Policy decisions in ``env_steps`` (SB3's ``total_timesteps``): ``env_steps / action_repeat``, rounded up."""
        return -(-self.env_steps // self.action_repeat)

    @property
    def name(self) -> str:
        return f"{self.algorithm}_cnn"

    def policy_kwargs(self) -> dict:
        """The Q network's settings for SB3."""
        widths = self.widths
        kwargs = {
            "features_extractor_class": PainFeatures,
            "features_extractor_kwargs": {"channels": widths.channels, "body_hidden": widths.body_hidden},
            "net_arch": [widths.hidden],
        }
        if self.algorithm == "qrdqn":
            kwargs["n_quantiles"] = self.quantiles
        return kwargs


class DictNStepReplayBuffer(DictReplayBuffer):
    """SB3's ``DictReplayBuffer`` whose samples carry ``n_steps``-step returns.

    A sample from decision ``t`` of one env: the reward ``sum_k gamma^k r_{t+k}`` over
    ``k = 0 .. m-1``, where ``m <= n_steps`` stops at the first decision that ends its
    episode (terminated or truncated) and at the newest decision stored; the next
    observation and done flag are decision ``t + m - 1``'s; ``discounts`` is ``gamma^m``,
    which SB3's DQN and QRDQN multiply the bootstrapped value by. A truncated episode
    (``info["TimeLimit.truncated"]``) bootstraps from its last observation, a terminated one
    does not. Rewards are normalised per decision when a ``VecNormalize`` is given, before
    they are summed, as in SB3's ``NStepReplayBuffer``."""

    def __init__(self, *args, n_steps: int = 3, gamma: float = 0.99, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if self.optimize_memory_usage:
            raise ValueError("DictNStepReplayBuffer does not support optimize_memory_usage")
        if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
            raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
        self.n_steps, self.gamma = n_steps, float(gamma)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> DictReplayBufferSamples:
        # SB3's buffers draw from NumPy's global generator, which the model's seed sets
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))  # noqa: NPY002
        offsets = np.arange(self.n_steps)
        rows = (batch_inds[:, None] + offsets) % self.buffer_size  # (batch, n_steps)
        columns = env_indices[:, None]
        ends = np.logical_or(self.dones[rows, columns], self.timeouts[rows, columns])
        ends[:, -1] = True
        newest = (self.pos - 1) % self.buffer_size  # nothing newer is stored yet: stop there
        ends |= rows == newest
        length = ends.argmax(axis=1) + 1  # decisions summed, m
        within = offsets[None, :] < length[:, None]
        rewards = self._normalize_reward(self.rewards[rows, columns], env)
        returns = (rewards * self.gamma ** offsets[None, :] * within).sum(axis=1, keepdims=True)
        last = rows[np.arange(len(batch_inds)), length - 1]
        terminal = self.dones[last, env_indices] * (1 - self.timeouts[last, env_indices])
        observations = self._normalize_obs(
            {key: value[batch_inds, env_indices] for key, value in self.observations.items()}, env
        )
        next_observations = self._normalize_obs(
            {key: value[last, env_indices] for key, value in self.next_observations.items()}, env
        )
        return DictReplayBufferSamples(
            observations={key: self.to_torch(value) for key, value in observations.items()},
            actions=self.to_torch(self.actions[batch_inds, env_indices]),
            next_observations={key: self.to_torch(value) for key, value in next_observations.items()},
            dones=self.to_torch(terminal.reshape(-1, 1)),
            rewards=self.to_torch(returns.astype(np.float32)),
            discounts=self.to_torch((self.gamma**length).astype(np.float32).reshape(-1, 1)),
        )


def new_dqn_model(venv: VecEnv, config: DQNConfig, device: str = "cpu"):
    """A fresh SB3 ``DQN`` (or sb3-contrib ``QRDQN``) of ``config`` on ``venv``, its networks on
    ``device`` (:mod:`robopain.devices`; the CPU by default: where policies are graded).
    Its decision counts are SB3's, which counts transitions over all envs."""
    algorithm = QRDQN if config.algorithm == "qrdqn" else DQN
    model = algorithm(
        "MultiInputPolicy",
        venv,
        learning_rate=config.learning_rate,
        buffer_size=config.buffer_size,
        learning_starts=config.learning_starts,
        batch_size=config.batch_size,
        gamma=config.gamma,
        train_freq=config.train_freq,
        gradient_steps=config.gradient_steps,
        replay_buffer_class=DictNStepReplayBuffer,
        replay_buffer_kwargs={"n_steps": config.n_steps, "gamma": config.gamma},
        target_update_interval=config.target_update_interval,
        exploration_fraction=config.exploration_fraction,
        exploration_initial_eps=config.exploration_initial_eps,
        exploration_final_eps=config.exploration_final_eps,
        max_grad_norm=config.max_grad_norm,
        seed=config.seed,
        device=resolve_device(device),
        policy_kwargs=config.policy_kwargs(),
    )
    model.action_repeat = config.action_repeat  # SB3Agent holds its decisions as trained
    return model


def train_dqn(venv: VecEnv, config: DQNConfig, out_dir: str | Path, device: str = "auto"):
    """Train DQN (or QRDQN) on ``venv``'s reward with its networks on ``device``; returns the
    SB3 model (:func:`robopain.rl.sb3_runs.train_sb3`: checkpoints, resumption)."""
    return train_sb3(
        venv,
        config,
        out_dir,
        DQN_SETTINGS,
        lambda wrapped: new_dqn_model(wrapped, config, device),
        log_interval=config.log_episodes,
    )


def dqn_finished(config: DQNConfig, out_dir: str | Path) -> bool:
    """Whether ``out_dir`` holds a finished DQN run of ``config`` (:func:`robopain.rl.sb3_runs.sb3_finished`)."""
    return sb3_finished(config, out_dir, DQN_SETTINGS)


def load_dqn(path: str | Path, config: DQNConfig, venv: VecEnv):
    """The policy trained with ``config`` and saved at ``path``, on ``venv``'s spaces, for grading
    (:func:`robopain.rl.sb3_runs.load_weights`: nothing is unpickled). Its replay buffer is made
    for the smallest size: grading stores nothing."""
    model = new_dqn_model(venv, replace(config, buffer_size=1, learning_starts=0))
    load_weights(model, path)
    return model
