"""The ``anticipate`` stages: detector-labelled videos, anticipators, their evaluation (thesis ch. 4).

1. **record**: one-ball videos of the stationary robot, scored and flagged by the
   perturbation detector as they are recorded (``videos.h5``), and a smaller set of
   the robot driving at random (``moving_videos.h5``, for testing only).
2. **train**: the stateful anticipator and the sliding-window baseline on the
   detector's labels, resumably (``anticipators/<mode>.pt``).
3. **evaluate**: per-frame accuracy and ROC-AUC on the test videos and on the moving
   robot against ground truth (and against the detector's labels), the labels'
   agreement with ground truth, the one-ball task against the stationary and random
   robot, and the inference benchmark; ``evaluation.md``/``.json``, ``avoidance.csv``
   and ``figures/``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from robopain.anticipate.anticipator import (
    MODES,
    AnticipatorSpec,
    CollisionAnticipator,
    Mode,
    load_anticipator,
    save_anticipator,
)
from robopain.anticipate.evaluation import (
    AvoidanceConfig,
    grade_videos,
    label_agreement,
    run_avoidance,
    summarise_avoidance,
)
from robopain.anticipate.speed import compare_modes
from robopain.anticipate.training import AnticipationTrainConfig, predict_videos, train_anticipator
from robopain.anticipate.videos import (
    SPLITS,
    VideoConfig,
    VideoData,
    collect_videos,
    describe,
    load_video_ground_truth,
)
from robopain.atomic import write_json_atomic
from robopain.config import RUNTIME, Profiles, decides
from robopain.data.transitions import Progress
from robopain.detect.detector import PerturbationDetector
from robopain.devices import check_device_setting
from robopain.sim.launch import BallLaunch
from robopain.study.anticipate_report import write_report

#: profile -> TOML in study/profiles (None: the defaults)
THESIS_RESULT = {"per-frame test accuracy": 0.91183, "inference Hz": 66, "window inference Hz": 5}

STUDY_LAUNCH = BallLaunch(aim_from="launch_point", position_std=(0.2, 0.0, 0.0), velocity_spread=(0.0, 0.0, 0.0))
"""The study's ball launch (videos, moving videos, one-ball task): the outcome is set when
the ball is fired and shows from the first frame, as in the thesis' videos, whose
anticipator was accurate "by frame 10" (section 4.3). Every ball is aimed from the launch
point and starts off to the side by a normal 0.2 m, with no velocity offset, so a ball
fired off the robot's line flies past it. On the benchmark's own launch (``BallLaunch()``;
``--profile benchmark-launch``) the speed along the flight decides, which the body camera
sees only late in the flight (README, "Why 97 % is out of reach")."""


@dataclass(frozen=True)
class AnticipateConfig:
    """The collision-anticipation study (thesis chapter 4)."""

    videos: VideoConfig = field(default_factory=lambda: VideoConfig(launch=STUDY_LAUNCH), metadata=decides("videos"))
    """Training, validation and test videos (stationary robot), on :data:`STUDY_LAUNCH`."""
    moving_videos: VideoConfig = field(
        default_factory=lambda: VideoConfig(videos=40, policy="random", seed=21_000, launch=STUDY_LAUNCH),
        metadata=decides("videos"),
    )
    """Test videos of the robot driving at random (all of their splits are used for testing)."""
    model: AnticipatorSpec = field(default_factory=AnticipatorSpec, metadata=decides("anticipators"))
    """Architecture of both anticipators."""
    train: AnticipationTrainConfig = field(default_factory=AnticipationTrainConfig, metadata=decides("anticipators"))
    """Training of both."""
    modes: tuple[Mode, ...] = field(default=MODES, metadata=decides("anticipators"))
    """Which anticipators to train: stateful, window (the baseline)."""
    avoidance: AvoidanceConfig = field(default_factory=AvoidanceConfig, metadata=decides("anticipation"))
    """The one-ball task."""
    avoidance_modes: tuple[Mode, ...] = field(default=("stateful",), metadata=decides("anticipation"))
    """Anticipators that drive an avoidance policy in the one-ball task."""
    activation_frame: int = field(default=33, metadata=decides("anticipation"))
    """Frame of the activation-map figures (the thesis: 33)."""
    benchmark_steps: int = field(default=1000, metadata=decides("anticipation"))
    """Frames per mode of the inference benchmark."""
    device: str = field(default="auto", metadata=RUNTIME)
    """Where the anticipators train (:mod:`robopain.devices`: ``auto``, CUDA when present;
    ``cpu``, ``cuda``, ``cuda:N``); they are graded and benchmarked on the CPU."""

    def __post_init__(self) -> None:
        check_device_setting(self.device)
        if self.moving_videos.policy != "random":
            raise ValueError("moving_videos.policy must be 'random' (they test the moving robot)")
        if not self.modes or any(m not in MODES for m in self.modes):
            raise ValueError(f"modes must be a non-empty subset of {MODES}, got {self.modes}")
        if any(m not in self.modes for m in self.avoidance_modes):
            raise ValueError(f"avoidance_modes {self.avoidance_modes} must be among the trained modes {self.modes}")
        sizes = {self.videos.image_size, self.moving_videos.image_size, self.model.image_size}
        if len(sizes) > 1:
            raise ValueError(
                f"videos.image_size, moving_videos.image_size and model.image_size must agree, got {sorted(sizes)}"
            )
        for name, reason in (("camera_samples", "one camera"), ("launch", "one world")):
            ours, moving = getattr(self.videos, name), getattr(self.moving_videos, name)
            if ours != moving:
                raise ValueError(
                    f"videos.{name} and moving_videos.{name} must agree ({reason}), got {ours} and {moving}"
                )
        if self.activation_frame < 0 or self.benchmark_steps < 1:
            raise ValueError("activation_frame must be >= 0 and benchmark_steps >= 1")


@dataclass
class AnticipateResult:
    out_dir: Path
    summary: dict[str, Any]


ANTICIPATE_PROFILES = Profiles(
    AnticipateConfig,
    {
        "default": None,
        "paper": "anticipate-paper.toml",
        "benchmark-launch": "anticipate-benchmark-launch.toml",
        "fear-thesis": "anticipate-fear-thesis.toml",
        "fear-tracking": "anticipate-fear-tracking.toml",
    },
)
"""The anticipation study's profiles (``study/profiles``); None: the defaults."""


def _source(data: VideoData) -> str:
    """What an anticipator was trained on: the video file's configuration and detector."""
    return json.dumps({"config": data.attrs["config"], "detector": data.attrs["detector"]}, sort_keys=True)


def _train_or_reuse(
    config: AnticipateConfig, mode: Mode, data: VideoData, path: Path, progress: Progress | None
) -> tuple[CollisionAnticipator, dict[str, Any]]:
    wanted = {"spec": asdict(config.model), "train": asdict(config.train), "source": _source(data)}
    if path.is_file():
        try:
            model, info = load_anticipator(path)
        except ValueError:
            model, info = None, {}  # damaged checkpoint: train again
        if model is not None and all(json.dumps(info.get(k)) == json.dumps(v) for k, v in wanted.items()):
            return model, info
    trained = train_anticipator(
        data.videos("train"), data.videos("validation"), config.model, mode, config.train, progress, config.device
    )
    info = trained.info(config.train) | wanted
    save_anticipator(trained.model, path, info)
    return trained.model, info


def record_videos(
    config: AnticipateConfig, detector: PerturbationDetector, out_dir: Path, progress: Progress | None = None
) -> tuple[VideoData, VideoData]:
    """The stationary robot's videos (``videos.h5``) and the moving robot's (``moving_videos.h5``),
    labelled by ``detector``; complete files of the same settings are reused."""
    data = collect_videos(config.videos, detector, out_dir / "videos.h5", progress)
    moving = collect_videos(config.moving_videos, detector, out_dir / "moving_videos.h5", progress)
    return data, moving


def train_anticipators(
    config: AnticipateConfig, data: VideoData, out_dir: Path, progress: Progress | None = None
) -> tuple[dict[Mode, CollisionAnticipator], dict[Mode, dict[str, Any]]]:
    """Train (or reuse) one anticipator per mode into ``anticipators/<mode>.pt``; models and their infos."""
    models, infos = {}, {}
    for mode in config.modes:
        models[mode], infos[mode] = _train_or_reuse(
            config, mode, data, out_dir / "anticipators" / f"{mode}.pt", progress
        )
    return models, infos


def run_anticipate(
    config: AnticipateConfig, detector_path: str | Path, out_dir: str | Path, progress: Progress | None = None
) -> AnticipateResult:
    """Run every stage into ``out_dir`` with the detector at ``detector_path`` (resuming what is done)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    detector = PerturbationDetector.load(detector_path)
    data, moving = record_videos(config, detector, out_dir, progress)
    models, infos = train_anticipators(config, data, out_dir, progress)

    # grading: from here on, ground truth
    horizon = config.train.horizon
    truth, moving_truth = load_video_ground_truth(data.path), load_video_ground_truth(moving.path)
    test = data.videos("test")
    moving_videos = [v for split in SPLITS for v in moving.videos(split)]
    grades, predictions = {}, {}
    for mode, model in models.items():
        predictions[mode] = predict_videos(model, test)
        grades[mode] = {
            "test": grade_videos(predictions[mode], test, data, truth, horizon),
            "moving": grade_videos(predict_videos(model, moving_videos), moving_videos, moving, moving_truth, horizon),
        }
    agreement = {split: label_agreement(data.videos(split), data, truth, horizon) for split in SPLITS}
    agreement["moving"] = label_agreement(moving_videos, moving, moving_truth, horizon)
    avoidance = run_avoidance(
        config.avoidance,
        detector.env_config(),
        {m: models[m] for m in config.avoidance_modes},
        progress,
        config.videos,
    )
    reference = models.get("stateful") or next(iter(models.values()))
    benchmark = compare_modes(model=reference, window=config.train.window, steps=config.benchmark_steps, threads=1)
    summary = {
        "config": asdict(config),
        "detector": str(detector_path),
        "data": describe(data),
        "moving data": describe(moving),
        "label agreement": agreement,
        "models": {m: {**models[m].describe(), **{k: infos[m][k] for k in ("best_epoch", "seconds")}} for m in models},
        "histories": {m: infos[m]["history"] for m in models},
        "grades": grades,
        "avoidance": summarise_avoidance(avoidance),
        "avoidance hits": {name: table.tolist() for name, table in avoidance.hits.items()},
        "benchmark": benchmark,
        "thesis": THESIS_RESULT,
    }
    write_json_atomic(out_dir / "evaluation.json", summary)
    result = AnticipateResult(out_dir, summary)
    write_report(result, data, truth, models, predictions)
    return result
