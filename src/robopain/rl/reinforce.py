"""Monte-Carlo policy gradient (thesis eq. 5.4) on the intrinsic reward.

The policy (a network of :mod:`robopain.rl.networks`) plays whole episodes in a
vector env whose reward is the detector's pain (:class:`VecIntrinsicReward`);
after ``episodes_per_update`` finished episodes, each step's discounted return
``G_t`` (with the thesis' rule: a trajectory without pain earns ``pain_free_bonus``
at every step, :func:`thesis_returns`) weights the log-probability of the action
taken:

    theta <- theta + lr * sum_t grad log pi(a_t | s_t) * G_t

Recurrent networks are re-run over each whole episode from their initial memory
(backpropagation through time). Options beyond the thesis, each off or neutral
when set so: ``normalize_returns`` (standardise the batch's returns, a variance
reduction), ``entropy_coef`` (an entropy bonus), ``max_grad_norm``, and
``action_repeat`` (each decision held for k control steps, as PPO's).

Logs go through Stable-Baselines3's logger (CSV and TensorBoard), one folder per
training session in ``out_dir/logs`` (:mod:`robopain.rl.logs`);
``checkpoint.pt`` holds the network, the optimiser and the counters, and a rerun
with the same settings resumes from it (on fresh episodes: the simulators'
mid-episode state is not saved). Nothing here reads the env's ``info`` except
``info["total_hits"]``, logged as an evaluation figure (``eval/ep_hits``) when the
env reports it and never used in a loss.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnv

from robopain.atomic import write_bytes_atomic
from robopain.checkpoint import read_torch_file
from robopain.config import as_json_data
from robopain.devices import module_device, resolve_device
from robopain.rl.action_repeat import RepeatedActions, VecActionRepeat, require_action_repeat
from robopain.rl.logs import session_logger
from robopain.rl.networks import NETWORKS, NetworkConfig, PolicyNetwork, make_network
from robopain.rl.rewards import resume_pain_clock, thesis_returns
from robopain.rl.threads import threads_beside_workers, torch_threads

HINT = "train it again (robopain rl run, same settings and --out)"
"""How to make a good policy-gradient checkpoint, for error messages."""


@dataclass(frozen=True)
class ReinforceConfig:
    """Settings of a Monte-Carlo policy-gradient run."""

    network: str = "convirnn"
    """Policy network (:data:`robopain.rl.networks.NETWORKS`)."""
    widths: NetworkConfig = field(default_factory=NetworkConfig)
    env_steps: int = 100_000
    """Training length in env steps (control steps summed over envs)."""
    num_envs: int = 8
    """Episodes played side by side."""
    episodes_per_update: int = 8
    """Finished episodes per gradient step."""
    gamma: float = 0.99
    """Discount of the returns."""
    learning_rate: float = 3e-4
    """Adam step size."""
    pain_free_bonus: float = 1.0
    """Reward of every step of an episode without pain (the thesis: +1)."""
    normalize_returns: bool = True
    """Standardise each batch's returns (False: the thesis' raw returns)."""
    entropy_coef: float = 0.01
    """Weight of the entropy bonus (0: the thesis)."""
    max_grad_norm: float = 1.0
    """Gradient clipping norm (0: none)."""
    seed: int = 0
    """Seed of the network, the action sampling and the episodes."""
    action_repeat: int = 1
    """Control steps each decision is held for (:mod:`robopain.rl.action_repeat`); 1 is
    the thesis' one decision per step. A decision's reward is the sum of its steps', it
    hurt if any of its steps did, and the pain-free bonus and ``gamma`` count decisions."""

    def __post_init__(self) -> None:
        require_action_repeat(self.action_repeat)
        if self.network not in NETWORKS:
            raise ValueError(f"unknown network {self.network!r}; choose one of {', '.join(NETWORKS)}")
        for name in ("env_steps", "num_envs", "episodes_per_update"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0 <= self.gamma <= 1:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if not self.learning_rate > 0 or self.entropy_coef < 0 or self.max_grad_norm < 0:
            raise ValueError("learning_rate must be > 0, entropy_coef and max_grad_norm >= 0")


def reinforce_finished(config: ReinforceConfig, out_dir: str | Path) -> bool:
    """Whether ``out_dir`` holds a finished run of ``config`` (its checkpoint reached ``env_steps``)."""
    checkpoint = Path(out_dir) / "checkpoint.pt"
    if not checkpoint.is_file():
        return False
    saved = read_policy_checkpoint(checkpoint)
    return saved["config"] == as_json_data(config) and saved["counters"]["env_steps"] >= config.env_steps


def read_policy_checkpoint(path: str | Path) -> dict[str, Any]:
    """A policy-gradient ``checkpoint.pt`` (tensors and plain data only: nothing is unpickled)."""
    saved = read_torch_file(path, "policy-gradient checkpoint", HINT, ("config", "network", "optimiser", "counters"))
    if not isinstance(saved["counters"], dict) or not isinstance(saved["counters"].get("env_steps"), int):
        raise ValueError(f"{path} is not a policy-gradient checkpoint (no env_steps counter); {HINT}")
    return saved


def batch_observations(
    observations: dict[str, np.ndarray], device: torch.device | str = "cpu"
) -> dict[str, torch.Tensor]:
    """A vector env's observations ``(B, ...)`` as tensors ``(1, B, ...)`` (one time step) on ``device``."""
    return {key: torch.as_tensor(np.asarray(value), device=device)[None] for key, value in observations.items()}


class NetworkAgent:
    """A policy network as an evaluation agent (:class:`robopain.rl.agents.Agent`):
    greedy (``deterministic``) or sampling, its memory carried between decisions, each
    held for ``action_repeat`` steps as it was trained."""

    needs_camera = True

    def __init__(self, network: PolicyNetwork, name: str, deterministic: bool = True, action_repeat: int = 1) -> None:
        self.network, self.name, self.deterministic = network.eval(), name, deterministic
        self._state = None
        self._batch = 0
        self._generator = torch.Generator().manual_seed(0)
        self._repeat = RepeatedActions(action_repeat)

    def attach(self, envs) -> None:
        """A learned policy ignores its envs."""
        self._state = None
        self._repeat.reset()

    def seed(self, seed: int) -> None:
        self._generator.manual_seed(seed)

    def act(self, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        return self._repeat.act(self._decide, observations, episode_starts)

    @torch.no_grad()
    def _decide(self, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        resets = torch.as_tensor(np.asarray(episode_starts, dtype=np.float32))[None]
        if resets.shape[1] != self._batch:  # a round of another size: every episode starts anew
            self._state, self._batch = None, resets.shape[1]
        logits, self._state = self.network(batch_observations(observations), self._state, resets)
        if self.deterministic:
            return logits[0].argmax(-1).numpy()
        probabilities = torch.softmax(logits[0], -1)
        return torch.multinomial(probabilities, 1, generator=self._generator)[:, 0].numpy()


@dataclass
class _Episode:
    observations: list[dict[str, np.ndarray]] = field(default_factory=list)
    actions: list[int] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    pain: list[bool] = field(default_factory=list)


def train_reinforce(
    venv: VecEnv,
    config: ReinforceConfig,
    out_dir: str | Path,
    progress: Callable[[int, int], None] | None = None,
    device: str = "auto",
) -> PolicyNetwork:
    """Train ``config.network`` on ``venv`` (a :func:`robopain.rl.tasks.make_policy_vec_env`
    wrapped in :class:`VecIntrinsicReward`, or with any other reward); returns the network,
    on the CPU. ``progress(env_steps, config.env_steps)`` after each update. The network
    acts and learns on ``device`` (:mod:`robopain.devices`); actions are drawn on the CPU."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(config.seed)
    on = resolve_device(device)
    space = venv.observation_space
    network = make_network(
        config.network, space["frames"].shape, space["state"].shape[0], venv.action_space.n, config.widths
    ).to(on)
    optimiser = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
    counters = {"env_steps": 0, "updates": 0, "episodes": 0}
    checkpoint = out_dir / "checkpoint.pt"
    settings = as_json_data(config)
    if checkpoint.exists():
        saved = read_policy_checkpoint(checkpoint)
        if saved["config"] != settings:
            raise ValueError(f"{checkpoint} was trained with other settings; remove it or use another --out")
        network.load_state_dict(saved["network"])
        optimiser.load_state_dict(saved["optimiser"])
        counters = saved["counters"]
    resume_pain_clock(venv, counters["env_steps"])
    if counters["env_steps"] >= config.env_steps:
        return network.to("cpu").eval()
    if config.action_repeat > 1:
        venv = VecActionRepeat(venv, config.action_repeat)
    logger = session_logger(out_dir)
    generator = torch.Generator().manual_seed(config.seed + 7919 * counters["updates"])
    venv.seed(config.seed + 1_000_003 * (counters["updates"] + 1))
    observations = venv.reset()
    running = [_Episode() for _ in range(venv.num_envs)]
    finished: list[_Episode] = []
    episode_hits: list[int] = []
    state, starts = None, np.ones(venv.num_envs, dtype=np.float32)
    started = time.perf_counter()
    steps_at_start = counters["env_steps"]
    collecting = threads_beside_workers(venv)  # torch threads while the env's workers step
    while counters["env_steps"] < config.env_steps:
        with torch.no_grad(), torch_threads(collecting):
            resets = torch.as_tensor(starts, device=on)[None]
            logits, state = network(batch_observations(observations, on), state, resets)
            actions = torch.multinomial(torch.softmax(logits[0], -1).cpu(), 1, generator=generator)[:, 0].numpy()
            for i, episode in enumerate(running):
                episode.observations.append({key: np.array(value[i]) for key, value in observations.items()})
                episode.actions.append(int(actions[i]))
            observations, rewards, dones, infos = venv.step(actions)
        counters["env_steps"] += venv.num_envs * infos[0].get("control_steps", 1)
        starts = dones.astype(np.float32)
        for i, episode in enumerate(running):
            episode.rewards.append(float(rewards[i]))
            # the pain wrapper's verdict; under any other reward (e.g. ground-truth hits) a negative reward
            episode.pain.append(bool(infos[i].get("pain", rewards[i] < 0)))
            if dones[i]:
                finished.append(episode)
                running[i] = _Episode()
                if "total_hits" in infos[i]:  # evaluation figure only
                    episode_hits.append(int(infos[i]["total_hits"]))
        if len(finished) >= config.episodes_per_update:
            batch, finished = finished[: config.episodes_per_update], finished[config.episodes_per_update :]
            stats = _update(network, optimiser, batch, config)
            counters["updates"] += 1
            counters["episodes"] += len(batch)
            elapsed = time.perf_counter() - started
            for key, value in stats.items():
                logger.record(key, value)
            if episode_hits:
                logger.record("eval/ep_hits", float(np.mean(episode_hits)))
                episode_hits = []
            logger.record("time/env_steps", counters["env_steps"])
            logger.record("time/episodes", counters["episodes"])
            logger.record("time/steps_per_s", (counters["env_steps"] - steps_at_start) / max(elapsed, 1e-9))
            logger.dump(counters["env_steps"])
            _save_checkpoint(checkpoint, settings, network, optimiser, counters)
            if progress is not None:
                progress(min(counters["env_steps"], config.env_steps), config.env_steps)
    _save_checkpoint(checkpoint, settings, network, optimiser, counters)  # the steps after the last update
    logger.close()
    return network.to("cpu").eval()


def _save_checkpoint(path: Path, settings: dict, network: PolicyNetwork, optimiser, counters: dict) -> None:
    state = {
        "config": settings,
        "network": network.state_dict(),
        "optimiser": optimiser.state_dict(),
        "counters": dict(counters),
    }
    write_bytes_atomic(path, lambda handle: torch.save(state, handle))


def _stack(episodes: list[_Episode]) -> tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor]:
    """Pad episodes to ``(T, B, ...)``: observations, actions ``(T, B)`` and a mask ``(T, B)``."""
    length = max(len(e.actions) for e in episodes)
    keys = episodes[0].observations[0].keys()
    observations = {}
    for key in keys:
        first = episodes[0].observations[0][key]
        array = np.zeros((length, len(episodes), *first.shape), dtype=first.dtype)
        for b, episode in enumerate(episodes):
            array[: len(episode.actions), b] = np.stack([o[key] for o in episode.observations])
        observations[key] = torch.as_tensor(array)
    actions = torch.zeros(length, len(episodes), dtype=torch.long)
    mask = torch.zeros(length, len(episodes))
    for b, episode in enumerate(episodes):
        actions[: len(episode.actions), b] = torch.as_tensor(episode.actions)
        mask[: len(episode.actions), b] = 1.0
    return observations, actions, mask


def _update(network: PolicyNetwork, optimiser, episodes: list[_Episode], config: ReinforceConfig) -> dict:
    """One policy-gradient step on ``episodes`` (on the network's device); returns the logged figures."""
    network.train()
    on = module_device(network)
    observations, actions, mask = _stack(episodes)
    observations = {key: value.to(on) for key, value in observations.items()}
    actions, mask = actions.to(on), mask.to(on)
    returns = torch.zeros_like(mask)
    for b, episode in enumerate(episodes):
        g = thesis_returns(np.array(episode.rewards), np.array(episode.pain), config.gamma, config.pain_free_bonus)
        returns[: len(g), b] = torch.as_tensor(g, dtype=torch.float32, device=on)
    weights = returns
    if config.normalize_returns:
        valid = returns[mask > 0]
        weights = (returns - valid.mean()) / (valid.std() + 1e-8)
    resets = torch.zeros_like(mask)
    resets[0] = 1.0
    logits, _ = network(observations, None, resets)
    log_probs = torch.log_softmax(logits, -1)
    chosen = log_probs.gather(-1, actions[..., None])[..., 0]
    entropy = -(log_probs.exp() * log_probs).sum(-1)
    steps = mask.sum()
    loss = -((chosen * weights + config.entropy_coef * entropy) * mask).sum() / steps
    optimiser.zero_grad()
    loss.backward()
    if config.max_grad_norm > 0:
        torch.nn.utils.clip_grad_norm_(network.parameters(), config.max_grad_norm)
    optimiser.step()
    network.eval()
    pain_steps = [int(np.sum(e.pain)) for e in episodes]
    return {
        "train/loss": loss.item(),
        "train/entropy": ((entropy * mask).sum() / steps).item(),
        "rollout/ep_intrinsic_return": float(np.mean([np.sum(e.rewards) for e in episodes])),
        "rollout/ep_pain_steps": float(np.mean(pain_steps)),
        "rollout/pain_free_episodes": float(np.mean([p == 0 for p in pain_steps])),
        "rollout/ep_len": float(np.mean([len(e.actions) for e in episodes])),
    }
