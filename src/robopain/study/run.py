"""``robopain run``: the whole Dodge Ball study, stage by stage, into one run directory.

The stages (:func:`study_stages`), each cached by a hash of its config and inputs
(:mod:`robopain.study.stages`):

=================  =======================================================  =======================================
stage              what it does                                             writes (in the run directory)
=================  =======================================================  =======================================
``simulate``       ground-truth hits of fixed policies, a video, the scene  ``simulate/``
``safe_data``      safe transitions (no balls, random actions)              ``detect/safe_transitions.h5``
``dynamics``       the dynamics models                                      ``detect/models/``
``detector``       noise model, threshold from safe data, graded detectors  ``detect/detector.pt``, tables, figures
``videos``         one-ball videos labelled by that detector                ``anticipate/*videos.h5``
``anticipators``   the stateful and sliding-window anticipators             ``anticipate/anticipators/``
``anticipation``   their evaluation, the one-ball task, the benchmark       ``anticipate/evaluation.*``, figures
``rl_train``       intrinsic-reward learners on eight balls                 ``rl/learners/``
``rl_evaluation``  the learners, six baselines, the weave, the oracle       ``rl/evaluation.*``, figures
``report``         the report; every training curve as CSV + TensorBoard    ``report.*``, ``metrics/``
=================  =======================================================  =======================================

The run directory also holds ``config.json`` (the resolved config, the seeds, the
package and dependency versions and the git revision) and ``stages/`` (one record
per stage, see :mod:`robopain.study.stages`).
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robopain.atomic import write_json_atomic
from robopain.config import ConfigError, Profiles, as_json_data, stage_settings
from robopain.data.transitions import collect_transitions
from robopain.detect.detector import PerturbationDetector
from robopain.provenance import provenance, seeds
from robopain.study.anticipate import AnticipateConfig, record_videos, run_anticipate, train_anticipators
from robopain.study.detect import DetectConfig, run_detect, train_models
from robopain.study.metrics import export_training_metrics
from robopain.study.report import write_study_report
from robopain.study.rl import RLConfig, run_rl, train_learner
from robopain.study.simulate import Progress, SimulateConfig, run_simulate
from robopain.study.stages import Announce, Stage, StageOutcome, ancestors, run_stages


@dataclass(frozen=True)
class RunConfig:
    """Configuration of the whole study; the defaults are the small embedded run."""

    simulate: SimulateConfig = field(default_factory=SimulateConfig)
    """The simulate stage."""
    detect: DetectConfig = field(default_factory=DetectConfig)
    """The perturbation-detection stages (safe data, dynamics, detector)."""
    anticipate: AnticipateConfig = field(default_factory=AnticipateConfig)
    """The collision-anticipation stages (videos, anticipators, anticipation), labelled by the detector."""
    rl: RLConfig = field(default_factory=RLConfig)
    """The intrinsic-reward RL stages (rl_train, rl_evaluation), rewarded by the detector."""


RUN_PROFILES = Profiles(
    RunConfig,
    {
        "small": None,
        "paper": {
            "simulate": "simulate-paper.toml",
            "detect": "detect-paper.toml",
            "anticipate": "anticipate-paper.toml",
            "rl": "rl-paper.toml",
        },
    },
)
"""``small``: the embedded defaults (minutes); ``paper``: every section's thesis protocol (CPU-days)."""


DETECTOR = "detect/detector.pt"
VIDEOS = "anticipate/videos.h5"
MOVING_VIDEOS = "anticipate/moving_videos.h5"


def study_stages(config: RunConfig, progress: Progress | None = None) -> list[Stage]:
    """The study's stages, in order, for ``config``."""
    detect, anticipate, rl = config.detect, config.anticipate, config.rl

    def simulate(run_dir: Path) -> None:
        run_simulate(config.simulate, run_dir / "simulate", progress)

    def safe_data(run_dir: Path) -> None:
        collect_transitions(detect.collect, run_dir / "detect" / "safe_transitions.h5", progress)

    def dynamics(run_dir: Path) -> None:
        data = collect_transitions(detect.collect, run_dir / "detect" / "safe_transitions.h5")
        train_models(detect, data, run_dir / "detect", progress)

    def detector(run_dir: Path) -> None:
        run_detect(detect, run_dir / "detect", progress)  # reuses the safe data and the models

    def videos(run_dir: Path) -> None:
        record_videos(anticipate, PerturbationDetector.load(run_dir / DETECTOR), run_dir / "anticipate", progress)

    def anticipators(run_dir: Path) -> None:
        data, _ = record_videos(anticipate, PerturbationDetector.load(run_dir / DETECTOR), run_dir / "anticipate")
        train_anticipators(anticipate, data, run_dir / "anticipate", progress)

    def anticipation(run_dir: Path) -> None:
        run_anticipate(anticipate, run_dir / DETECTOR, run_dir / "anticipate", progress)  # reuses videos, models

    def rl_train(run_dir: Path) -> None:
        rewarding = PerturbationDetector.load(run_dir / DETECTOR)
        for name in rl.learners:
            train_learner(rl, name, rewarding, run_dir / "rl" / "learners" / name, progress)

    def rl_evaluation(run_dir: Path) -> None:
        run_rl(rl, run_dir / DETECTOR, run_dir / "rl", progress, train=False)

    def report(run_dir: Path) -> None:
        export_training_metrics(run_dir)
        write_study_report(run_dir, STAGE_NAMES)

    def settings(stage: str) -> dict[str, Any]:
        """What decides ``stage``, from its study's fields (robopain.config.decides); how it runs stays out."""
        study = {"simulate": config.simulate, "safe_data": detect, "dynamics": detect, "detector": detect,
                 "videos": anticipate, "anticipators": anticipate, "anticipation": anticipate,
                 "rl_train": rl, "rl_evaluation": rl}[stage]  # fmt: skip
        return stage_settings(study, stage)

    detect_outputs = ("detect/detectors", DETECTOR, "detect/evaluation.json", "detect/evaluation.md")
    return [
        Stage(
            "simulate", "ground-truth hits of fixed policies, video", simulate, settings("simulate"), (), ("simulate",)
        ),
        Stage(
            "safe_data", "safe transitions", safe_data, settings("safe_data"), (), ("detect/safe_transitions.h5",)
        ),
        Stage(
            "dynamics", "dynamics models", dynamics, settings("dynamics"),
            ("detect/safe_transitions.h5",), ("detect/models",), ("safe_data",),
        ),
        Stage(
            "detector", "calibrate and grade the perturbation detectors", detector,
            settings("detector"),
            ("detect/safe_transitions.h5", "detect/models"),
            (*detect_outputs, "detect/evaluation.csv", "detect/figures"), ("safe_data", "dynamics"),
        ),
        Stage(
            "videos", "detector-labelled one-ball videos", videos,
            settings("videos"),
            (DETECTOR,), (VIDEOS, MOVING_VIDEOS), ("detector",),
        ),
        Stage(
            "anticipators", "train the collision anticipators", anticipators,
            settings("anticipators"),
            (VIDEOS,), ("anticipate/anticipators",), ("videos",),
        ),
        Stage(
            "anticipation", "grade the anticipators, the one-ball task, inference benchmark", anticipation,
            settings("anticipation"),
            (DETECTOR, VIDEOS, MOVING_VIDEOS, "anticipate/anticipators"),
            ("anticipate/evaluation.json", "anticipate/evaluation.md", "anticipate/avoidance.csv",
             "anticipate/figures"),
            ("anticipators",),
        ),
        Stage(
            "rl_train", "intrinsic-reward learners on eight balls", rl_train, settings("rl_train"),
            (DETECTOR,), ("rl/learners",), ("detector",),
        ),
        Stage(
            "rl_evaluation", "grade learners, baselines and the oracle", rl_evaluation, settings("rl_evaluation"),
            (DETECTOR, "rl/learners"), ("rl/evaluation.json", "rl/evaluation.md", "rl/evaluation.csv", "rl/figures"),
            ("rl_train",),
        ),
        Stage(
            "report", "the study's report", report, None,
            ("simulate", "detect/models", "detect/evaluation.json", "detect/figures", "anticipate/evaluation.json",
             "anticipate/figures", "rl/learners", "rl/evaluation.json", "rl/figures"),
            ("report.md", "report.html", "metrics"), ("simulate", "detector", "anticipation", "rl_evaluation"),
        ),
    ]  # fmt: skip


STAGE_NAMES = tuple(stage.name for stage in study_stages(RunConfig()))


def needed_for(name: str) -> set[str]:
    """Stage ``name`` and every stage it depends on, directly or not."""
    stages = {stage.name: stage for stage in study_stages(RunConfig())}
    if name not in stages:
        raise ConfigError(f"no stage {name!r}; the stages are {', '.join(STAGE_NAMES)}")
    return {name} | ancestors(stages[name], stages)


def run_config_record(config: RunConfig) -> dict[str, Any]:
    """``config.json``: the resolved config, its seeds and what code ran it."""
    data = as_json_data(config)
    return {"config": data, "seeds": seeds(data), "provenance": provenance()}


def run_study(
    config: RunConfig,
    out_dir: str | Path,
    progress: Progress | None = None,
    force: tuple[str, ...] = (),
    announce: Announce | None = None,
    only: Collection[str] | None = None,
) -> list[StageOutcome]:
    """Run every stage of the study into ``out_dir`` (finished ones are skipped; ``force``
    redoes the named stages and those depending on them; ``only``: just these stages,
    with every stage they depend on among them, e.g. :func:`needed_for`)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stages = study_stages(config, progress)
    if only is not None:
        unknown = sorted(set(only) - set(STAGE_NAMES))
        if unknown:
            raise ConfigError(f"no stage {unknown[0]!r}; the stages are {', '.join(STAGE_NAMES)}")
        stages = [stage for stage in stages if stage.name in only]
    record = run_config_record(config)
    return run_stages(stages, out_dir, force, announce, note=record["provenance"],
                      before=lambda: write_json_atomic(out_dir / "config.json", record))  # fmt: skip
