"""Training logs that survive resumption: one SB3 logger folder per training session.

Stable-Baselines3's CSV logger truncates ``progress.csv`` when it opens it, so a
resumed run writing to the same file would erase the log of the first session.
Each session therefore logs (CSV and TensorBoard) to ``<run>/logs/session_<k>``;
:func:`read_progress` joins the sessions' CSV files in order.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from stable_baselines3.common.logger import Logger, configure


def _sessions(run_dir: Path) -> list[Path]:
    folders = (run_dir / "logs").glob("session_*")
    return sorted((p for p in folders if p.name.removeprefix("session_").isdigit()), key=lambda p: int(p.name[8:]))


def session_logger(run_dir: str | Path) -> Logger:
    """A CSV + TensorBoard logger in the next free ``run_dir/logs/session_<k>``."""
    run_dir = Path(run_dir)
    existing = _sessions(run_dir)
    number = int(existing[-1].name[8:]) + 1 if existing else 0
    return configure(str(run_dir / "logs" / f"session_{number}"), ["csv", "tensorboard"])


def read_progress(run_dir: str | Path) -> dict[str, np.ndarray]:
    """Every session's ``progress.csv`` of ``run_dir``, in order, as columns (missing cells NaN)."""
    rows: list[dict[str, str]] = []
    for session in _sessions(Path(run_dir)):
        path = session / "progress.csv"
        if path.is_file():
            with open(path, newline="") as handle:
                rows += list(csv.DictReader(handle))
    keys = {key for row in rows for key in row}
    return {
        key: np.array([float(row[key]) if row.get(key) not in ("", None) else np.nan for row in rows]) for key in keys
    }
