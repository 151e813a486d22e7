"""Safe-transition collection: HDF5 layout, determinism, resuming, and refusing bad files."""

from __future__ import annotations

from dataclasses import replace

import h5py
import numpy as np
import pytest

from robopain.data.transitions import (
    CollectConfig,
    TransitionDataError,
    collect_transitions,
    load_transitions,
)
from robopain.sim.dodgeball import GROUND_TRUTH_INFO_KEYS, STATE_LABELS, WHEEL_STATE_LABELS
from tests.fixtures import SMALL_COLLECT

TINY = CollectConfig(transitions=4800, num_envs=2, seed=1, validation_fraction=0.3, test_fraction=0.3)


def interrupt_after(rounds: int):
    """A progress callback that stops a collection once ``rounds`` rounds are written."""

    def interrupt(task, done, total):
        if done == rounds:
            raise KeyboardInterrupt

    return interrupt


def assert_same_transitions(a, b) -> None:
    for name in a.splits:
        for column in ("state", "action", "next_state", "episode"):
            np.testing.assert_array_equal(getattr(a.splits[name], column), getattr(b.splits[name], column))


def test_layout_splits_and_metadata(safe_data):
    total = sum(len(s) for s in safe_data.splits.values())
    assert total == SMALL_COLLECT.rounds * SMALL_COLLECT.num_envs * SMALL_COLLECT.episode_steps
    assert safe_data.state_labels == STATE_LABELS + WHEEL_STATE_LABELS  # wheel encoders on by default
    assert safe_data.splits["train"].state.shape[1] == 15
    assert safe_data.attrs["robopain_version"] and safe_data.attrs["seed"] == SMALL_COLLECT.seed
    assert safe_data.attrs["config"]["transitions"] == SMALL_COLLECT.transitions
    episodes = {name: set(np.unique(s.episode)) for name, s in safe_data.splits.items()}
    assert not (episodes["train"] & episodes["validation"]) and not (episodes["train"] & episodes["test"])
    assert 0.6 < len(safe_data.splits["train"]) / total < 0.95  # about 80 %, drawn per episode
    train = safe_data.splits["train"]
    for rows in train.trajectories()[:3]:  # an episode's rows chain: next_state[t] == state[t + 1]
        np.testing.assert_array_equal(train.next_state[rows][:-1], train.state[rows][1:])
    assert set(np.unique(train.action)) == set(range(5))


def test_the_file_holds_no_ground_truth(safe_data):
    with h5py.File(safe_data.path, "r") as handle:
        names = set(handle) | set(handle.attrs)
    assert not names & set(GROUND_TRUTH_INFO_KEYS)
    assert names >= {"state", "action", "next_state", "episode", "split"}


def test_batched_workers_collect_the_same_file_and_resume_a_sync_collection(tmp_path):
    sync = collect_transitions(TINY, tmp_path / "sync.h5")
    with pytest.raises(KeyboardInterrupt):
        collect_transitions(TINY, tmp_path / "mixed.h5", interrupt_after(2))  # two rounds in one process ...
    batched = collect_transitions(replace(TINY, vectorization="batched"), tmp_path / "mixed.h5")  # ... the rest batched
    assert batched.attrs["config"]["vectorization"] == "sync"  # how it ran is not what it is
    assert_same_transitions(sync, batched)
    load_transitions(tmp_path / "mixed.h5", replace(TINY, vectorization="async"))  # any way of running reads it


def test_same_seed_same_data_and_a_resumed_collection_equals_an_uninterrupted_one(tmp_path):
    whole = collect_transitions(TINY, tmp_path / "whole.h5")
    with pytest.raises(KeyboardInterrupt):
        collect_transitions(TINY, tmp_path / "resumed.h5", interrupt_after(3))
    with pytest.raises(TransitionDataError, match="incomplete"):
        load_transitions(tmp_path / "resumed.h5")
    resumed = collect_transitions(TINY, tmp_path / "resumed.h5")
    assert_same_transitions(whole, resumed)


def test_a_file_from_another_configuration_is_refused(tmp_path):
    path = tmp_path / "safe.h5"
    collect_transitions(TINY, path)
    other = CollectConfig(transitions=4800, num_envs=2, seed=2, validation_fraction=0.3, test_fraction=0.3)
    with pytest.raises(TransitionDataError, match="different configuration"):
        collect_transitions(other, path)
    with pytest.raises(TransitionDataError, match="different configuration"):
        load_transitions(path, other)


def test_corrupt_missing_and_foreign_files_are_refused_with_a_clear_message(tmp_path):
    with pytest.raises(TransitionDataError, match="does not exist"):
        load_transitions(tmp_path / "missing.h5")
    garbage = tmp_path / "garbage.h5"
    garbage.write_bytes(b"not an hdf5 file" * 100)
    with pytest.raises(TransitionDataError, match="not a readable HDF5 file"):
        load_transitions(garbage)
    with pytest.raises(TransitionDataError, match="not a readable HDF5 file"):
        collect_transitions(TINY, garbage)
    assert garbage.read_bytes().startswith(b"not an hdf5")  # the user's file is left alone
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as handle:
        handle["x"] = np.zeros(3)
    with pytest.raises(TransitionDataError, match="not a robopain safe-transition file"):
        load_transitions(foreign)


def test_nan_rows_are_detected_as_corruption(tmp_path):
    path = tmp_path / "safe.h5"
    collect_transitions(TINY, path)
    with h5py.File(path, "r+") as handle:
        handle["state"][5, 2] = np.nan
    with pytest.raises(TransitionDataError, match="NaN"):
        load_transitions(path)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"transitions": 0}, "transitions must be >= 1"),
        ({"num_envs": 0}, "num_envs"),
        ({"vectorization": "threads"}, "vectorization"),
        ({"max_action_hold": 0}, "max_action_hold"),
        ({"validation_fraction": 0.6, "test_fraction": 0.5}, "sum < 1"),
    ],
)
def test_invalid_collect_config_is_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        CollectConfig(**kwargs)
