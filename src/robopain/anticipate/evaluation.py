"""Grading the collision anticipator against ground truth, and the one-ball task (thesis 4.4).

Ground truth enters here only, and only to grade:

* **frames**: the ground-truth label of frame ``t`` is a hit starting at a later frame
  (within the same horizon as the training labels); per-frame accuracy
  (``P > 0.5``), ROC-AUC, and accuracy as a function of the frame index; the same
  against the detector's labels, and how often the two labels agree.
* **one-ball task**: the avoidance policy of section 4.4 - from frame
  ``start_frame`` on, when ``P(collision) > threshold``, drive at full speed in a
  direction drawn at random (once per episode); otherwise stop (or, with
  ``commit``, keep driving once triggered). Hits are counted
  over ``seeds`` x ``simulations`` seeded one-ball episodes, the same episodes for
  every policy, against the stationary and the uniformly random robot - and against
  driving away at full speed from the first frame, which dodges every ball it can
  but moves in every episode (the anticipator should move only when a ball comes).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from robopain.anticipate.anticipator import CollisionAnticipator, StreamingAnticipator, future_collision_labels
from robopain.anticipate.training import detector_labels
from robopain.anticipate.videos import Video, VideoConfig, VideoData, VideoGroundTruth, make_camera_env
from robopain.bodies import DodgeBallBody
from robopain.detect.evaluation import auroc
from robopain.sim.dodgeball import ACTION_NAMES
from robopain.sim.episodes import episode_seed, run_episode
from robopain.sim.policies import STOP_ACTION, make_policy

#: Fixed policies beside the anticipators: the thesis' stationary and random robot, and
#: driving away at full speed from the start (dodging blindly, in every episode).
BASELINES = {"stationary": "stationary", "random": "random", "full right": "0", "full left": "4"}
DODGE_ACTIONS = (ACTION_NAMES.index("full right"), ACTION_NAMES.index("full left"))


def ground_truth_labels(video: Video, data: VideoData, truth: VideoGroundTruth, horizon: int | None) -> np.ndarray:
    """bool ``(T,)``: a ground-truth hit starts at a later frame (within ``horizon``)."""
    hits, _ = truth.of(video, data)
    return future_collision_labels(hits > 0, horizon)


def frame_metrics(probabilities: list[np.ndarray], labels: list[np.ndarray]) -> dict[str, float]:
    """Per-frame accuracy (P > 0.5) and ROC-AUC over all frames of all videos."""
    p, y = np.concatenate(probabilities), np.concatenate(labels).astype(bool)
    return {
        "frames": int(len(y)),
        "positive fraction": float(y.mean()),
        "accuracy": float(np.mean((p > 0.5) == y)),
        "auroc": auroc(p, y),
    }


def accuracy_by_frame(probabilities: list[np.ndarray], labels: list[np.ndarray]) -> dict[str, list[float]]:
    """Accuracy at each frame index over the videos that reach it (``frame``, ``accuracy``, ``videos``)."""
    length = max(len(p) for p in probabilities)
    correct, count = np.zeros(length), np.zeros(length)
    for p, y in zip(probabilities, labels, strict=True):
        correct[: len(p)] += (p > 0.5) == y
        count[: len(p)] += 1
    return {"frame": list(range(length)), "accuracy": (correct / count).tolist(), "videos": count.tolist()}


def label_agreement(
    videos: list[Video], data: VideoData, truth: VideoGroundTruth, horizon: int | None
) -> dict[str, float]:
    """How often the detector's labels agree with ground truth, per frame and per video."""
    detector = [detector_labels(v, horizon) for v in videos]
    actual = [ground_truth_labels(v, data, truth, horizon) for v in videos]
    flagged = np.array([v.flag.any() for v in videos])
    hit = np.array([truth.of(v, data)[0].any() for v in videos])
    return {
        "videos": len(videos),
        "frame agreement": float(np.mean(np.concatenate(detector) == np.concatenate(actual))),
        "video agreement": float(np.mean(flagged == hit)),
        "missed hit videos": int(np.sum(hit & ~flagged)),
        "false alarm videos": int(np.sum(flagged & ~hit)),
    }


def grade_videos(
    probabilities: list[np.ndarray],
    videos: list[Video],
    data: VideoData,
    truth: VideoGroundTruth,
    horizon: int | None,
) -> dict[str, Any]:
    """Frame metrics of predictions against ground truth and against the detector's labels."""
    actual = [ground_truth_labels(v, data, truth, horizon) for v in videos]
    return {
        "ground truth": frame_metrics(probabilities, actual),
        "detector labels": frame_metrics(probabilities, [detector_labels(v, horizon) for v in videos]),
        "by frame": accuracy_by_frame(probabilities, actual),
    }


SEED_STRIDE = 1000
"""Reset seeds between one seed's first episode and the next seed's (the most simulations a
seed can have; fixed, so that a seed's episodes do not change with ``simulations``)."""


@dataclass(frozen=True)
class AvoidanceConfig:
    """The one-ball avoidance evaluation (thesis 4.4)."""

    seeds: int = 10
    """Independent seeds (each its own episodes and random choices)."""
    simulations: int = 20
    """One-ball episodes per seed (the paper profile: 50)."""
    start_frame: int = 10
    """The policy may move from this frame on (the thesis: after frame 10)."""
    threshold: float = 0.5
    """Move when P(collision) exceeds this."""
    commit: bool = False
    """False (the thesis, as we read it): drive while P(collision) > threshold, stop when it
    falls. True: once triggered, keep driving away until the episode ends."""
    seed: int = 30_000
    """Seed of the first episode (away from the training videos' seeds)."""

    def __post_init__(self) -> None:
        if self.seeds < 1 or self.simulations < 1:
            raise ValueError(f"seeds and simulations must be >= 1, got {self.seeds} and {self.simulations}")
        if self.simulations > SEED_STRIDE:
            raise ValueError(
                f"simulations must be <= {SEED_STRIDE} (the seeds' episodes would overlap), got {self.simulations}"
            )
        if self.start_frame < 0:
            raise ValueError(f"start_frame must be >= 0, got {self.start_frame}")
        if not 0 < self.threshold < 1:
            raise ValueError(f"threshold must be in (0, 1), got {self.threshold}")

    def episode_seed(self, seed_index: int, simulation: int) -> int:
        return episode_seed(self.seed, seed_index, simulation, stride=SEED_STRIDE)


class AvoidancePolicy:
    """Section 4.4's policy over a streaming anticipator (``reset()`` at each episode)."""

    def __init__(
        self, anticipator: CollisionAnticipator, start_frame: int = 10, threshold: float = 0.5, commit: bool = False
    ) -> None:
        self.stream = StreamingAnticipator(anticipator)
        self.start_frame, self.threshold, self.commit = start_frame, threshold, commit
        self.reset()

    def reset(self) -> None:
        self.stream.reset()
        self.frame, self.direction = 0, None

    def __call__(self, observation: dict[str, np.ndarray], rng: np.random.Generator) -> int:
        probability = self.stream.step(observation["image"])
        frame, self.frame = self.frame, self.frame + 1
        if frame >= self.start_frame and probability > self.threshold:
            if self.direction is None:
                self.direction = int(rng.choice(DODGE_ACTIONS))
            return self.direction
        if self.commit and self.direction is not None:
            return self.direction
        return STOP_ACTION


@dataclass
class AvoidanceResult:
    """Hits of every episode, ``int (seeds, simulations)`` per policy, and for the
    anticipators whether the robot moved (dodged) in the episode."""

    hits: dict[str, np.ndarray]
    moved: dict[str, np.ndarray]


def run_avoidance(
    config: AvoidanceConfig,
    env_config: DodgeBallBody,
    anticipators: dict[str, CollisionAnticipator],
    progress=None,
    camera: VideoConfig | None = None,
) -> AvoidanceResult:
    """The baselines and one avoidance policy per named anticipator over the same episodes,
    seen through the body camera of ``camera`` (the anticipators' videos; default
    ``VideoConfig()``)."""
    env = make_camera_env(env_config, camera or VideoConfig())
    policies: dict[str, Any] = {name: make_policy(policy) for name, policy in BASELINES.items()}
    for name, model in anticipators.items():
        policies[name] = AvoidancePolicy(model, config.start_frame, config.threshold, config.commit)
    shape = (config.seeds, config.simulations)
    result = AvoidanceResult({name: np.zeros(shape, dtype=np.int64) for name in policies}, {})
    try:
        for name, policy in policies.items():
            learned = isinstance(policy, AvoidancePolicy)
            if learned:
                result.moved[name] = np.zeros(shape, dtype=bool)
            for s in range(config.seeds):
                for k in range(config.simulations):
                    if learned:
                        policy.reset()
                    result.hits[name][s, k] = run_episode(env, policy, config.episode_seed(s, k)).hits
                    if learned:
                        result.moved[name][s, k] = policy.direction is not None
                if progress:
                    progress(f"one-ball task ({name})", s + 1, config.seeds)
    finally:
        env.close()
    return result


def summarise_avoidance(result: AvoidanceResult) -> list[dict[str, Any]]:
    """Table rows: hits per simulation (mean and s.d. over seeds), episodes hit, change vs
    stationary, the ratio to the best blind policy (the fewest hits of the policies that
    do not look: the constant actions and random), and how often an anticipator made the
    robot dodge."""
    hits = result.hits
    stationary = hits["stationary"].mean() if "stationary" in hits else np.nan
    blind = [table.mean() for name, table in hits.items() if name not in result.moved]
    best_blind = min(blind) if blind else np.nan
    rows = []
    for name, table in hits.items():
        per_seed = table.mean(axis=1)
        rows.append(
            {
                "policy": name,
                "episodes": int(table.size),
                "hits": int(table.sum()),
                "hits per simulation": float(per_seed.mean()),
                "s.d. over seeds": float(per_seed.std(ddof=1)) if len(per_seed) > 1 else 0.0,
                "episodes hit %": float(100 * np.mean(table > 0)),
                "reduction vs stationary %": float(100 * (1 - table.mean() / stationary)) if stationary else np.nan,
                "x best blind policy": float(table.mean() / best_blind) if best_blind else np.nan,
                "episodes dodged %": float(100 * result.moved[name].mean()) if name in result.moved else np.nan,
            }
        )
    return rows
