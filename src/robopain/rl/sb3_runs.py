"""Stable-Baselines3 models as robopain runs: their files, their resumption, their grading agent.

Shared by the SB3 learners (:mod:`robopain.rl.ppo`, :mod:`robopain.rl.dqn`):

- a run directory holds the settings it was trained with (``<algorithm>_config.json``),
  checkpoints in ``checkpoints/`` (every file written atomically) and the final
  ``model.zip``; SB3's logger writes CSV and TensorBoard, one folder per training session
  in ``logs/`` (:mod:`robopain.rl.logs`);
- a rerun with the same settings resumes from the newest readable file
  (``learn(reset_num_timesteps=False)``), a finished run is loaded, not trained again;
- saved models are read back without unpickling anything (:func:`load_weights`);
- :class:`SB3Agent` grades a model, holding its decisions for the action repeat it was
  trained with.
"""

from __future__ import annotations

import json
import warnings
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

from robopain.atomic import write_bytes_atomic, write_json_atomic
from robopain.config import as_json_data
from robopain.rl.action_repeat import RepeatedActions, VecActionRepeat
from robopain.rl.logs import session_logger
from robopain.rl.rewards import resume_pain_clock
from robopain.rl.threads import WorkerAwareThreads

OPTIMIZER_ENTRY = "policy.optimizer.pth"
"""The member of an SB3 archive that holds the optimiser's state (needed to resume, not to act)."""


def load_weights(model, path: str | Path) -> None:
    """Load the weights and step count of the SB3 ``.zip`` at ``path`` into ``model`` (made by
    its learner's builder, e.g. :func:`robopain.rl.ppo.new_model`, with the settings it was
    trained with).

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


def checkpoint_decisions(path: Path) -> int:
    """The decisions (SB3's ``num_timesteps``) a ``model_<decisions>_steps.zip`` checkpoint was saved at."""
    return int(path.stem.split("_")[1])


def saved_models(out_dir: Path) -> list[Path]:
    """What a PPO run in ``out_dir`` can resume from, newest first: ``model.zip``, then its checkpoints."""
    final = out_dir / "model.zip"
    checkpoints = sorted((out_dir / "checkpoints").glob("model_*_steps.zip"), key=checkpoint_decisions, reverse=True)
    return [final] * final.is_file() + checkpoints


def train_sb3(
    venv: VecEnv,
    config,
    out_dir: str | Path,
    settings_name: str,
    build_model: Callable[[VecEnv], object],
    callbacks: Sequence[BaseCallback] = (),
    **learn_kwargs,
):
    """Train (or resume, or load) the SB3 model ``build_model(wrapped venv)`` of ``config`` in
    ``out_dir``; returns the model.

    ``config`` is a learner's settings with ``decisions`` (SB3's ``total_timesteps``),
    ``action_repeat`` (:class:`robopain.rl.action_repeat.VecActionRepeat` above ``venv``),
    ``normalize_reward`` (SB3's ``VecNormalize`` on rewards only), ``gamma`` and
    ``checkpoint_every`` (env steps). They are written to ``out_dir/settings_name``; a
    directory that holds other settings is refused. Resumes from the newest readable file
    of :func:`saved_models`; a damaged one (e.g. truncated by a full disk) is skipped with a
    warning, falling back to the one before. While it collects rollouts, torch uses only the
    CPUs that ``venv``'s worker processes leave (:class:`robopain.rl.threads.WorkerAwareThreads`).
    What SB3 keeps outside the model's weights (the
    reward normaliser's statistics, an off-policy learner's replay buffer) is not
    checkpointed: a resumed run starts them afresh."""
    out_dir = Path(out_dir)
    settings = as_json_data(config)
    settings_file = out_dir / settings_name
    if settings_file.exists() and json.loads(settings_file.read_text()) != settings:
        raise ValueError(f"{out_dir} holds a run of other settings; remove it or use another --out")
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(settings_file, settings)
    if config.action_repeat > 1:
        venv = VecActionRepeat(venv, config.action_repeat)
    venv = VecMonitor(venv)
    if config.normalize_reward:
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=config.gamma)
    model = build_model(venv)
    final, resumed_from = out_dir / "model.zip", None
    for path in saved_models(out_dir):
        try:
            load_weights(model, path)
        except ValueError as error:
            warnings.warn(f"skipping a damaged checkpoint: {error}", stacklevel=2)
            continue
        resumed_from = path
        break
    resume_pain_clock(venv, model.num_timesteps * config.action_repeat)
    remaining = config.decisions - model.num_timesteps
    if remaining > 0:
        model.set_logger(session_logger(out_dir))
        every = max(config.checkpoint_every // (venv.num_envs * config.action_repeat), 1)
        checkpoints = AtomicCheckpoints(every, out_dir / "checkpoints")
        run_callbacks = [checkpoints, EpisodeLog(), WorkerAwareThreads(), *callbacks]
        model.learn(
            remaining, callback=CallbackList(run_callbacks), reset_num_timesteps=resumed_from is None, **learn_kwargs
        )
    if remaining > 0 or resumed_from != final:
        save_model_atomic(model, final)
    return model


def sb3_finished(config, out_dir: str | Path, settings_name: str) -> bool:
    """Whether ``out_dir`` holds a finished run of ``config``: its settings (``settings_name``)
    and a ``model.zip`` whose every member passes its CRC check (a damaged one does not count
    as finished)."""
    out_dir = Path(out_dir)
    settings_file = out_dir / settings_name
    if not settings_file.is_file() or json.loads(settings_file.read_text()) != as_json_data(config):
        return False
    try:
        with zipfile.ZipFile(out_dir / "model.zip") as archive:
            return archive.testzip() is None and "data" in archive.namelist()
    except (OSError, zipfile.BadZipFile):
        return False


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
