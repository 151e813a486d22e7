"""Train every (cell, task, seed) of a grid, resumably, and gather the results.

Each run trains a :class:`SequenceModel` (``layers`` recurrent layers of one cell and
a linear task head reading the last step) with Adam, and records per epoch the mean
training loss, the validation loss and, for classification tasks, both accuracies.
A finished run is written atomically to ``runs/<task>/<cell>/seed<k>.json`` with a
hash of everything that determines it; a rerun skips it, so an interrupted grid
resumes where it stopped. A run in progress keeps ``seed<k>.checkpoint.pt`` beside
it, written after every epoch, so an interrupted run resumes from its last epoch.
The grid runs sequentially or on Ray (``executor="ray"``, local by default, a
cluster with ``address``).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from robopain.atomic import write_bytes_atomic, write_json_atomic
from robopain.cells import RecurrentStack, make_cell
from robopain.cells.benchmark.config import RNNBenchConfig
from robopain.cells.benchmark.tasks import make_split, task_spec
from robopain.devices import resolve_device, wants_gpu
from robopain.parallel import Executor, run_jobs

SYNTHETIC_DATA_SEED = 0  # every cell and seed sees the same synthetic sequences
EXECUTION_SETTINGS = (
    "cells",
    "tasks",
    "seeds",
    "device",
    "gpus_per_run",
    "checkpoint_steps",
    "checkpoint_every_batches",
)
"""Settings that are not part of a run's hash: which runs make the grid, and where they run."""
# Bump when the training procedure or the meaning of a record's fields changes: it is part
# of every run's hash, so a bump reruns every finished run. A new field that readers treat
# as optional (``diverged_because``, added after the paper runs) needs no bump.
RECORD_VERSION = 1
Progress = Callable[[int, int, str], None]  # (done, total, description)


@dataclass(frozen=True)
class RunKey:
    task: str
    cell: str
    seed: int

    def path(self, out_dir: Path) -> Path:
        return out_dir / "runs" / self.task / self.cell / f"seed{self.seed}.json"


class SequenceModel(nn.Module):
    """``layers`` recurrent layers of one cell, then a linear head on the last step;
    ``cell_options`` go to every layer's cell (:func:`robopain.cells.make_cell`)."""

    def __init__(
        self, cell: str, input_size: int, hidden_size: int, output_size: int, layers: int, **cell_options
    ) -> None:
        super().__init__()
        sizes = [input_size] + [hidden_size] * layers
        cells = [make_cell(cell, a, b, **cell_options) for a, b in zip(sizes, sizes[1:], strict=False)]
        self.stack = RecurrentStack(cells)
        self.head = nn.Linear(hidden_size, output_size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` is ``(B, T, input_size)``; returns ``(B, output_size)``."""
        outputs, _ = self.stack(x.transpose(0, 1))
        return self.head(outputs[-1])


def cell_options(config: RNNBenchConfig, cell: str) -> dict[str, Any]:
    """The settings of ``config`` that go to ``cell``'s constructor."""
    return {"tie_broadening": config.svdrnn_tie_broadening} if cell == "svdrnn" else {}


def run_hash(config: RNNBenchConfig, key: RunKey) -> str:
    """What determines a run: its settings (the cell options of its own cell only), its key, the record version."""
    settings = {k: v for k, v in asdict(config).items() if k not in EXECUTION_SETTINGS}
    del settings["svdrnn_tie_broadening"]
    settings |= cell_options(config, key.cell)
    payload = json.dumps({"settings": settings, "run": asdict(key), "version": RECORD_VERSION}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def grid(config: RNNBenchConfig) -> list[RunKey]:
    return [RunKey(t, c, s) for t in config.tasks for c in config.cells for s in range(config.seeds)]


def load_data(config: RNNBenchConfig, task: str, seed: int):
    """``(train_x, train_y, validation_x, validation_y)`` for one run."""
    spec = task_spec(task)
    if spec.name in ("seq_mnist", "perm_seq_mnist"):
        sizes = (config.mnist_size, None if config.mnist_size is None else max(1, config.mnist_size // 10))
        kwargs = {"mnist_dir": config.mnist_dir, "verify_mnist": config.verify_mnist}
        data_seed = seed  # the permutation is fixed per seed
    else:
        sizes = (config.train_size, config.validation_size)
        kwargs = {"steps": config.steps}
        data_seed = SYNTHETIC_DATA_SEED
    train = make_split(task, "train", sizes[0], data_seed, **kwargs)
    validation = make_split(task, "validation", sizes[1], data_seed, **kwargs)
    return (*train, *validation)


def train_run(config: RNNBenchConfig, key: RunKey, checkpoint: str | Path | None = None) -> dict[str, Any]:
    """Train one run and return its record (see the module docstring).

    With ``checkpoint`` (a file path), the model, optimiser, shuffling generator and
    history are saved there after every epoch (and within an epoch after every
    ``config.checkpoint_every_batches`` batches, with the batches done and the running
    totals), and a run that finds a checkpoint of the same settings continues from it: an
    interrupted slow run (SVDRNN takes hours, an MNIST epoch of a fast cell minutes) loses
    at most one epoch or that many batches, and ends as an uninterrupted one would. The
    file is removed once the run is finished.
    """
    spec = task_spec(key.task)
    device = resolve_device(config.device)
    torch.manual_seed(key.seed)
    generator = torch.Generator().manual_seed(key.seed)  # the shuffling stays on the CPU, device or not
    train_x, train_y, val_x, val_y = (t.to(device) for t in load_data(config, key.task, key.seed))
    options = cell_options(config, key.cell)
    model = SequenceModel(key.cell, spec.input_size, config.hidden_size, spec.output_size, config.layers, **options)
    model.to(device)
    for cell in model.stack.cells:
        cell.checkpoint_steps = config.checkpoint_steps
    optimiser = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    loss_fn = nn.MSELoss() if spec.kind == "regression" else nn.CrossEntropyLoss()
    classification = spec.kind == "classification"
    history: dict[str, list[float]] = {"train_loss": [], "validation_loss": []}
    if classification:
        history |= {"train_accuracy": [], "validation_accuracy": []}
    first_epoch, seconds_before, done_batches, totals = 0, 0.0, 0, (0.0, 0, 0)
    settings_hash = run_hash(config, key)
    resumed = _load_checkpoint(checkpoint, settings_hash)
    if resumed is not None:
        model.load_state_dict(resumed["model"])
        optimiser.load_state_dict(resumed["optimiser"])
        generator.set_state(resumed["generator"])  # as it was when that epoch drew its batch order
        history, first_epoch, seconds_before = resumed["history"], resumed["epoch"], resumed["seconds"]
        done_batches, totals = resumed.get("batch", 0), tuple(resumed.get("totals", totals))
    start = time.perf_counter()
    diverged_at, diverged_because = None, None

    def save(epoch: int, batch: int, epoch_generator: torch.Tensor, running: tuple) -> None:
        """``batch`` batches of ``epoch`` done (0: none yet), ``running`` their (loss sum, correct, seen)."""
        _save_checkpoint(checkpoint, {
            "hash": settings_hash, "epoch": epoch, "batch": batch, "totals": list(running), "model": model.state_dict(),
            "optimiser": optimiser.state_dict(), "generator": epoch_generator, "history": history,
            "seconds": seconds_before + time.perf_counter() - start,
        })  # fmt: skip

    for epoch in range(first_epoch, config.epochs):
        model.train()
        epoch_generator = generator.get_state()
        order = torch.randperm(len(train_x), generator=generator)
        (total, correct, seen), skip = totals, done_batches
        totals, done_batches = (0.0, 0, 0), 0
        try:
            for index, batch in enumerate(order.split(config.batch_size)):
                if index < skip:
                    continue  # done before the interruption
                prediction = model(train_x[batch])
                loss = loss_fn(prediction, train_y[batch])
                if not torch.isfinite(loss):
                    raise FloatingPointError("non-finite training loss")
                optimiser.zero_grad(set_to_none=True)
                loss.backward()
                if not all(bool(torch.isfinite(p.grad).all()) for p in model.parameters() if p.grad is not None):
                    # stop before Adam turns it into NaN weights (e.g. an SVD of tied singular values)
                    raise FloatingPointError("non-finite gradient")
                optimiser.step()
                total += loss.item() * len(batch)
                seen += len(batch)
                if classification:
                    correct += int((prediction.argmax(dim=1) == train_y[batch]).sum())
                every = config.checkpoint_every_batches
                if checkpoint is not None and every and (index + 1) % every == 0:
                    save(epoch, index + 1, epoch_generator, (total, correct, seen))
            val_loss, val_accuracy = evaluate(model, val_x, val_y, loss_fn, config.batch_size, classification)
        except (FloatingPointError, torch.linalg.LinAlgError) as error:  # LinAlgError: e.g. an SVD of NaN
            linalg = isinstance(error, torch.linalg.LinAlgError)
            diverged_at, diverged_because = epoch, f"LinAlgError: {error}" if linalg else str(error)
            break
        history["train_loss"].append(total / seen)
        history["validation_loss"].append(val_loss)
        if classification:
            history["train_accuracy"].append(correct / seen)
            history["validation_accuracy"].append(val_accuracy)
        if checkpoint is not None and epoch + 1 < config.epochs:
            save(epoch + 1, 0, generator.get_state(), (0.0, 0, 0))
    if diverged_at is None and not all(math.isfinite(v) for v in history["validation_loss"]):
        diverged_at = next(i for i, v in enumerate(history["validation_loss"]) if not math.isfinite(v))
        diverged_because = "non-finite validation loss"
    if diverged_at is not None:  # epochs from the divergence on have no values
        for values in history.values():
            values[diverged_at:] = [None] * (config.epochs - diverged_at)
    return {
        **asdict(key),
        "hash": settings_hash,
        "history": history,
        "diverged_at_epoch": diverged_at,
        "diverged_because": diverged_because,
        "seconds": seconds_before + time.perf_counter() - start,
        "parameters": sum(p.numel() for p in model.parameters()),
        "device": str(device),
    }


def _save_checkpoint(path: str | Path, state: dict[str, Any]) -> None:
    write_bytes_atomic(path, lambda handle: torch.save(state, handle))


def _load_checkpoint(path: str | Path | None, expected_hash: str) -> dict[str, Any] | None:
    """The checkpoint at ``path`` if it exists and belongs to these settings, else ``None``."""
    if path is None or not Path(path).is_file():
        return None
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")  # the generator's state is a CPU tensor
    except Exception:  # a damaged checkpoint (they are written atomically, so this is rare): start over
        return None
    return state if state.get("hash") == expected_hash else None


@torch.no_grad()
def evaluate(model, x, y, loss_fn, batch_size, classification) -> tuple[float, float | None]:
    model.eval()
    total, correct = 0.0, 0
    for start in range(0, len(x), batch_size):
        prediction = model(x[start : start + batch_size])
        target = y[start : start + batch_size]
        total += loss_fn(prediction, target).item() * len(target)
        if classification:
            correct += int((prediction.argmax(dim=1) == target).sum())
    return total / len(x), (correct / len(x) if classification else None)


def _finished(config: RNNBenchConfig, key: RunKey, out_dir: Path) -> dict[str, Any] | None:
    path = key.path(out_dir)
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None  # a damaged record is rerun (records are written atomically, so this is rare)
    return record if record.get("hash") == run_hash(config, key) else None


def _train_and_save(config: RNNBenchConfig, key: RunKey, out_dir: Path) -> dict:
    path = key.path(out_dir)
    checkpoint = path.with_suffix(".checkpoint.pt")
    record = train_run(config, key, checkpoint)
    write_json_atomic(path, record)
    checkpoint.unlink(missing_ok=True)
    return record


def run_grid(
    config: RNNBenchConfig,
    out_dir: str | Path,
    executor: Executor = "sequential",
    address: str | None = None,
    progress: Progress | None = None,
) -> list[dict[str, Any]]:
    """Run (or resume) the whole grid into ``out_dir``; returns every run's record."""
    out_dir = Path(out_dir)
    keys = grid(config)
    records = {key: _finished(config, key, out_dir) for key in keys}
    todo = [key for key, record in records.items() if record is None]
    done = len(keys) - len(todo)
    if progress:
        progress(done, len(keys), f"{done} finished runs reused")
    jobs = [(config, key, out_dir) for key in todo]
    gpus = config.gpus_per_run if wants_gpu(config.device) else 0
    for (_, key, _), record in run_jobs(_train_and_save, jobs, executor, address, num_gpus=gpus):
        records[key] = record
        done += 1
        if progress:
            progress(done, len(keys), f"{key.task} {key.cell} seed {key.seed}")
    return [records[key] for key in keys]


def group_runs(records: list[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    grouped: dict[tuple[str, str], list[dict]] = {}
    for record in records:
        grouped.setdefault((record["task"], record["cell"]), []).append(record)
    return grouped


def final_metrics(records: list[dict[str, Any]]) -> dict[tuple[str, str], dict[str, tuple[float, float]]]:
    """Mean and standard deviation of each metric's last epoch over the seeds that did
    not diverge, per (task, cell); NaN when every seed diverged."""
    out = {}
    for group, runs in group_runs(records).items():
        kept = [run for run in runs if run["diverged_at_epoch"] is None]
        metrics = {}
        for name in runs[0]["history"]:
            finals = np.array([run["history"][name][-1] for run in kept], dtype=float)
            metrics[name] = (float(np.mean(finals)), float(np.std(finals))) if kept else (math.nan, math.nan)
        out[group] = metrics
    return out
