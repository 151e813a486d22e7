"""Crash-safe datasets written round by round: the one resumable writer of robopain's HDF5 data.

A dataset (safe transitions, labelled videos) is collected in rounds, each drawn from
the collection's seed and the round's index alone (episode ``e`` resets with
:func:`episode_reset_seed`). :class:`RoundWriter` writes every
round to a file of its own in ``<path>.rounds/`` (``round_000000.h5``, ...), each
written to a temporary name and renamed into place when complete: a SIGKILL at any
point loses at most the round being written, never a finished one, and no HDF5 file is
ever open for writing under a name another run reads (an HDF5 file killed mid-write
cannot be opened again). When the last round is written, :meth:`RoundWriter.assemble`
concatenates them into ``path`` (again through a temporary file) and removes the folder.

Every column of the final file has a Fletcher-32 checksum per chunk
(:data:`robopain.data.header.CHECKSUM`). A round file records the dataset's attributes:
a folder of rounds made with other settings is refused, not mixed in.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from robopain.atomic import is_partial
from robopain.data.header import CHECKSUM

ROUND_FORMAT = "robopain.round/1"


@dataclass(frozen=True)
class Column:
    """One dataset of the final file: ``name`` (an HDF5 path, e.g. ``ground_truth/hits``) with
    rows of ``shape`` and ``dtype``, counted by ``counter`` (``rows``, or e.g. ``episodes`` for a
    per-episode table); ``options`` are extra ``create_dataset`` options (chunks, compression)."""

    name: str
    dtype: Any
    shape: tuple[int, ...] = ()
    counter: str = "rows"
    options: dict[str, Any] = field(default_factory=lambda: {"chunks": True})


def episode_reset_seed(seed: int, episode: int) -> int:
    """The reset seed of episode ``episode`` (counted over all rounds) of a collection seeded
    ``seed``: apart from another collection's episodes for any seed below 1,000,003."""
    return seed * 1_000_003 + episode


def rounds_folder(path: str | Path) -> Path:
    """Where the rounds of the dataset at ``path`` are written until they are assembled."""
    path = Path(path)
    return path.with_name(path.name + ".rounds")


def missing_file_message(path: Path, command: str) -> str:
    """Why the dataset at ``path`` cannot be read: never made (``command`` makes it), or
    interrupted before its rounds were assembled."""
    if rounds_folder(path).is_dir():
        return (
            f"{path} is incomplete (its collection was interrupted; the finished rounds are in "
            f"{rounds_folder(path)}); run {command} again to resume"
        )
    return f"{path} does not exist; make it first ({command})"


class RoundWriter:
    """Writes the rounds of the dataset at ``path`` and assembles them.

    ``attrs`` are the dataset's identifying attributes (format, settings as JSON); they are
    stored in every round file and in the final file, beside ``rounds``, each counter's total
    and ``complete``. ``error`` (e.g. ``TransitionDataError``) is raised, naming the file and
    ``redo`` (how to start again), for rounds of other settings.
    """

    def __init__(
        self, path: str | Path, attrs: dict[str, Any], columns: list[Column], error: type[Exception], redo: str
    ) -> None:
        self.path = Path(path)
        self.folder = rounds_folder(self.path)
        self.attrs, self.columns, self.error, self.redo = dict(attrs), columns, error, redo
        self.counters = tuple(dict.fromkeys(column.counter for column in columns))

    def round_path(self, index: int) -> Path:
        return self.folder / f"round_{index:06d}.h5"

    def finished(self) -> tuple[int, dict[str, int]]:
        """How many rounds are written (the leading run of readable round files) and each
        counter's total over them: where a resumed collection starts."""
        totals = dict.fromkeys(self.counters, 0)
        index = 0
        while self.round_path(index).is_file():
            counts = self._round_counts(self.round_path(index))
            if counts is None:  # damaged (e.g. a disk that filled up): written again
                break
            for name in self.counters:
                totals[name] += counts[name]
            index += 1
        return index, totals

    def _round_counts(self, path: Path) -> dict[str, int] | None:
        try:
            with h5py.File(path, "r") as handle:
                found = dict(handle.attrs)
        except OSError:
            return None
        if found.get("format") != ROUND_FORMAT:
            return None
        recorded = json.loads(found.get("dataset", "{}"))
        if recorded != _plain(self.attrs):
            raise self.error(
                f"{self.folder} holds rounds of another collection (its settings differ from this one's); "
                f"delete {self.folder} and {self.redo}, or choose another path"
            )
        counts = json.loads(found.get("counts", "{}"))
        return counts if set(counts) == set(self.counters) else None

    def write_round(self, index: int, values: dict[str, np.ndarray]) -> None:
        """Write round ``index`` (every column's rows of this round) to its own file, atomically."""
        missing = sorted({c.name for c in self.columns} - set(values))
        if missing:
            raise ValueError(f"round {index} lacks columns {missing}")
        counts = {}
        for column in self.columns:
            length = len(values[column.name])
            if counts.setdefault(column.counter, length) != length:
                raise ValueError(f"round {index}: the columns counted by {column.counter!r} differ in length")
        self.folder.mkdir(parents=True, exist_ok=True)
        target = self.round_path(index)
        temporary = target.with_name(f".{target.name}.{os.getpid()}.partial")
        with h5py.File(temporary, "w") as handle:
            for column in self.columns:
                handle.create_dataset(column.name, data=np.asarray(values[column.name], dtype=column.dtype))
            handle.attrs.update(
                {"format": ROUND_FORMAT, "dataset": json.dumps(_plain(self.attrs)), "counts": json.dumps(counts)}
            )
        os.replace(temporary, target)

    def assemble(self, extra_attrs: dict[str, Any] | None = None) -> Path:
        """Concatenate the rounds into ``path`` (atomically), mark it complete and remove the rounds."""
        rounds, totals = self.finished()
        temporary = self.path.with_name(f".{self.path.name}.{os.getpid()}.partial")
        with h5py.File(temporary, "w") as handle:
            for column in self.columns:
                handle.create_dataset(
                    column.name, shape=(0, *column.shape), maxshape=(None, *column.shape), dtype=column.dtype,
                    **column.options, **CHECKSUM,
                )  # fmt: skip
            filled = dict.fromkeys(self.counters, 0)
            for index in range(rounds):
                with h5py.File(self.round_path(index), "r") as part:
                    counts = json.loads(part.attrs["counts"])
                    for column in self.columns:
                        start, count = filled[column.counter], counts[column.counter]
                        dataset = handle[column.name]
                        dataset.resize(start + count, axis=0)
                        dataset[start:] = part[column.name][:]
                    for name in self.counters:
                        filled[name] += counts[name]
            handle.attrs.update(self.attrs)
            handle.attrs.update(extra_attrs or {})
            handle.attrs.update({"rounds": rounds, **totals, "complete": True})
        os.replace(temporary, self.path)
        shutil.rmtree(self.folder, ignore_errors=True)
        return self.path

    def clear_partials(self) -> None:
        """Delete the temporary files a killed round or assembly left behind."""
        for folder in (self.folder, self.path.parent):
            if folder.is_dir():
                for leftover in folder.iterdir():
                    if is_partial(leftover) and leftover.name.startswith((f".{self.path.name}.", ".round_")):
                        leftover.unlink(missing_ok=True)


def _plain(attrs: dict[str, Any]) -> dict[str, Any]:
    """Attributes as JSON-comparable data (NumPy scalars as Python numbers)."""
    return {key: value.item() if isinstance(value, np.generic) else value for key, value in attrs.items()}
