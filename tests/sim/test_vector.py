"""The batched vector env: the episodes of plain envs, the info asked for, a clear error for a dead worker."""

from __future__ import annotations

import functools
import os
import signal

import gymnasium as gym
import numpy as np
import pytest

from robopain.sim import DodgeBallEnv
from robopain.sim.vector import BatchedVectorEnv, WorkerError, make_vec

#: short episodes (0.4 s), so that every world ends and autoresets a few times
SHORT = functools.partial(DodgeBallEnv, 1, camera_observation=False, time_limit=0.4)
STEPS = 45


def actions(n: int, steps: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 5, size=(steps, n))


def assert_same(a, b, where: str = "info") -> None:
    """Equal nested infos: dicts key for key, arrays (object arrays element by element)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{k}]")
    else:
        np.testing.assert_array_equal(a, b, err_msg=where)


@pytest.mark.parametrize("workers, mode", [(0, "NextStep"), (2, "NextStep"), (2, "SameStep")])
def test_batched_episodes_are_those_of_plain_envs_with_the_same_seeds(workers, mode):
    reference = gym.vector.SyncVectorEnv([SHORT] * 5, autoreset_mode=gym.vector.AutoresetMode(mode))
    batched = BatchedVectorEnv([SHORT] * 5, workers=workers, autoreset_mode=mode)
    try:
        assert batched.workers == workers and batched.metadata["autoreset_mode"].value == mode
        (obs_a, info_a), (obs_b, info_b) = reference.reset(seed=7), batched.reset(seed=7)
        np.testing.assert_array_equal(obs_a["state"], obs_b["state"])
        assert_same(info_a, info_b)
        ends = 0
        for action in actions(5, STEPS):
            a, b = reference.step(action), batched.step(action)
            np.testing.assert_array_equal(a[0]["state"], b[0]["state"])
            for x, y in zip(a[1:4], b[1:4], strict=True):
                np.testing.assert_array_equal(x, y)
            assert_same(a[4], b[4])
            assert batched.observation_space.contains(b[0])
            ends += int(np.sum(a[2] | a[3]))
        assert ends >= 5  # every world ended at least once: autoreset was exercised
    finally:
        reference.close()
        batched.close()


def test_only_the_info_keys_asked_for_cross_from_the_worlds():
    envs = make_vec("robopain/DodgeBall-v0", 2, workers=0, info_keys={"total_hits"}, camera_observation=False)
    try:
        _, info = envs.reset(seed=0)
        assert set(info) == {"total_hits", "_total_hits"}
        _, _, _, _, info = envs.step(np.array([2, 2]))
        assert set(info) == {"total_hits", "_total_hits"}
    finally:
        envs.close()


def test_a_killed_worker_is_a_clear_error_not_a_hang():
    envs = BatchedVectorEnv([SHORT] * 4, workers=2)
    try:
        envs.reset(seed=0)
        victim = envs._pool.processes[1]
        os.kill(victim.pid, signal.SIGKILL)
        victim.join(timeout=10)
        # 4 worlds in 3 blocks: this process's (world 0), worker 1's (1-2), worker 2's (3)
        with pytest.raises(WorkerError, match=r"worker 2 \(worlds 3-3, pid \d+\) (died \(exit code -9|is gone)"):
            envs.step(np.full(4, 2))
    finally:
        envs.close()


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="workers must be an integer >= 0"):
        BatchedVectorEnv([SHORT], workers=-1)
    with pytest.raises(ValueError, match="unknown env id 'robopain/Nope-v0'; robopain's are"):
        make_vec("robopain/Nope-v0", 2)
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        make_vec("robopain/DodgeBall-v0", 0)
    envs = BatchedVectorEnv([SHORT] * 2, workers=0)
    with pytest.raises(ValueError, match="one seed per world \\(2\\), got 3"):
        envs.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="one action per world \\(2\\), got 1"):
        envs.step(np.array([2]))
    envs.close()
