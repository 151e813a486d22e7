"""The header checks every robopain HDF5 data file gets when it is opened.

A data file records its format and the settings that produced it as attributes. On
opening, :func:`read_header` checks the file is readable HDF5 of the expected format,
and :func:`check_settings` that it was made with the wanted settings. Settings
compare as config objects rebuilt from the file's JSON (:func:`robopain.config.build`),
so a field added to robopain after the file was written takes its default there (a
new field's default reproduces the older behaviour), while any recorded value that
differs, or a key robopain no longer knows, still refuses the file.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import h5py

from robopain.config import build, without_runtime

CHECKSUM: dict[str, Any] = {"fletcher32": True}
"""Creation options of every robopain HDF5 column: a Fletcher-32 checksum per chunk, so a
damaged byte on disk is an error when the chunk is read (:func:`read_failure`), not a
silently wrong value. Files written before checksums were added still read, unchecked."""


def read_failure(path: Path, exc: Exception, redo: str) -> str:
    """The message for reading a robopain HDF5 file that failed with ``exc``."""
    text = str(exc)
    if any(sign in text.lower() for sign in ("fletcher32", "checksum", "filter returned failure")):
        return (
            f"{path} is damaged: a chunk fails its Fletcher-32 checksum or cannot be decompressed ({text}); "
            f"delete it and {redo}"
        )
    return f"{path} is corrupt ({type(exc).__name__}: {text}); delete it and {redo}"


def read_header(path: Path, fmt: str, kind: str, error: type[Exception], redo: str) -> dict[str, Any]:
    """The attributes of the HDF5 file ``path`` of format ``fmt`` (``kind`` names it in errors;
    ``redo``, e.g. "collect again", says how to make a new one)."""
    try:
        with h5py.File(path, "r") as handle:
            found = dict(handle.attrs)
    except OSError as exc:
        raise error(f"{path} is not a readable HDF5 file ({exc}); delete it and {redo}") from exc
    if found.get("format") != fmt:
        raise error(
            f"{path} is not a robopain {kind} file (format {found.get('format')!r}, expected {fmt!r}); "
            "choose another path"
        )
    return found


def recorded_settings(recorded: Any, cls: type) -> Any:
    """The ``cls`` config a header's JSON records (later-added fields at their defaults), or
    None when it is missing or does not fit ``cls``."""
    try:
        return build(cls, json.loads(recorded))
    except (TypeError, ValueError):  # no JSON string, bad JSON, unknown keys or invalid values
        return None


def check_settings(path: Path, found: dict[str, Any], key: str, wanted: Any, error: type[Exception], verb: str) -> None:
    """Refuse the file unless its ``key`` attribute records the config ``wanted`` (settings that
    only change how the data were made, :data:`robopain.config.RUNTIME` fields, do not count)."""
    if without_runtime(recorded_settings(found.get(key), type(wanted))) != without_runtime(wanted):
        raise error(
            f"{path} was {verb} with a different {'configuration' if key == 'config' else key}:\n"
            f"  file:   {found.get(key)}\n  wanted: {json.dumps(asdict(wanted), sort_keys=True)}\n"
            "delete it or choose another path"
        )
