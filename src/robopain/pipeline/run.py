"""``robopain run``: the main job, stage by stage, into one run directory.

Stages so far: ``simulate`` (Dodge Ball episodes, hit summary and video),
``detect`` (safe data, dynamics models, calibrated perturbation detectors and their
evaluation; :mod:`robopain.pipeline.detect`) and ``anticipate`` (videos labelled by
that detector, the stateful and sliding-window anticipators, their evaluation and
the one-ball task; :mod:`robopain.pipeline.anticipate`) and ``rl`` (intrinsic-reward
learners on eight balls, graded with baselines and an oracle; :mod:`robopain.pipeline.rl`).
The run directory holds the resolved
config (``config.json``) and one sub-directory per stage.
"""

from __future__ import annotations

import platform
from dataclasses import dataclass, field
from pathlib import Path

import robopain
from robopain.atomic import write_json_atomic
from robopain.config import as_dict
from robopain.pipeline.anticipate import AnticipateConfig, AnticipateResult, run_anticipate
from robopain.pipeline.detect import DetectConfig, DetectResult, run_detect
from robopain.pipeline.rl import RLConfig, RLResult, run_rl
from robopain.pipeline.simulate import Progress, SimulateConfig, SimulateResult, run_simulate


@dataclass(frozen=True)
class RunConfig:
    """Configuration of the whole study; the defaults are the small embedded run."""

    simulate: SimulateConfig = field(default_factory=SimulateConfig)
    """The simulate stage."""
    detect: DetectConfig = field(default_factory=DetectConfig)
    """The perturbation-detection stages (collect, train, calibrate, evaluate)."""
    anticipate: AnticipateConfig = field(default_factory=AnticipateConfig)
    """The collision-anticipation stages (record, train, evaluate), labelled by the detect stage's detector."""
    rl: RLConfig = field(default_factory=RLConfig)
    """The intrinsic-reward RL stage (train, grade), rewarded by the detect stage's detector."""


@dataclass(frozen=True)
class RunResult:
    out_dir: Path
    simulate: SimulateResult
    detect: DetectResult
    anticipate: AnticipateResult
    rl: RLResult


def run_study(config: RunConfig, out_dir: str | Path, progress: Progress | None = None) -> RunResult:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(
        out_dir / "config.json",
        {
            "robopain_version": robopain.__version__,
            "python": platform.python_version(),
            "config": as_dict(config),
        },
    )
    simulate = run_simulate(config.simulate, out_dir / "simulate", progress)
    detect = run_detect(config.detect, out_dir / "detect", progress)
    anticipate = run_anticipate(config.anticipate, detect.out_dir / "detector.pt", out_dir / "anticipate", progress)
    rl = run_rl(config.rl, detect.out_dir / "detector.pt", out_dir / "rl", progress)
    return RunResult(out_dir=out_dir, simulate=simulate, detect=detect, anticipate=anticipate, rl=rl)
