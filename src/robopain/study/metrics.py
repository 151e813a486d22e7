"""A run's training curves in one place: ``metrics/`` as CSV files and TensorBoard logs.

The stages keep their curves where they train (dynamics models in their checkpoints,
anticipators in ``anticipate/evaluation.json``, learners in their SB3 logs); this
gathers them, one row per epoch (or logged step), into ``metrics/<kind>/<name>.csv``
and ``metrics/tensorboard/<kind>/<name>/`` (``tensorboard --logdir RUN/metrics/tensorboard``).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
from torch.utils.tensorboard import SummaryWriter

from robopain.atomic import write_text_atomic
from robopain.detect.dynamics import load_model
from robopain.rl.logs import env_steps, read_progress
from robopain.tables import csv_text


def _write(out_dir: Path, kind: str, name: str, columns: dict[str, list[float]], step: str) -> None:
    """One curve set: ``columns`` (equal lengths; ``step`` names the x axis) as CSV and TensorBoard."""
    write_text_atomic(out_dir / kind / f"{name}.csv", csv_text(list(columns), zip(*columns.values(), strict=True)))
    log_dir = out_dir / "tensorboard" / kind / name
    shutil.rmtree(log_dir, ignore_errors=True)  # one set of event files per export
    with SummaryWriter(str(log_dir)) as board:
        for index, x in enumerate(columns[step]):
            for key, values in columns.items():
                if key != step and np.isfinite(float(values[index])):
                    board.add_scalar(key, float(values[index]), int(x))


def export_training_metrics(run_dir: str | Path) -> Path:
    """Write ``run_dir/metrics/`` from whatever the run has trained so far; returns it."""
    run_dir = Path(run_dir)
    out_dir = run_dir / "metrics"
    for path in sorted((run_dir / "detect" / "models").glob("*.pt")):
        history = load_model(path).history
        epochs = list(range(len(history["train_loss"])))
        _write(out_dir, "dynamics", path.stem, {"epoch": epochs, **history}, "epoch")
    evaluation = run_dir / "anticipate" / "evaluation.json"
    if evaluation.is_file():
        for mode, rows in json.loads(evaluation.read_text())["histories"].items():
            columns = {key: [row[key] for row in rows] for key in rows[0]} if rows else {"epoch": []}
            _write(out_dir, "anticipators", mode, columns, "epoch")
    for learner in sorted(p for p in (run_dir / "rl" / "learners").glob("*") if p.is_dir()):
        progress = read_progress(learner)
        steps = env_steps(learner, progress)
        if steps is not None:
            columns = {"time/env_steps": list(steps), **{k: list(v) for k, v in progress.items()}}
            _write(out_dir, "learners", learner.name, columns, "time/env_steps")
    return out_dir
