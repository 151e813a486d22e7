"""Stages of a run, cached by a hash of their config and inputs, resumable, forceable.

A :class:`Stage` names the config that decides it, the files it reads (made by
earlier stages) and the files it writes, all relative to the run directory.
:func:`run_stages` runs them in order and keeps one record per stage in
``stages/<name>.json``:

- ``running`` is written when a stage starts, ``done`` (with its duration) when it
  finishes; a stage whose ``done`` record matches its config and the digest of its
  inputs, and whose outputs are all there, is skipped.
- A stage killed mid-way has a ``running`` record: the next run runs it again, and
  the stage's own code resumes from what it had written (safe data and videos by
  whole rounds, models and learners by checkpoint).
- A record made with another config, or whose inputs have changed since, is
  refused with an error naming the stage and what differs: nothing already
  computed is thrown away unless ``force`` names that stage (or one it depends
  on), which deletes the stage's outputs and redoes it and every stage after it
  that depends on it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import hashlib
import json
import shutil
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from robopain.atomic import is_partial, write_json_atomic
from robopain.config import as_json_data, field_default

RECORDS = "stages"
"""Folder of the stage records inside a run directory."""


class StageError(RuntimeError):
    """A stage failed or cannot run; the message names the stage and the fix."""


@dataclass(frozen=True)
class Stage:
    """One step of a run. Paths are relative to the run directory."""

    name: str
    description: str
    run: Callable[[Path], Any]
    """Does the work, given the run directory."""
    config: Any = None
    """What decides the stage's result (a dataclass or plain data); settings that change
    how it runs but not what it computes (executors, cluster addresses) stay out."""
    inputs: tuple[str, ...] = ()
    """Files or folders made by the stages in ``after``, hashed into the cache key."""
    outputs: tuple[str, ...] = ()
    """Files or folders the stage writes (deleted when it is forced)."""
    after: tuple[str, ...] = ()
    """Stages it depends on."""


@dataclass
class StageOutcome:
    name: str
    status: str  # "ran" or "cached"
    seconds: float
    record: dict[str, Any] = field(default_factory=dict)


Announce = Callable[[int, int, Stage, str], None]  # (index from 1, count, stage, "start" | "cached" | "done")


def digest(path: Path) -> str:
    """SHA-256 of a file, or of a folder's relative file names and contents (sorted). The
    temporary files of atomic writes that a kill left behind (:func:`robopain.atomic.is_partial`)
    are not part of a folder's result and do not count."""
    hasher = hashlib.sha256()
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file() and not is_partial(p))
    for file in files:
        if path.is_dir():
            hasher.update(str(file.relative_to(path)).encode() + b"\0")
        with file.open("rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                hasher.update(block)
    return hasher.hexdigest()


def dependents(stages: list[Stage], names: set[str]) -> set[str]:
    """``names`` and every stage that depends on one of them, directly or not."""
    found = set(names)
    for stage in stages:  # stages are in order: a dependent comes after what it depends on
        if found.intersection(stage.after):
            found.add(stage.name)
    return found


def check_stages(stages: list[Stage]) -> None:
    """Names unique, dependencies earlier in the list, inputs owned by a dependency."""
    seen: dict[str, Stage] = {}
    for stage in stages:
        if stage.name in seen:
            raise ValueError(f"stage {stage.name!r} is defined twice")
        missing = [name for name in stage.after if name not in seen]
        if missing:
            raise ValueError(f"stage {stage.name!r} depends on {missing}, which do not come before it")
        for path in stage.inputs:
            if writer_of(path, [seen[name] for name in ancestors(stage, seen)]) is None:
                raise ValueError(f"stage {stage.name!r} reads {path!r}, which no stage it depends on writes")
        seen[stage.name] = stage


def ancestors(stage: Stage, earlier: dict[str, Stage]) -> set[str]:
    """Every stage ``stage`` depends on, directly or not."""
    found, todo = set(), list(stage.after)
    while todo:
        name = todo.pop()
        if name not in found:
            found.add(name)
            todo += earlier[name].after
    return found


def writer_of(path: str, stages: list[Stage]) -> Stage | None:
    """The stage among ``stages`` whose outputs hold ``path``."""
    for stage in stages:
        if any(path == out or path.startswith(out.rstrip("/") + "/") for out in stage.outputs):
            return stage
    return None


def record_path(run_dir: Path, name: str) -> Path:
    return run_dir / RECORDS / f"{name}.json"


def read_record(run_dir: Path, name: str) -> dict[str, Any] | None:
    path = record_path(run_dir, name)
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None  # a damaged record: the stage runs again


def changed_keys(old: Any, new: Any, prefix: str = "") -> list[str]:
    """``key: old -> new`` for each dotted key whose value differs between a recorded config
    (JSON data) and a stage's config (a dataclass, or plain data holding dataclasses).

    A setting added to a dataclass after the record was written is missing from the record;
    at its default it changes nothing (a new field's default reproduces the older behaviour,
    as for the data files' headers, :mod:`robopain.data.header`).
    """
    if dataclasses.is_dataclass(new) and not isinstance(new, type) and isinstance(old, dict):
        fields = {f.name: f for f in dataclasses.fields(new)}
        changes = []
        for key in sorted(set(old) | set(fields)):
            if key not in fields:
                changes.append(f"{prefix}{key}: {json.dumps(old[key])} -> (no such setting now)")
            elif key in old or as_json_data(getattr(new, key)) != as_json_data(field_default(fields[key])):
                changes += changed_keys(old.get(key), getattr(new, key), f"{prefix}{key}.")
        return changes
    if isinstance(old, dict) and isinstance(new, dict):
        keys = sorted(set(old) | set(new))
        return [k for key in keys for k in changed_keys(old.get(key), new.get(key), f"{prefix}{key}.")]
    new = as_json_data(new)
    return [] if old == new else [f"{prefix.rstrip('.') or 'config'}: {json.dumps(old)} -> {json.dumps(new)}"]


def _conflict(stage: Stage, run_dir: Path, record: dict[str, Any], inputs: dict[str, str] | None) -> str | None:
    """Why ``record`` cannot be reused or resumed (``inputs`` None: judge the config only), or None."""
    changed = changed_keys(record.get("config"), stage.config)
    if changed:
        shown = "; ".join(changed[:5]) + (" ..." if len(changed) > 5 else "")
        what = f"was run with other settings ({shown})"
    else:
        recorded = record.get("inputs", {})
        moved = [path for path, value in (inputs or {}).items() if recorded.get(path) != value]
        if not moved:
            return None
        what = f"was run on other inputs ({', '.join(moved)} changed since)"
    return (
        f"stage {stage.name!r} in {run_dir} {what}; rerun with --force {stage.name} to redo it and the stages "
        f"that depend on it, or use another --out"
    )


def clear(stage: Stage, run_dir: Path) -> None:
    """Delete a stage's record and outputs."""
    record_path(run_dir, stage.name).unlink(missing_ok=True)
    for output in stage.outputs:
        path = run_dir / output
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


def run_stages(
    stages: list[Stage],
    run_dir: str | Path,
    force: tuple[str, ...] = (),
    announce: Announce | None = None,
    note: dict[str, Any] | None = None,
    before: Callable[[], Any] | None = None,
) -> list[StageOutcome]:
    """Run ``stages`` in order into ``run_dir``, skipping finished ones (see the module doc).

    Before anything is deleted or run, every stage's record is checked against its
    config, so a run with a changed config fails at once and changes nothing. Then
    the forced stages are cleared and ``before()`` is called. ``note`` (e.g. the
    code's versions) is stored in the record of every stage that runs.
    """
    check_stages(stages)
    run_dir = Path(run_dir)
    if not is_run_directory(run_dir) and run_dir.is_dir() and any(run_dir.iterdir()):
        raise StageError(
            f"{run_dir} is not a run directory (no config.json, no {RECORDS}/) but holds other files; "
            "nothing was run or deleted there: give --out a new or empty directory"
        )
    with exclusive(run_dir / RECORDS / ".lock", run_dir):
        return _run_locked(stages, run_dir, force, announce, note, before)


def is_run_directory(path: Path) -> bool:
    """Whether ``path`` is (the start of) a run directory: it holds ``config.json`` or stage records."""
    return (path / "config.json").is_file() or (path / RECORDS).is_dir()


@contextlib.contextmanager
def exclusive(lock_file: Path, directory: Path) -> Iterator[None]:
    """Hold ``lock_file`` (an advisory lock, released when the process ends): one robopain
    command at a time writes into ``directory``; a second stops at once with a StageError."""
    lock_file.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_file, "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise StageError(
                f"another robopain command is using {directory}; wait for it to finish or use another --out"
            ) from None
        yield


@contextlib.contextmanager
def standalone_output(out_dir: str | Path) -> Iterator[Path]:
    """The output directory of a standalone command (``detect run``, ``rl evaluate`` ...), locked
    while the command runs. A folder of a run directory (e.g. ``RUN/rl``) is refused: its
    results belong to ``robopain run``, whose stage records would no longer match them."""
    out_dir = Path(out_dir)
    resolved = out_dir.resolve()
    for parent in (resolved, *resolved.parents):
        if (parent / RECORDS / ".lock").is_file():  # robopain run made it
            raise StageError(
                f"{out_dir} is inside the run directory {parent}, whose stages robopain run owns; writing there "
                f"would replace its results: use another --out, or robopain run --out {parent} --force STAGE"
            )
    with exclusive(out_dir / ".robopain.lock", out_dir):
        yield out_dir


def _run_locked(
    stages: list[Stage],
    run_dir: Path,
    force: tuple[str, ...],
    announce: Announce | None,
    note: dict[str, Any] | None,
    before: Callable[[], Any] | None,
) -> list[StageOutcome]:
    names = [stage.name for stage in stages]
    unknown = [name for name in force if name not in names]
    if unknown:
        raise StageError(f"--force {unknown[0]}: no such stage; the stages are {', '.join(names)}")
    redo = dependents(stages, set(force))
    for stage in stages:
        record = read_record(run_dir, stage.name)
        if stage.name not in redo and record is not None:
            reason = _conflict(stage, run_dir, record, None)
            if reason:
                raise StageError(reason)
    for stage in stages:
        if stage.name in redo:
            clear(stage, run_dir)
    if before:
        before()

    outcomes = []
    # an input several stages read is hashed once: only its writer, which ran before them all, changes it
    digests: dict[str, str] = {}
    for index, stage in enumerate(stages, start=1):

        def event(what: str, index=index, stage=stage) -> None:
            if announce:
                announce(index, len(stages), stage, what)

        config = as_json_data(stage.config)
        for path in stage.inputs:
            if not (run_dir / path).exists():
                writer = writer_of(path, stages)
                raise StageError(
                    f"stage {stage.name!r} needs {run_dir / path}, which stage {writer.name!r} did not write; "
                    f"rerun with --force {writer.name}"
                )
        for path in stage.inputs:
            if path not in digests:
                digests[path] = digest(run_dir / path)
        inputs = {path: digests[path] for path in stage.inputs}
        record = read_record(run_dir, stage.name)
        if record is not None:
            reason = _conflict(stage, run_dir, record, inputs)
            if reason:
                raise StageError(reason)
            complete = all((run_dir / path).exists() for path in stage.outputs)
            if record.get("status") == "done" and complete:
                event("cached")
                outcomes.append(StageOutcome(stage.name, "cached", 0.0, record))
                continue
        outcomes.append(_run_one(stage, run_dir, {"config": config, "inputs": inputs, "provenance": note}, event))
    return outcomes


def _run_one(stage: Stage, run_dir: Path, wanted: dict[str, Any], announce: Callable[[str], None]) -> StageOutcome:
    record = {
        "stage": stage.name,
        "status": "running",
        **wanted,
        "outputs": list(stage.outputs),
        "started": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    write_json_atomic(record_path(run_dir, stage.name), record)
    announce("start")
    start = time.perf_counter()
    try:
        stage.run(run_dir)
    except (ValueError, FileNotFoundError, RuntimeError, OSError) as error:
        raise StageError(f"stage {stage.name!r} ({stage.description}) failed: {error}") from error
    seconds = time.perf_counter() - start
    record |= {"status": "done", "finished": datetime.now(UTC).isoformat(timespec="seconds"), "seconds": seconds}
    write_json_atomic(record_path(run_dir, stage.name), record)
    announce("done")
    return StageOutcome(stage.name, "ran", seconds, record)
