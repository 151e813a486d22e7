"""``robopain bench rnn``: the recurrent-cell sequence benchmark (thesis chapter 2) as a study.

Into its directory: ``config.json`` (the resolved config), one folder per run of the grid
(cells x tasks x seeds, :func:`robopain.cells.benchmark.harness.run_grid`, resumable),
``results.json`` (every run's record), ``results.md`` / ``results.csv`` (the final
epoch, mean and s.d. over seeds) and the learning-curve figures.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robopain.atomic import write_json_atomic
from robopain.cells.benchmark.config import RNNBenchConfig
from robopain.cells.benchmark.harness import run_grid
from robopain.cells.benchmark.report import plot_curves, results_rows, write_tables
from robopain.config import as_dict
from robopain.parallel import Executor


@dataclass(frozen=True)
class BenchResult:
    """What a benchmark study wrote: every run's record, the table's rows and the figures."""

    out_dir: Path
    records: list[dict[str, Any]]
    rows: list[dict[str, str]]
    figures: list[Path]


def run_bench_rnn(
    config: RNNBenchConfig,
    out_dir: str | Path,
    executor: Executor = "sequential",
    address: str | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> BenchResult:
    """Train (or resume) the grid into ``out_dir`` on ``executor`` (Ray at ``address``, or a
    local instance), then write its records, tables and figures."""
    out_dir = Path(out_dir)
    write_json_atomic(out_dir / "config.json", as_dict(config))
    records = run_grid(config, out_dir, executor, address, progress)
    write_json_atomic(out_dir / "results.json", records)
    write_tables(records, out_dir)
    return BenchResult(out_dir, records, results_rows(records), plot_curves(records, out_dir))
