"""Sweeps of the recurrent-cell sequence benchmark (``study = "bench-rnn"``): each trial
trains its grid of cells x tasks x seeds in ``trials/<id>/runs``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from robopain.cells.benchmark.config import BENCH_PROFILES, RNNBenchConfig
from robopain.cells.benchmark.harness import final_metrics, run_grid
from robopain.study.sweep import SweepConfig, SweptStudy


def bench_rows(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (task, cell): the mean and s.d. over seeds of each metric's last epoch."""
    rows = []
    for (task, cell), metrics in final_metrics(records).items():
        row: dict[str, Any] = {"task": task, "cell": cell}
        for name, (mean, sd) in metrics.items():
            row |= {name: mean, f"{name} sd": sd}
        rows.append(row)
    return rows


def run_trial(
    sweep: SweepConfig, base: RNNBenchConfig, config: RNNBenchConfig, trial_dir: Path, out_dir: Path
) -> list[dict[str, Any]]:
    """Train (or resume) the trial's grid; a row per (task, cell)."""
    return bench_rows(run_grid(config, trial_dir / "runs"))


BENCH_SWEEP = SweptStudy(name="bench-rnn", profiles=BENCH_PROFILES, run_trial=run_trial)
"""The sequence benchmark, as a sweep sees it."""
