"""benchmarks/compare_runs.py: whether two run directories hold the same result tables."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "compare_runs.py"


def make_run(root: Path, fp: int, seconds: float) -> Path:
    (root / "detect").mkdir(parents=True)
    (root / "detect" / "evaluation.csv").write_text(f"belief,FP,calibration s\r\npoint,{fp},{seconds}\r\n")
    evaluation = {"rows": [{"FP": fp, "calibration s": seconds, "dodged": float("nan")}],
                  "data": {"path": str(root / "detect" / "x.h5")},
                  "benchmark": {"steps_per_s": seconds}}  # fmt: skip
    (root / "detect" / "evaluation.json").write_text(json.dumps(evaluation))
    return root


def compare(first: Path, second: Path) -> subprocess.CompletedProcess:
    command = [sys.executable, str(SCRIPT), str(first), str(second), "--stages", "detect"]
    return subprocess.run(command, capture_output=True, text=True, timeout=60)


def test_runs_that_differ_only_in_timings_and_their_own_paths_are_the_same(tmp_path):
    done = compare(make_run(tmp_path / "a", 0, 30.5), make_run(tmp_path / "b", 0, 28.1))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "every result table is the same" in done.stdout


def test_a_changed_result_is_named_and_fails(tmp_path):
    done = compare(make_run(tmp_path / "a", 0, 30.5), make_run(tmp_path / "b", 1, 30.5))
    assert done.returncode == 1
    assert "detect/evaluation.csv: row 2" in done.stdout and "/rows[0]/FP: 0 against 1" in done.stdout


def test_a_stage_that_has_not_run_is_not_called_the_same(tmp_path):
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    done = compare(tmp_path / "a", tmp_path / "b")
    assert done.returncode == 1 and "no result files in either run" in done.stdout
