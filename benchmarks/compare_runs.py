"""Whether two run directories hold the same results: the tables a change must leave bit-identical.

    python benchmarks/compare_runs.py runs/before runs/after [--stages simulate detect anticipate rl]

For each stage folder, every ``*.csv`` result table (training curves under ``metrics/`` and
``learners/`` are left out: they are logs, not results) is compared cell for cell, and
every ``evaluation.json`` and ``summary.json`` value by value, with the timing figures left out of both (columns
and keys naming seconds, rates or the inference benchmark, which differ from run to run on
any machine) and each run directory's own path read as ``<run>``.
Prints one line per file, ``same`` or where it first differs; exits 1 if any differs, is
missing from one of the two, or a stage has no result files in either.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import re
import sys
from pathlib import Path
from typing import Any

#: The JSON result files of a stage (the simulate stage's summary, every other stage's evaluation).
RESULT_JSON = ("evaluation.json", "summary.json")
#: Keys and columns whose values are wall-clock measurements, not results ("calibration s": seconds).
TIMING = re.compile(r"seconds|per_s$|steps_per_s|ms_per_step|benchmark|wall|\ss$", re.IGNORECASE)


def without_timing(value: Any, run_dir: Path) -> Any:
    """``value`` (parsed JSON) with every key naming a timing figure removed, recursively, and
    ``run_dir`` in its strings replaced by ``<run>``."""
    if isinstance(value, dict):
        return {k: without_timing(v, run_dir) for k, v in value.items() if not TIMING.search(k)}
    if isinstance(value, list):
        return [without_timing(v, run_dir) for v in value]
    return value.replace(str(run_dir), "<run>") if isinstance(value, str) else value


def table_without_timing(path: Path) -> list[list[str]]:
    """The rows of the CSV file at ``path``, its timing columns left out."""
    rows = list(csv.reader(io.StringIO(path.read_text())))
    kept = [i for i, name in enumerate(rows[0] if rows else []) if not TIMING.search(name)]
    return [[row[i] for i in kept if i < len(row)] for row in rows]


def first_difference(a: Any, b: Any, where: str = "") -> str | None:
    """The path of the first value that differs between ``a`` and ``b``, or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            if key not in a or key not in b:
                return f"{where}/{key} (only in {'the second' if key not in a else 'the first'})"
            found = first_difference(a[key], b[key], f"{where}/{key}")
            if found:
                return found
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{where} (lengths {len(a)} and {len(b)})"
        for index, (x, y) in enumerate(zip(a, b, strict=True)):
            found = first_difference(x, y, f"{where}[{index}]")
            if found:
                return found
        return None
    both_nan = isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)
    return None if a == b or both_nan else f"{where}: {a!r} against {b!r}"


def result_files(run_dir: Path, stage: str) -> set[Path]:
    """The result tables of ``stage`` in ``run_dir``, relative to it."""
    folder = run_dir / stage
    tables = {p for p in folder.rglob("*.csv") if not {"metrics", "learners"} & set(p.relative_to(folder).parts)}
    summaries = {p for name in RESULT_JSON for p in folder.rglob(name)}
    return {p.relative_to(run_dir) for p in tables | summaries}


def compare(first: Path, second: Path, relative: Path) -> str | None:
    """Where ``relative`` differs between the two run directories, or None."""
    a, b = first / relative, second / relative
    if relative.suffix == ".json":
        return first_difference(
            without_timing(json.loads(a.read_text()), first), without_timing(json.loads(b.read_text()), second)
        )
    rows_a, rows_b = table_without_timing(a), table_without_timing(b)
    for number, (x, y) in enumerate(zip(rows_a, rows_b, strict=False), 1):
        if x != y:
            return f"row {number}: {x} against {y}"
    return None if len(rows_a) == len(rows_b) else f"{len(rows_a)} rows against {len(rows_b)}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    parser.add_argument("--stages", nargs="+", default=["simulate", "detect", "anticipate", "rl"])
    args = parser.parse_args()
    for run_dir in (args.first, args.second):
        if not run_dir.is_dir():
            parser.error(f"{run_dir} is not a directory; make a run with robopain run --out DIR")
    differing = 0
    for stage in args.stages:
        files_a, files_b = result_files(args.first, stage), result_files(args.second, stage)
        if not files_a and not files_b:
            differing += 1
            print(f"{stage}/: no result files in either run (has the stage run?)")
        for relative in sorted(files_a | files_b):
            if relative not in files_a or relative not in files_b:
                found = f"only in {args.first if relative in files_a else args.second}"
            else:
                found = compare(args.first, args.second, relative)
            differing += found is not None
            print(f"{relative}: {'same' if found is None else found}")
    print(f"{differing} file(s) differ" if differing else "every result table is the same")
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
