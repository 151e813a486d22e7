"""The graded eight-ball policies kept in the repository load as `robopain rl evaluate` loads them."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _kept_policies():
    spec = importlib.util.spec_from_file_location("rl_policies", ROOT / "benchmarks" / "rl_policies.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_kept_policy_is_listed_small_and_loads_with_its_task():
    kept = _kept_policies()
    entries = kept.read_manifest()
    assert entries, "benchmarks/results/rl_policies.json lists no policy"
    for entry in entries:
        assert set(entry) == {"task", "learner", "training_seed", "path"}
        trained = json.loads((ROOT / entry["path"]).with_name("learner.json").read_text())
        assert trained["task"]["task"] == entry["task"]
    assert kept.check() == []
