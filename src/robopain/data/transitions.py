"""Safe transitions ``(s_t, a_t, s_{t+1})``: collected with random actions, stored in HDF5.

The perturbation detector learns what the robot's body does when nothing hits it,
so its data come from Dodge Ball with **no balls** (thesis 3.3.2), or from the
Rotating Bar with the bar removed: random actions, no contact ground truth anywhere
(the collector never reads ``info``). The body is ``CollectConfig.env``, a
:class:`robopain.bodies.Body` (Dodge Ball's by default).

Collection runs ``num_envs`` environments as a Gymnasium vector env, in rounds:
every round resets each env with its own seed, runs one full safe episode
(``time_limit / control_period`` steps; with no balls an episode only ends at the
time limit) and appends the round to the file. Actions are uniform over the
action space (discrete: uniform over the actions; continuous: uniform in the box)
and each is held for a uniform 1..``max_action_hold`` control steps,
so the data hold both quick reversals and long runs at one speed (and rests).
Round ``r`` draws everything from ``seed`` and ``r``, so an interrupted collection
resumes where it stopped and gives the same file as an uninterrupted one.

File layout (one row per transition, rows of an episode in time order)::

    state       float32 (N, S)   s_t
    action      int64   (N,)     a_t (index into the discrete action space), or
                float32 (N, A)   a_t (a continuous action, e.g. the arm's joint targets)
    next_state  float32 (N, S)   s_{t+1}
    episode     int32   (N,)     episode index (round * num_envs + env)
    split       uint8   (N,)     0 train, 1 validation, 2 test (per episode)
    attrs: format, robopain_version, seed, config (JSON of CollectConfig),
           env (JSON of the env's arguments), state_labels, num_actions (0 when
           continuous), action_size (0 when discrete),
           rounds and rows, complete (always True: the file is assembled from its
           rounds when the last is written, :mod:`robopain.data.rounds`)

The 80/10/10 split is drawn per episode, not per transition, so that validation
and test hold whole trajectories (the detector's threshold is calibrated on the
running score of whole safe trajectories).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import h5py
import numpy as np

import robopain
from robopain.bodies import DodgeBallBody
from robopain.config import RUNTIME, without_runtime
from robopain.data.header import check_settings, read_failure, read_header
from robopain.data.rounds import Column, RoundWriter, episode_reset_seed, missing_file_message
from robopain.sim.imu import proprioception
from robopain.sim.policies import HeldRandom
from robopain.sim.vector import BatchedVectorEnv

FORMAT = "robopain.safe_transitions/1"
SPLITS = ("train", "validation", "test")
COLUMNS = ("state", "action", "next_state", "episode", "split")
Progress = Callable[[str, int, int], None]  # (task, done, total)


class TransitionDataError(ValueError):
    """A transition file is missing, corrupt, incomplete or from another configuration."""


@dataclass(frozen=True)
class CollectConfig:
    """How many safe transitions to collect, and how."""

    transitions: int = 200_000
    """Transitions to collect (rounded up to whole rounds of ``num_envs`` episodes)."""
    num_envs: int = 4
    """Environments stepped together (a Gymnasium vector env)."""
    vectorization: Literal["sync", "async", "batched"] = field(default="sync", metadata=RUNTIME)
    """``sync`` (one process), ``async`` (a process per env) or ``batched`` (blocks of envs,
    a worker process per CPU core: :mod:`robopain.sim.vector`). The same transitions each
    way, so a file records the collection as ``sync`` and any of them resumes or reads it."""
    max_action_hold: int = 8
    """Each random action is held for a uniform 1..max_action_hold control steps (1: i.i.d.)."""
    validation_fraction: float = 0.1
    """Fraction of episodes in the validation split."""
    test_fraction: float = 0.1
    """Fraction of episodes in the test split (the rest is training)."""
    seed: int = 0
    """Seed of the env resets, the actions and the split."""
    env: DodgeBallBody = field(default_factory=DodgeBallBody)
    """The safe environment."""

    def __post_init__(self) -> None:
        if self.transitions < 1:
            raise ValueError(f"transitions must be >= 1, got {self.transitions}")
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {self.num_envs}")
        if self.vectorization not in ("sync", "async", "batched"):
            raise ValueError(f"vectorization must be 'sync', 'async' or 'batched', got {self.vectorization!r}")
        if self.max_action_hold < 1:
            raise ValueError(f"max_action_hold must be >= 1, got {self.max_action_hold}")
        fractions = (self.validation_fraction, self.test_fraction)
        if any(not 0 < f < 1 for f in fractions) or sum(fractions) >= 1:
            raise ValueError(f"validation_fraction and test_fraction must be in (0, 1) with sum < 1, got {fractions}")

    @property
    def episode_steps(self) -> int:
        return int(np.ceil(self.env.time_limit / self.env.control_period - 1e-9))

    @property
    def rounds(self) -> int:
        return int(np.ceil(self.transitions / (self.episode_steps * self.num_envs)))


@dataclass(frozen=True)
class TransitionSplit:
    """One split of a transition file, in memory."""

    state: np.ndarray  # float32 (N, S)
    action: np.ndarray  # int64 (N,) discrete, or float32 (N, A) continuous
    next_state: np.ndarray  # float32 (N, S)
    episode: np.ndarray  # int32 (N,)

    def __len__(self) -> int:
        return len(self.action)

    def trajectories(self) -> list[slice]:
        """Row slices of each episode (rows of an episode are contiguous and in time order)."""
        if not len(self):
            return []
        starts = np.flatnonzero(np.diff(self.episode, prepend=self.episode[0] - 1))
        ends = np.append(starts[1:], len(self))
        return [slice(int(a), int(b)) for a, b in zip(starts, ends, strict=True)]


@dataclass(frozen=True)
class TransitionData:
    """A complete, verified transition file: its splits and what produced it."""

    path: Path
    splits: dict[str, TransitionSplit]
    attrs: dict[str, Any]

    @property
    def state_labels(self) -> tuple[str, ...]:
        return tuple(self.attrs["state_labels"])

    @property
    def num_actions(self) -> int:
        return int(self.attrs["num_actions"])


def _file_attrs(config: CollectConfig) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "config": json.dumps(asdict(without_runtime(config)), sort_keys=True),
        "seed": config.seed,
        "state_labels": json.dumps(config.env.state_labels),
        "num_actions": config.env.num_actions,
        "action_size": config.env.action_size,
    }


def _episode_splits(config: CollectConfig, episodes: np.ndarray) -> np.ndarray:
    """Split code (0/1/2) of each episode index: a seeded uniform draw per episode."""
    draws = np.array([np.random.default_rng([config.seed, 1, int(e)]).random() for e in episodes])
    validation, test = config.validation_fraction, config.test_fraction
    return np.where(draws < validation, 1, np.where(draws < validation + test, 2, 0)).astype(np.uint8)


def _round_actions(config: CollectConfig, round_index: int, action_space: gym.Space) -> np.ndarray:
    """Held random actions of one round (:class:`robopain.sim.policies.HeldRandom`, hold
    first): ``int64 (episode_steps, num_envs)`` for a discrete action space,
    ``float32 (episode_steps, num_envs, A)`` for a box."""
    rng = np.random.default_rng([config.seed, 0, round_index])
    steps, envs = config.episode_steps, config.num_envs
    if isinstance(action_space, gym.spaces.Discrete):
        actions = np.empty((steps, envs), dtype=np.int64)
    else:
        actions = np.empty((steps, envs, *action_space.shape), dtype=np.float32)
    for env in range(envs):
        mover = HeldRandom(action_space, config.max_action_hold, hold_first=True)
        for t in range(steps):
            actions[t, env] = mover(None, rng)
    return actions


def _make_vector_env(config: CollectConfig):
    env_fns = [config.env.make_env for _ in range(config.num_envs)]
    if config.vectorization == "async":
        return gym.vector.AsyncVectorEnv(env_fns, context="spawn")
    if config.vectorization == "batched":
        return BatchedVectorEnv(env_fns, info_keys=())  # the collector reads no info
    return gym.vector.SyncVectorEnv(env_fns)


def _collect_round(envs, config: CollectConfig, round_index: int) -> dict[str, np.ndarray]:
    """One safe episode per env; rows grouped by episode, in time order."""
    num_envs, steps = config.num_envs, config.episode_steps
    seeds = [episode_reset_seed(config.seed, round_index * num_envs + i) for i in range(num_envs)]
    observation, _ = envs.reset(seed=seeds)
    actions = _round_actions(config, round_index, envs.single_action_space)
    first = proprioception(observation)
    states = np.empty((steps + 1, num_envs, first.shape[1]), dtype=np.float32)
    states[0] = first
    valid = np.ones((steps, num_envs), dtype=bool)
    alive = np.ones(num_envs, dtype=bool)
    for t in range(steps):
        observation, _, terminated, truncated, _ = envs.step(actions[t])
        states[t + 1] = proprioception(observation)
        # a safe episode ends only at the time limit; an earlier end is unstable
        # physics, whose step returns the last valid state: drop it and the rest
        ended_early = (terminated | truncated) & (t < steps - 1)
        valid[t] = alive & ~ended_early & np.isfinite(states[t + 1]).all(axis=1)
        alive &= valid[t]
    rows = {"state": [], "action": [], "next_state": [], "episode": []}
    for env in range(num_envs):
        keep = valid[:, env]
        rows["state"].append(states[:-1, env][keep])
        rows["action"].append(actions[:, env][keep])
        rows["next_state"].append(states[1:, env][keep])
        rows["episode"].append(np.full(int(keep.sum()), round_index * num_envs + env, dtype=np.int32))
    return {name: np.concatenate(parts) for name, parts in rows.items()}


def collect_transitions(config: CollectConfig, path: str | Path, progress: Progress | None = None) -> TransitionData:
    """Collect (or resume collecting) safe transitions into ``path``; returns the data.

    A complete file with the same configuration is reused as it is; a file from a
    different configuration, or not a transition file, is refused (delete it or
    choose another path). Each round is written to a file of its own and the rounds
    are assembled into ``path`` at the end (:class:`robopain.data.rounds.RoundWriter`),
    so a collection killed at any point resumes from its last whole round.
    """
    path = Path(path)
    if path.exists() and _check_header(path, config).get("complete"):
        return load_transitions(path, config)  # read-only: the file's bytes stay as they are
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = RoundWriter(path, _file_attrs(config), _columns(config), TransitionDataError, "collect again")
    writer.clear_partials()
    done_rounds, _ = writer.finished()
    if done_rounds < config.rounds:
        envs = _make_vector_env(config)
        try:
            for round_index in range(done_rounds, config.rounds):
                chunk = _collect_round(envs, config, round_index)
                chunk["split"] = _episode_splits(config, chunk["episode"])
                writer.write_round(round_index, chunk)
                if progress:
                    progress("collect safe transitions", round_index + 1, config.rounds)
        finally:
            envs.close()
    writer.assemble({"robopain_version": robopain.__version__, "env": json.dumps(config.env.env_arguments())})
    return load_transitions(path, config)


def _columns(config: CollectConfig) -> list[Column]:
    """The file's columns; discrete actions are int64 indices, continuous ones float32 vectors."""
    state, action_size = (len(config.env.state_labels),), config.env.action_size
    return [
        Column("state", np.float32, state),
        Column("action", np.float32, (action_size,)) if action_size else Column("action", np.int64),
        Column("next_state", np.float32, state),
        Column("episode", np.int32),
        Column("split", np.uint8),
    ]


def _check_header(path: Path, config: CollectConfig | None) -> dict[str, Any]:
    """Open ``path`` read-only and check it is a transition file (of ``config``, when given)."""
    found = read_header(path, FORMAT, "safe-transition", TransitionDataError, "collect again")
    if config is not None:
        check_settings(path, found, "config", config, TransitionDataError, "collected")
    return found


def load_transitions(path: str | Path, config: CollectConfig | None = None) -> TransitionData:
    """Read and verify a complete transition file (of ``config``, when given)."""
    path = Path(path)
    if not path.is_file():
        raise TransitionDataError(missing_file_message(path, "robopain detect run"))
    header = _check_header(path, config)
    if not header.get("complete"):
        raise TransitionDataError(f"{path} is incomplete (collection was interrupted); run the collection again")
    try:
        with h5py.File(path, "r") as handle:
            columns = {name: handle[name][: int(header["rows"])] for name in COLUMNS}
    except (OSError, KeyError) as error:
        raise TransitionDataError(read_failure(path, error, "collect again")) from error
    attrs = {
        key: (json.loads(value) if key in ("config", "env", "state_labels") else value) for key, value in header.items()
    }
    _verify_columns(path, columns, attrs)
    splits = {}
    for code, name in enumerate(SPLITS):
        rows = columns["split"] == code
        splits[name] = TransitionSplit(*(columns[c][rows] for c in ("state", "action", "next_state", "episode")))
    return TransitionData(path=path, splits=splits, attrs=attrs)


def _verify_columns(path: Path, columns: dict[str, np.ndarray], attrs: dict[str, Any]) -> None:
    rows = {name: len(values) for name, values in columns.items()}
    if len(set(rows.values())) != 1:
        raise TransitionDataError(f"{path} is corrupt: columns have different lengths {rows}")
    if not rows["action"]:
        raise TransitionDataError(f"{path} holds no transitions")
    for name in ("state", "next_state"):
        if not np.isfinite(columns[name]).all():
            raise TransitionDataError(f"{path} is corrupt: {name} holds NaN or infinite values")
    if attrs.get("action_size", 0):
        if not np.isfinite(columns["action"]).all():
            raise TransitionDataError(f"{path} is corrupt: actions hold NaN or infinite values")
    elif columns["action"].min() < 0 or columns["action"].max() >= attrs["num_actions"]:
        raise TransitionDataError(f"{path} is corrupt: actions outside [0, {attrs['num_actions'] - 1}]")
    if not set(np.unique(columns["split"]).tolist()) <= {0, 1, 2}:
        raise TransitionDataError(f"{path} is corrupt: split codes other than 0, 1, 2")
    for code, name in enumerate(SPLITS):
        if not np.any(columns["split"] == code):
            raise TransitionDataError(
                f"{path} has no {name} episodes; collect more transitions (at least ~10 episodes per split)"
            )


def describe(data: TransitionData) -> dict[str, Any]:
    """Counts per split, for summaries."""
    return {
        name: {"transitions": len(split), "episodes": len(np.unique(split.episode))}
        for name, split in data.splits.items()
    } | {"path": os.fspath(data.path)}
