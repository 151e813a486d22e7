"""Sweeps of the whole study (``study = "run"``): each trial runs the stage ``until`` and
those it depends on; the stages no trial changes run once, in ``base/``, and each trial
starts as a hard-linked copy of it."""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from robopain.config import as_json_data
from robopain.study.report import selected_rows
from robopain.study.run import RUN_PROFILES, RunConfig, needed_for, run_study, study_stages
from robopain.study.stages import clear, dependents
from robopain.study.sweep import SweepConfig, SweptStudy, read_json_file


def touched_stages(base: RunConfig, config: RunConfig) -> set[str]:
    """The study's stages whose settings differ between two run configs."""
    pairs = zip(study_stages(base), study_stages(config), strict=True)
    return {old.name for old, new in pairs if as_json_data(old.config) != as_json_data(new.config)}


def run_metrics(run_dir: Path) -> dict[str, Any]:
    """One row of a study run's headline numbers (the parts it has run)."""
    row: dict[str, Any] = {}
    detect = read_json_file(run_dir / "detect" / "evaluation.json")
    if detect:
        for graded in selected_rows(detect):  # the handed-on detector, with our threshold (no ground truth)
            if graded["threshold rule"].startswith("ours"):
                keys = ("FP", "FN", "hits", "AUROC", "trajectory AUROC", "validation loss")
                row |= {key: graded[key] for key in keys}
    anticipate = read_json_file(run_dir / "anticipate" / "evaluation.json")
    if anticipate:
        for mode, grades in anticipate["grades"].items():
            row[f"{mode} accuracy"] = grades["test"]["ground truth"]["accuracy"]
    rl = read_json_file(run_dir / "rl" / "evaluation.json")
    if rl:
        row |= {f"hits {name}": figures["hits"] for name, figures in rl["agents"].items()}
    return row


def _link_copy(source: Path, target: Path) -> None:
    """``source``'s tree at ``target``, files hard-linked where the filesystem allows."""

    def link(src: str, dst: str) -> None:
        try:
            os.link(src, dst)
        except OSError:
            shutil.copy2(src, dst)

    shutil.copytree(source, target, copy_function=link, ignore=shutil.ignore_patterns(".lock"))  # a lock each


def check_until(sweep: SweepConfig) -> None:
    needed_for(sweep.until)  # raises ConfigError for a stage the study does not have


def prepare_base(sweep: SweepConfig, base: RunConfig, configs: list[RunConfig], out_dir: Path) -> None:
    """Run once, in ``out_dir/base``, the stages the trials need (``until`` and what it
    depends on) that no trial's settings change, directly or through a stage it depends on."""
    touched = set().union(*(touched_stages(base, config) for config in configs))
    shared = needed_for(sweep.until) - dependents(study_stages(base), touched)
    if shared:
        run_study(base, out_dir / "base", only=shared)


def run_trial(sweep: SweepConfig, base: RunConfig, config: RunConfig, trial_dir: Path, out_dir: Path) -> list[dict]:
    """The trial's run in ``trial_dir/run`` (first a copy of ``base/`` less the stages the
    trial changes), up to ``sweep.until``; one row of its headline numbers."""
    if not (trial_dir / "run").exists() and (out_dir / "base").is_dir():
        partial = trial_dir / ".partial"
        shutil.rmtree(partial, ignore_errors=True)  # a copy interrupted before
        _link_copy(out_dir / "base", partial)
        stages = study_stages(config)
        redo = dependents(stages, touched_stages(base, config))
        for stage in stages:
            if stage.name in redo:
                clear(stage, partial)
        partial.rename(trial_dir / "run")
    run_study(config, trial_dir / "run", only=needed_for(sweep.until))
    return [run_metrics(trial_dir / "run")]


RUN_SWEEP = SweptStudy(
    name="run",
    profiles=RUN_PROFILES,
    run_trial=run_trial,
    prepare=prepare_base,
    check=check_until,
)
"""The whole study, as a sweep sees it."""
