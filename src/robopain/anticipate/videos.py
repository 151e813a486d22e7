"""Self-supervised collision videos: Dodge Ball episodes labelled by the detector.

The collision anticipator (thesis chapter 4) learns from the robot's camera which
scenes end in a hit. Its labels come from the perturbation detector of chapter 3,
which sees only the robot's proprioception: every episode is scored by the
detector as it is recorded, and the detector's flags are stored beside the frames.
Contact ground truth is recorded too, in its own group, for evaluation only:
:func:`load_videos` never reads it; :func:`load_video_ground_truth` does.

Collection runs ``num_envs`` environments (one ball by default, as the thesis recorded;
``num_balls`` more for the eight-ball tasks' fear signal) with the body camera as a
Gymnasium vector env, in rounds: every round resets each env with its own seed and
records one whole episode per env (envs that finish early idle until the round's
longest episode ends). The robot is stationary (as the thesis trained) or moves at
random (held actions, for testing how the anticipator copes with a moving camera).
Round ``r`` draws everything from ``seed`` and ``r`` (the detector's Monte-Carlo
passes too): an interrupted collection resumes from the last whole round and gives
the same file.

File layout (one row per frame; an episode of T control steps has T + 1 frames, the
first from ``reset``; rows of an episode are contiguous and in time order)::

    frames        uint8   (N, H, W, 3)  the body camera (chunked, gzip-compressed)
    state         float32 (N, S)        proprioception s_t
    action        int8    (N,)          action taken after the frame (-1: last frame)
    score         float32 (N,)          detector score of the transition into the frame (0: first)
    flag          bool    (N,)          score > the detector's threshold
    episode_start int64   (E,)          first row of each episode
    episode_length int32  (E,)          frames of each episode
    episode_seed  int64   (E,)          its reset seed
    split         uint8   (E,)          0 train, 1 validation, 2 test
    ground_truth/hits             int16   (N,)  hit events that began in the step into the frame
    ground_truth/contact_impulse  float32 (N,)  ball-robot impulse in that step (N s)
    attrs: format, robopain_version, config (JSON), env (JSON), detector (fingerprint),
           detector_threshold, rounds, rows, episodes, complete
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import gymnasium as gym
import h5py
import numpy as np
import torch

import robopain
from robopain.bodies import DodgeBallBody
from robopain.data.header import check_settings, read_failure, read_header
from robopain.data.rounds import Column, RoundWriter, episode_reset_seed, missing_file_message
from robopain.data.transitions import Progress
from robopain.sim.checks import as_camera_samples
from robopain.sim.imu import proprioception
from robopain.sim.launch import BallLaunch
from robopain.sim.policies import STOP_ACTION, HeldRandom

if TYPE_CHECKING:
    from robopain.detect.detector import PerturbationDetector

FORMAT = "robopain.collision_videos/1"
SPLITS = ("train", "validation", "test")
FRAME_COLUMNS = ("frames", "state", "action", "score", "flag")
EPISODE_COLUMNS = ("episode_start", "episode_length", "episode_seed", "split")
GROUND_TRUTH_COLUMNS = ("hits", "contact_impulse")


class VideoDataError(ValueError):
    """A video file is missing, corrupt, incomplete or from another configuration or detector."""


@dataclass(frozen=True)
class VideoConfig:
    """Which videos to record."""

    videos: int = 200
    """Episodes to record (rounded up to whole rounds of ``num_envs``; the thesis: 2,800)."""
    num_envs: int = 4
    """Environments stepped together (a Gymnasium ``SyncVectorEnv``)."""
    num_balls: int = 1
    """Balls per episode (the thesis' videos: 1; the eight-ball tasks' fear anticipator: 8)."""
    policy: Literal["stationary", "random"] = "stationary"
    """The robot stands still (the thesis' training data) or drives at random."""
    max_action_hold: int = 8
    """``random``: each action is held for a uniform 1..max_action_hold control steps."""
    validation_fraction: float = 0.094
    """Fraction of episodes in the validation split (the thesis: 263 of 2,800)."""
    test_fraction: float = 0.094
    """Fraction of episodes in the test split."""
    seed: int = 20_000
    """Seed of the resets, the actions and the split (away from other stages' seeds)."""
    compression: int = 4
    """gzip level of the frames (0: uncompressed)."""
    image_size: int = 64
    """Height and width of the body camera's frames (pixels)."""
    camera_samples: int = 0
    """Multisampling samples per pixel of the body camera (``DodgeBallEnv(camera_samples=...)``):
    0 colours each pixel from its centre; 4 by how much of it the ball covers."""
    launch: BallLaunch = field(default_factory=BallLaunch)
    """How the ball is fired (:class:`robopain.sim.launch.BallLaunch`). The benchmark's launch by
    default, which is also what a file or stage record made before this setting existed was
    recorded with; the anticipation study sets its own (``robopain.study.anticipate.STUDY_LAUNCH``)."""

    def __post_init__(self) -> None:
        if self.videos < 3:
            raise ValueError(f"videos must be >= 3 (one per split at least), got {self.videos}")
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {self.num_envs}")
        if self.num_balls < 1:
            raise ValueError(f"num_balls must be >= 1 (a video needs a ball to anticipate), got {self.num_balls}")
        if self.policy not in ("stationary", "random"):
            raise ValueError(f"policy must be 'stationary' or 'random', got {self.policy!r}")
        if self.max_action_hold < 1:
            raise ValueError(f"max_action_hold must be >= 1, got {self.max_action_hold}")
        fractions = (self.validation_fraction, self.test_fraction)
        if any(not 0 < f < 1 for f in fractions) or sum(fractions) >= 1:
            raise ValueError(f"validation_fraction and test_fraction must be in (0, 1) with sum < 1, got {fractions}")
        if self.image_size < 8:
            raise ValueError(f"image_size must be >= 8 pixels, got {self.image_size}")

        as_camera_samples(self.camera_samples)
        if not 0 <= self.compression <= 9:
            raise ValueError(f"compression must be a gzip level 0..9, got {self.compression}")

    @property
    def rounds(self) -> int:
        return -(-self.videos // self.num_envs)

    @property
    def episodes(self) -> int:
        return self.rounds * self.num_envs


@dataclass(frozen=True)
class Video:
    """One recorded episode (views into the file's arrays); no ground truth."""

    index: int
    seed: int
    frames: np.ndarray  # uint8 (T+1, H, W, 3)
    state: np.ndarray  # float32 (T+1, S)
    action: np.ndarray  # int8 (T+1,), -1 on the last frame
    score: np.ndarray  # float32 (T+1,) detector score of the transition into each frame
    flag: np.ndarray  # bool (T+1,)

    def __len__(self) -> int:
        return len(self.frames)


@dataclass(frozen=True)
class VideoData:
    """A complete, verified video file, without its ground truth."""

    path: Path
    columns: dict[str, np.ndarray]
    attrs: dict[str, Any]

    def videos(self, split: str) -> list[Video]:
        """The episodes of ``split`` (train, validation or test), in recording order."""
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        code = SPLITS.index(split)
        c = self.columns
        out = []
        for index in np.flatnonzero(c["split"] == code):
            rows = slice(int(c["episode_start"][index]), int(c["episode_start"][index] + c["episode_length"][index]))
            out.append(Video(int(index), int(c["episode_seed"][index]), *(c[name][rows] for name in FRAME_COLUMNS)))
        return out

    def episode_rows(self, index: int) -> slice:
        start = int(self.columns["episode_start"][index])
        return slice(start, start + int(self.columns["episode_length"][index]))


@dataclass(frozen=True)
class VideoGroundTruth:
    """Contacts of every frame row of a video file (evaluation only)."""

    hits: np.ndarray  # int16 (N,)
    contact_impulse: np.ndarray  # float32 (N,)

    def of(self, video: Video, data: VideoData) -> tuple[np.ndarray, np.ndarray]:
        rows = data.episode_rows(video.index)
        return self.hits[rows], self.contact_impulse[rows]


def _file_attrs(config: VideoConfig, env: DodgeBallBody, detector: PerturbationDetector) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "config": json.dumps(asdict(config), sort_keys=True),
        "env": json.dumps(asdict(env), sort_keys=True),
        "detector": detector.fingerprint(),
    }


def episode_splits(config: VideoConfig) -> np.ndarray:
    """Split code (0/1/2) of every episode: a seeded permutation with exact counts."""
    total = config.episodes
    validation = max(1, round(config.validation_fraction * total))
    test = max(1, round(config.test_fraction * total))
    order = np.random.default_rng([config.seed, 1]).permutation(total)
    codes = np.zeros(total, dtype=np.uint8)
    codes[order[:validation]] = 1
    codes[order[validation : validation + test]] = 2
    return codes


def _record_round(envs, config: VideoConfig, round_index: int) -> list[dict[str, Any]]:
    """One episode per env: frames, states, actions and (separately kept) contacts."""
    num_envs = config.num_envs
    first = round_index * num_envs
    seeds = [episode_reset_seed(config.seed, first + i) for i in range(num_envs)]
    movers = [HeldRandom(envs.single_action_space, config.max_action_hold) for _ in range(num_envs)]
    rngs = [np.random.default_rng([config.seed, 0, first + i]) for i in range(num_envs)]
    observation, _ = envs.reset(seed=seeds)
    felt = proprioception(observation)
    episodes = [
        {"seed": s, "frames": [observation["image"][i]], "state": [observation["state"][i]],
         "felt": [felt[i]], "action": [], "hits": [0], "contact_impulse": [0.0]}
        for i, s in enumerate(seeds)
    ]  # fmt: skip
    alive = np.ones(num_envs, dtype=bool)
    while alive.any():
        actions = np.array(
            [movers[i](None, rngs[i]) if config.policy == "random" else STOP_ACTION for i in range(num_envs)],
            dtype=np.int64,
        )
        observation, _, terminated, truncated, info = envs.step(actions)
        felt = proprioception(observation)
        for i in np.flatnonzero(alive):
            if info["physics_unstable"][i]:
                alive[i] = False  # the returned observation is not the next one: end the video here
                continue
            episode = episodes[i]
            episode["action"].append(int(actions[i]))
            episode["frames"].append(observation["image"][i])
            episode["state"].append(observation["state"][i])
            episode["felt"].append(felt[i])
            episode["hits"].append(int(info["hits"][i]))
            episode["contact_impulse"].append(float(np.sum(info["contact_impulse"][i])))
            if terminated[i] or truncated[i]:
                alive[i] = False
    return episodes


def _score(detector: PerturbationDetector, episodes: list[dict[str, Any]], seed: int) -> None:
    """Add the detector's score and flag of every frame (proprioception and actions only).

    The Monte-Carlo passes draw from ``seed`` (torch's global generator is restored after).
    """
    trajectories = [(np.array(e.pop("felt")), np.array(e["action"], dtype=np.int64)) for e in episodes]
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        scored = detector.score_trajectories(trajectories)
    for episode, scores in zip(episodes, scored, strict=True):
        score = np.concatenate(([0.0], scores)).astype(np.float32)
        episode["score"] = score
        episode["flag"] = score > detector.threshold


def make_camera_env(env: DodgeBallBody, config: VideoConfig):
    """An env of ``env``'s body with the balls, launch and body camera ``config`` asks for."""
    return env.make_env(
        num_balls=config.num_balls,
        camera=True,
        image_size=config.image_size,
        camera_samples=config.camera_samples,
        launch=config.launch,
    )


def collect_videos(
    config: VideoConfig,
    detector: PerturbationDetector,
    path: str | Path,
    progress: Progress | None = None,
) -> VideoData:
    """Record (or resume recording) videos labelled by ``detector`` into ``path``.

    The env is the body the detector was calibrated on (its metadata) with
    ``config.num_balls`` balls and the body camera. A complete file of the same configuration and detector is
    reused; a file of another configuration or detector is refused. Each round is
    written to a file of its own and assembled into ``path`` at the end
    (:class:`robopain.data.rounds.RoundWriter`): a recording killed at any point resumes
    from its last whole round.
    """
    path = Path(path)
    if not detector.calibrated:
        raise VideoDataError("the labelling detector has no threshold (it was never calibrated): it would flag nothing")
    env = detector.env_config()
    if path.exists() and _check_header(path, config, detector).get("complete"):
        return load_videos(path, config, detector)  # read-only: the file's bytes stay as they are
    path.parent.mkdir(parents=True, exist_ok=True)
    probe = make_camera_env(env, config)
    image_shape, state_size = probe.observation_space["image"].shape, probe.observation_space["state"].shape[0]
    probe.close()
    writer = RoundWriter(
        path, _file_attrs(config, env, detector), _columns(config, image_shape, state_size), VideoDataError,
        "record again",
    )  # fmt: skip
    writer.clear_partials()
    done_rounds, totals = writer.finished()
    rows, splits = totals["rows"], episode_splits(config)
    if done_rounds < config.rounds:
        envs = gym.vector.SyncVectorEnv([lambda: make_camera_env(env, config)] * config.num_envs)
        try:
            for round_index in range(done_rounds, config.rounds):
                episodes = _record_round(envs, config, round_index)
                _score(detector, episodes, seed=config.seed * 1_000_003 + round_index)
                values = _round_columns(episodes, round_index * config.num_envs, rows, splits)
                writer.write_round(round_index, values)
                rows += len(values["frames"])
                if progress:
                    progress(f"record videos ({config.policy})", round_index + 1, config.rounds)
        finally:
            envs.close()
    writer.assemble({"robopain_version": robopain.__version__, "detector_threshold": detector.threshold})
    return load_videos(path, config, detector)


def _columns(config: VideoConfig, image_shape: tuple[int, ...], state_size: int) -> list[Column]:
    """Per-frame columns (``rows``), ground truth in its own group, and the per-episode table (``episodes``)."""
    compression = {"compression": "gzip", "compression_opts": config.compression} if config.compression else {}
    return [
        Column("frames", np.uint8, tuple(image_shape), options={"chunks": (32, *image_shape), **compression}),
        Column("state", np.float32, (state_size,)),
        Column("action", np.int8),
        Column("score", np.float32),
        Column("flag", bool),
        Column("ground_truth/hits", np.int16),
        Column("ground_truth/contact_impulse", np.float32),
        *(Column(name, dtype, counter="episodes")
          for name, dtype in zip(EPISODE_COLUMNS, (np.int64, np.int32, np.int64, np.uint8), strict=True)),
    ]  # fmt: skip


def _round_columns(episodes: list[dict[str, Any]], first: int, rows: int, splits: np.ndarray) -> dict[str, Any]:
    """A round's columns; ``first`` is its first episode's index, ``rows`` the frames recorded before it."""
    lengths = np.array([len(e["frames"]) for e in episodes], dtype=np.int32)
    return {
        "frames": np.concatenate([np.stack(e["frames"]) for e in episodes]),
        "state": np.concatenate([np.stack(e["state"]) for e in episodes]).astype(np.float32),
        "action": np.concatenate([np.append(e["action"], -1) for e in episodes]).astype(np.int8),
        "score": np.concatenate([e["score"] for e in episodes]),
        "flag": np.concatenate([e["flag"] for e in episodes]),
        "ground_truth/hits": np.concatenate([e["hits"] for e in episodes]).astype(np.int16),
        "ground_truth/contact_impulse": np.concatenate([e["contact_impulse"] for e in episodes]).astype(np.float32),
        "episode_start": rows + np.concatenate(([0], np.cumsum(lengths)[:-1])).astype(np.int64),
        "episode_length": lengths,
        "episode_seed": np.array([e["seed"] for e in episodes], dtype=np.int64),
        "split": splits[first : first + len(episodes)],
    }


def _check_header(
    path: Path, config: VideoConfig | None = None, detector: PerturbationDetector | None = None
) -> dict[str, Any]:
    """Open ``path`` read-only and check it is a video file (of ``config`` and ``detector``, when given)."""
    found = read_header(path, FORMAT, "collision-video", VideoDataError, "record again")
    if config is not None and detector is not None:
        check_settings(path, found, "config", config, VideoDataError, "recorded")
        check_settings(path, found, "env", detector.env_config(), VideoDataError, "recorded")
        fingerprint = detector.fingerprint()
        if found.get("detector") != fingerprint:
            raise VideoDataError(
                f"{path} was recorded with a different detector:\n  file:   {found.get('detector')}\n"
                f"  wanted: {fingerprint}\ndelete it or choose another path"
            )
    return found


def _open_complete(
    path: Path, config: VideoConfig | None = None, detector: PerturbationDetector | None = None
) -> dict[str, Any]:
    if not path.is_file():
        raise VideoDataError(missing_file_message(path, "robopain anticipate run"))
    header = _check_header(path, config, detector)
    if not header.get("complete"):
        raise VideoDataError(f"{path} is incomplete (recording was interrupted); run the recording again")
    return header


def load_videos(
    path: str | Path, config: VideoConfig | None = None, detector: PerturbationDetector | None = None
) -> VideoData:
    """Read and verify a complete video file (of ``config`` and ``detector``, when given).

    Reads frames, proprioception, actions, detector scores and flags - never the
    ``ground_truth`` group.
    """
    path = Path(path)
    header = _open_complete(path, config, detector)
    try:
        with h5py.File(path, "r") as handle:
            columns = {name: handle[name][:] for name in (*FRAME_COLUMNS, *EPISODE_COLUMNS)}
    except (OSError, KeyError) as error:
        raise VideoDataError(read_failure(path, error, "record again")) from error
    attrs = {key: (json.loads(value) if key in ("config", "env") else value) for key, value in header.items()}
    _verify(path, columns)
    return VideoData(path=path, columns=columns, attrs=attrs)


def load_video_ground_truth(path: str | Path) -> VideoGroundTruth:
    """The contacts of a complete video file: for evaluation, never for training."""
    path = Path(path)
    _open_complete(path)
    try:
        with h5py.File(path, "r") as handle:
            return VideoGroundTruth(*(handle[f"ground_truth/{name}"][:] for name in GROUND_TRUTH_COLUMNS))
    except (OSError, KeyError) as error:
        raise VideoDataError(read_failure(path, error, "record again")) from error


def _verify(path: Path, columns: dict[str, np.ndarray]) -> None:
    rows = {name: len(columns[name]) for name in FRAME_COLUMNS}
    if len(set(rows.values())) != 1:
        raise VideoDataError(f"{path} is corrupt: frame columns have different lengths {rows}")
    starts, lengths = columns["episode_start"], columns["episode_length"]
    if len(starts) == 0 or (lengths < 1).any() or int(starts[-1] + lengths[-1]) != rows["frames"]:
        raise VideoDataError(f"{path} is corrupt: its episode table does not cover its {rows['frames']} frames")
    if not np.array_equal(starts[1:], (starts + lengths)[:-1]):
        raise VideoDataError(f"{path} is corrupt: its episodes are not contiguous")
    if not (np.isfinite(columns["state"]).all() and np.isfinite(columns["score"]).all()):
        raise VideoDataError(f"{path} is corrupt: state or score holds NaN or infinite values")
    for code, name in enumerate(SPLITS):
        if not np.any(columns["split"] == code):
            raise VideoDataError(f"{path} has no {name} episodes; record more videos")


def describe(data: VideoData) -> dict[str, Any]:
    """Counts per split, for summaries."""
    c = data.columns
    out: dict[str, Any] = {}
    for code, name in enumerate(SPLITS):
        episodes = np.flatnonzero(c["split"] == code)
        flagged = sum(bool(c["flag"][data.episode_rows(int(e))].any()) for e in episodes)
        frames = int(c["episode_length"][episodes].sum())
        out[name] = {"videos": len(episodes), "frames": frames, "flagged videos": flagged}
    return out | {"path": os.fspath(data.path)}
