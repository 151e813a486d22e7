"""Tables and figures of the sequence benchmark (like thesis figures 2.2-2.17)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.ticker import MaxNLocator

from robopain.atomic import write_text_atomic
from robopain.cells.benchmark.harness import final_metrics, group_runs
from robopain.plotting import save_figure, subplots
from robopain.tables import csv_records, markdown_records

METRIC_TITLES = {
    "train_loss": "training loss",
    "validation_loss": "validation loss",
    "train_accuracy": "training accuracy",
    "validation_accuracy": "validation accuracy",
}


def results_rows(records: list[dict[str, Any]]) -> list[dict[str, str]]:
    rows = []
    groups = group_runs(records)
    for (task, cell), metrics in final_metrics(records).items():
        runs = groups[(task, cell)]
        diverged = sum(run["diverged_at_epoch"] is not None for run in runs)
        row = {"task": task, "cell": cell, "seeds": str(len(runs)), "diverged": str(diverged)}
        for name, (mean, std) in metrics.items():
            row[name] = f"{mean:.4g} ± {std:.2g}"
        rows.append(row)
    return rows


def write_tables(records: list[dict[str, Any]], out_dir: Path) -> tuple[Path, Path]:
    """``results.md`` and ``results.csv``: final-epoch mean ± std over seeds per cell and task."""
    rows = results_rows(records)
    columns = ["task", "cell", "seeds", "diverged", *METRIC_TITLES]
    markdown = write_text_atomic(out_dir / "results.md", "\n".join(markdown_records(columns, rows)) + "\n")
    return markdown, write_text_atomic(out_dir / "results.csv", csv_records(columns, rows))


def plot_curves(records: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """One PNG per task and metric: the mean over seeds per cell, with a band of two
    standard deviations, against the epoch."""
    figures_dir = out_dir / "figures"
    written = []
    for task in dict.fromkeys(r["task"] for r in records):
        task_records = [r for r in records if r["task"] == task]
        for metric, title in METRIC_TITLES.items():
            if metric not in task_records[0]["history"]:
                continue
            figure, axis = subplots(figsize=(7, 4.5))
            for cell in dict.fromkeys(r["cell"] for r in task_records):
                curves = np.array(
                    [
                        [np.nan if v is None else v for v in r["history"][metric]]
                        for r in task_records
                        if r["cell"] == cell
                    ],
                    dtype=float,
                )
                if np.isnan(curves).all():
                    continue  # every seed diverged: nothing to draw
                epochs = np.arange(1, curves.shape[1] + 1)
                mean, std = np.nanmean(curves, axis=0), np.nanstd(curves, axis=0)
                (line,) = axis.plot(epochs, mean, label=cell)
                axis.fill_between(epochs, mean - 2 * std, mean + 2 * std, color=line.get_color(), alpha=0.15)
            axis.set(xlabel="epoch", ylabel=title, title=f"{task}: {title} (mean ± 2 s.d. over seeds)")
            if "loss" in metric:
                axis.set_yscale("log")
            axis.xaxis.set_major_locator(MaxNLocator(integer=True))
            axis.legend(fontsize=8, ncol=2)
            axis.grid(alpha=0.3)
            figure.tight_layout()
            written.append(save_figure(figure, figures_dir / f"{task}_{metric}.png"))
    return written
