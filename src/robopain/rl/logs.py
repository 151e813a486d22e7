"""Training logs that survive resumption: one SB3 logger folder per training session.

Stable-Baselines3's CSV logger truncates ``progress.csv`` when it opens it, so a
resumed run writing to the same file would erase the log of the first session.
Each session therefore logs (CSV and TensorBoard) to ``<run>/logs/session_<k>``;
:func:`read_progress` joins the sessions' CSV files in order, and :func:`env_steps`
gives the env (control) steps of each logged row.
"""

from __future__ import annotations

import csv
import json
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


STEP_COLUMNS = ("time/env_steps", "time/total_timesteps")
"""The step count of a Monte-Carlo policy-gradient log and of an SB3 log."""


def _step(row: dict[str, str]) -> float | None:
    value = next((row[key] for key in STEP_COLUMNS if row.get(key) not in ("", None)), None)
    return None if value is None else float(value)


def read_progress(run_dir: str | Path) -> dict[str, np.ndarray]:
    """Every session's ``progress.csv`` of ``run_dir``, in order, as columns (missing cells NaN).

    A session killed after its last checkpoint logged steps that the next session, resumed
    from that checkpoint, trains again: its rows from the next session's first logged step
    on are dropped, so the steps keep increasing."""
    sessions: list[list[dict[str, str]]] = []
    for session in _sessions(Path(run_dir)):
        path = session / "progress.csv"
        if path.is_file():
            with open(path, newline="") as handle:
                sessions.append(list(csv.DictReader(handle)))
    rows: list[dict[str, str]] = []
    for session, following in zip(sessions, [*sessions[1:], []][: len(sessions)], strict=True):
        resumed_at = _step(following[0]) if following else None
        rows += [row for row in session if resumed_at is None or (_step(row) or 0.0) < resumed_at]
    keys = {key for row in rows for key in row}
    return {
        key: np.array([float(row[key]) if row.get(key) not in ("", None) else np.nan for row in rows]) for key in keys
    }


def env_steps(run_dir: str | Path, progress: dict[str, np.ndarray]) -> np.ndarray | None:
    """Env (control) steps at each row of ``progress`` (:func:`read_progress` of ``run_dir``),
    or None if it logs no step count. Monte-Carlo policy gradient logs ``time/env_steps``;
    SB3's ``time/total_timesteps`` counts decisions, each held for the ``action_repeat``
    steps of the run's ``ppo_config.json``."""
    if "time/env_steps" in progress:
        return progress["time/env_steps"]
    if "time/total_timesteps" not in progress:
        return None
    settings = Path(run_dir) / "ppo_config.json"
    repeat = json.loads(settings.read_text()).get("action_repeat", 1) if settings.is_file() else 1
    return progress["time/total_timesteps"] * repeat
