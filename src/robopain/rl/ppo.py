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

Logs: SB3's logger, CSV and TensorBoard, one folder per training session in
``out_dir/logs`` (:mod:`robopain.rl.logs`); checkpoints with
``out_dir/checkpoints`` (every file written atomically); the final model in
``out_dir/model.zip``. Saved models are read back without unpickling anything
(:func:`load_weights`). A rerun whose ``out_dir`` holds checkpoints of the same
settings resumes from the newest (``learn(reset_num_timesteps=False)``); a finished
run is loaded, not trained again. The reward normaliser's running statistics are
not checkpointed: a resumed run estimates them afresh.
"""

from __future__ import annotations

import json
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from gymnasium import spaces
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

from robopain.atomic import write_bytes_atomic, write_json_atomic
from robopain.config import as_json_data
from robopain.devices import resolve_device
from robopain.rl.action_repeat import RepeatedActions, VecActionRepeat, require_action_repeat
from robopain.rl.logs import session_logger
from robopain.rl.networks import NetworkConfig, encode, frame_encoder, variant1_body
from robopain.rl.rewards import resume_pain_clock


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


OPTIMIZER_ENTRY = "policy.optimizer.pth"
"""The member of an SB3 archive that holds the optimiser's state (needed to resume, not to act)."""


def load_weights(model, path: str | Path) -> None:
    """Load the weights and step count of the SB3 ``.zip`` at ``path`` into ``model`` (made by
    :func:`new_model` with the settings it was trained with).

    Nothing is unpickled: SB3's own ``load`` would rebuild the model from the archive's
    ``data`` entry, which holds cloudpickled objects (spaces, schedules, classes) that run
    code when loaded. Here the weights come from its ``.pth`` entries (``torch.load`` with
    ``weights_only=True``), the step count from ``data``'s plain JSON, and everything else
    from ``model``. An archive without the optimiser's state (:data:`OPTIMIZER_ENTRY`: a policy
    kept for grading only) loads the policy alone. A damaged archive, or one of another
    architecture, is a ValueError."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            if archive.testzip() is not None:
                raise ValueError("a member fails its CRC check")
            data = json.loads(archive.read("data"))
            with_optimizer = OPTIMIZER_ENTRY in archive.namelist()
        model.set_parameters(str(path), exact_match=with_optimizer, device=model.device)
    except Exception as error:  # zipfile, json, torch and SB3 raise several types for a damaged file
        raise ValueError(
            f"{path} is not a readable SB3 model of these settings ({type(error).__name__}: {error}); "
            "train it again (robopain rl run, same settings and --out)"
        ) from error
    steps = data.get("num_timesteps") if isinstance(data, dict) else None
    if not isinstance(steps, int) or steps < 0:
        raise ValueError(f"{path} records no step count (num_timesteps); train it again")
    model.num_timesteps = steps


def save_model_atomic(model, path: str | Path) -> Path:
    """``model.save`` to ``path`` through a temporary file: a kill never leaves a truncated archive."""
    return write_bytes_atomic(path, lambda handle: model.save(handle))


class AtomicCheckpoints(BaseCallback):
    """Saves the model to ``folder/model_<steps>_steps.zip`` every ``every`` calls (SB3's
    ``CheckpointCallback`` naming), each written atomically."""

    def __init__(self, every: int, folder: Path) -> None:
        super().__init__()
        self.every, self.folder = every, Path(folder)

    def _on_step(self) -> bool:
        if self.n_calls % self.every == 0:
            save_model_atomic(self.model, self.folder / f"model_{self.num_timesteps}_steps.zip")
        return True


def saved_models(out_dir: Path) -> list[Path]:
    """What a PPO run in ``out_dir`` can resume from, newest first: ``model.zip``, then its checkpoints."""
    final = out_dir / "model.zip"
    checkpoints = sorted(
        (out_dir / "checkpoints").glob("model_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1]), reverse=True
    )
    return [final] * final.is_file() + checkpoints


def train_ppo(venv: VecEnv, config: PPOConfig, out_dir: str | Path, device: str = "auto"):
    """Train PPO on ``venv`` (its reward is what PPO maximises) with its networks on ``device``
    (:mod:`robopain.devices`); returns the SB3 model.

    Resumes from the newest readable file of :func:`saved_models`; a damaged one (e.g.
    truncated by a full disk) is skipped with a warning, falling back to the one before."""
    out_dir = Path(out_dir)
    settings = as_json_data(config)
    settings_file = out_dir / "ppo_config.json"
    if settings_file.exists() and json.loads(settings_file.read_text()) != settings:
        raise ValueError(f"{out_dir} holds a PPO run of other settings; remove it or use another --out")
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(settings_file, settings)
    if config.action_repeat > 1:
        venv = VecActionRepeat(venv, config.action_repeat)
    venv = VecMonitor(venv)
    if config.normalize_reward:
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=config.gamma)
    model = new_model(venv, config, device)
    final, resumed_from = out_dir / "model.zip", None
    for path in saved_models(out_dir):
        try:
            load_weights(model, path)
        except ValueError as error:
            warnings.warn(f"skipping a damaged PPO checkpoint: {error}", stacklevel=2)
            continue
        resumed_from = path
        break
    resume_pain_clock(venv, model.num_timesteps * config.action_repeat)
    remaining = config.decisions - model.num_timesteps
    if remaining > 0:
        model.set_logger(session_logger(out_dir))
        every = max(config.checkpoint_every // (venv.num_envs * config.action_repeat), 1)
        callbacks: list[BaseCallback] = [AtomicCheckpoints(every, out_dir / "checkpoints"), EpisodeLog()]
        if config.ent_anneal > 0:
            callbacks.append(AnnealEntropy(config.ent_coef, config.ent_anneal * config.decisions))
        model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=resumed_from is None)
    if remaining > 0 or resumed_from != final:
        save_model_atomic(model, final)
    return model


class EpisodeLog(BaseCallback):
    """Logs, once per rollout, the mean ground-truth hits of the episodes that ended in it
    (``ground_truth/hits_per_episode``, from ``info["total_hits"]``) and the mean fear of
    its steps (``rollout/fear_mean``, where :class:`robopain.rl.fear.VecFear` reports it).
    The hits are for training curves only: nothing trains on them or chooses by them."""

    def __init__(self) -> None:
        super().__init__()
        self._hits: list[float] = []
        self._fear: list[float] = []

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            if "fear" in info:
                self._fear.append(info["fear"])
            if done and "total_hits" in info:
                self._hits.append(info["total_hits"])
        return True

    def _on_rollout_end(self) -> None:
        if self._hits:
            self.logger.record("ground_truth/hits_per_episode", float(np.mean(self._hits)))
        if self._fear:
            self.logger.record("rollout/fear_mean", float(np.mean(self._fear)))
        self._hits, self._fear = [], []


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
    """Whether ``out_dir`` holds a finished run of ``config``: its settings and a ``model.zip``
    whose every member passes its CRC check (a damaged one does not count as finished)."""
    out_dir = Path(out_dir)
    settings_file = out_dir / "ppo_config.json"
    if not settings_file.is_file() or json.loads(settings_file.read_text()) != as_json_data(config):
        return False
    try:
        with zipfile.ZipFile(out_dir / "model.zip") as archive:
            return archive.testzip() is None and "data" in archive.namelist()
    except (OSError, zipfile.BadZipFile):
        return False


def load_ppo(path: str | Path, config: PPOConfig, venv: VecEnv):
    """The policy trained with ``config`` and saved at ``path``, on ``venv``'s spaces, for grading
    (:func:`load_weights`: nothing is unpickled)."""
    model = new_model(venv, config)
    load_weights(model, path)
    return model


class SB3Agent:
    """An SB3 (or sb3-contrib recurrent) model as an evaluation agent (:class:`robopain.rl.agents.Agent`).

    A model trained with an action repeat (its ``action_repeat`` attribute, saved with it
    by :func:`train_ppo`) holds each decision for as many steps as it was trained to.
    It asks for rendered envs only if its observations hold pictures (a ``frames`` or
    ``image`` entry): a blind policy is graded without rendering.
    """

    def __init__(self, model, name: str, deterministic: bool = True) -> None:
        self.model, self.name, self.deterministic = model, name, deterministic
        observed = getattr(model.observation_space, "spaces", {})
        self.needs_camera = "frames" in observed or "image" in observed
        self._state = None
        self._repeat = RepeatedActions(getattr(model, "action_repeat", 1))

    def attach(self, envs) -> None:
        """A learned policy ignores its envs."""
        self._state = None
        self._repeat.reset()

    def seed(self, seed: int) -> None:
        self.model.set_random_seed(seed)

    def act(self, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        return self._repeat.act(self._decide, observations, episode_starts)

    def _decide(self, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        if self._state is not None and len(self._state[0][0]) != len(episode_starts):
            self._state = None
        actions, self._state = self.model.predict(
            observations, state=self._state, episode_start=episode_starts, deterministic=self.deterministic
        )
        actions = np.asarray(actions)
        return actions if actions.dtype.kind == "f" else actions.astype(np.int64)
