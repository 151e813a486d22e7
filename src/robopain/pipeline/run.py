"""``robopain run``: the main job, stage by stage, into one run directory.

Stages so far: ``simulate`` (Dodge Ball episodes, hit summary and video) and
``detect`` (safe data, dynamics models, calibrated perturbation detectors and their
evaluation; :mod:`robopain.pipeline.detect`). The run directory holds the resolved
config (``config.json``) and one sub-directory per stage.
"""

from __future__ import annotations

import platform
from dataclasses import dataclass, field
from pathlib import Path

import robopain
from robopain.atomic import write_json_atomic
from robopain.config import as_dict
from robopain.pipeline.detect import DetectConfig, DetectResult, run_detect
from robopain.pipeline.simulate import Progress, SimulateConfig, SimulateResult, run_simulate


@dataclass(frozen=True)
class RunConfig:
    """Configuration of the whole study; the defaults are the small embedded run."""

    simulate: SimulateConfig = field(default_factory=SimulateConfig)
    """The simulate stage."""
    detect: DetectConfig = field(default_factory=DetectConfig)
    """The perturbation-detection stages (collect, train, calibrate, evaluate)."""


@dataclass(frozen=True)
class RunResult:
    out_dir: Path
    simulate: SimulateResult
    detect: DetectResult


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
    return RunResult(out_dir=out_dir, simulate=simulate, detect=detect)
