"""``robopain run``: the main job, stage by stage, into one run directory.

For now the job has one stage, ``simulate`` (Dodge Ball episodes, hit summary and
video); the perception and RL issues add theirs. The run directory holds the
resolved config (``config.json``) and one sub-directory per stage.
"""

from __future__ import annotations

import platform
from dataclasses import dataclass, field
from pathlib import Path

import robopain
from robopain.atomic import write_json_atomic
from robopain.config import as_dict
from robopain.pipeline.simulate import Progress, SimulateConfig, SimulateResult, run_simulate


@dataclass(frozen=True)
class RunConfig:
    """Configuration of the whole study; the defaults are the small embedded run."""

    simulate: SimulateConfig = field(default_factory=SimulateConfig)
    """The simulate stage."""


@dataclass(frozen=True)
class RunResult:
    out_dir: Path
    simulate: SimulateResult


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
    return RunResult(out_dir=out_dir, simulate=simulate)
