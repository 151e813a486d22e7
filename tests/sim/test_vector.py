"""The batched vector env: the episodes of plain envs, the info asked for, a clear error for a dead worker."""

from __future__ import annotations

import functools
import os
import signal

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robopain.sim import DodgeBallEnv, vector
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


def checked_world() -> gym.Env:
    """A world that has passed Gymnasium's ``check_env`` in the process that will step it."""
    env = SHORT()
    check_env(env, skip_render_check=True)
    return env


def test_every_world_passes_check_env_where_it_steps_and_steps_as_a_plain_env():
    reference = gym.vector.SyncVectorEnv([SHORT] * 3)
    batched = BatchedVectorEnv([checked_world] * 3, workers=2)  # one world here, one in each worker
    try:
        assert batched.workers == 2
        np.testing.assert_array_equal(reference.reset(seed=3)[0]["state"], batched.reset(seed=3)[0]["state"])
        for action in actions(3, 20, seed=1):
            np.testing.assert_array_equal(reference.step(action)[0]["state"], batched.step(action)[0]["state"])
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


@pytest.mark.parametrize("spinning", [True, False], ids=["polling", "blocking"])
def test_a_killed_worker_is_a_clear_error_not_a_hang(spinning, monkeypatch):
    """... whether the main process polls for the worker's answer or blocks on it."""
    monkeypatch.setattr(vector, "spin_seconds", lambda processes: vector.SPIN_SECONDS if spinning else 0.0)
    envs = BatchedVectorEnv([SHORT] * 4, workers=2)
    assert envs._pool.spin == (vector.SPIN_SECONDS if spinning else 0.0)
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


def test_waiting_processes_poll_only_where_each_has_a_cpu(monkeypatch):
    monkeypatch.setattr(vector.os, "sched_getaffinity", lambda pid: {0, 1})
    assert vector.spin_seconds(2) == vector.SPIN_SECONDS > 0
    assert vector.spin_seconds(3) == 0.0  # a third process would wait for a CPU that a poller holds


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


KEYS = ["hits", "time", "flag", "final_obs"]
VALUES = st.one_of(
    st.integers(-(2**31), 2**31),
    st.floats(allow_nan=False),
    st.booleans(),
    st.builds(np.float32, st.floats(-1e6, 1e6, width=32)),
    st.builds(np.bool_, st.booleans()),
    st.builds(np.zeros, st.sampled_from([(2,), (3,), (2, 2)])),
    st.builds(lambda n: np.ones(n, dtype=bool), st.sampled_from([2, 3])),
    st.text(max_size=3),
)


@st.composite
def world_infos(draw) -> list[dict]:
    """Three worlds' infos: the same keys (values of one kind or mixed) or any keys, some nested."""
    keys = draw(st.lists(st.sampled_from(KEYS), unique=True, max_size=4))
    same_keys = draw(st.booleans())
    base = {key: draw(VALUES) for key in keys}
    infos = []
    for _ in range(3):
        if same_keys:
            info = {key: base[key] if draw(st.booleans()) else draw(VALUES) for key in keys}
        else:
            info = draw(st.dictionaries(st.sampled_from(KEYS), VALUES, max_size=4))
        if draw(st.integers(0, 3)) == 0:
            info["final_info"] = dict(info)
        infos.append(info)
    return infos


def assert_same_layout(a, b, where: str = "info") -> None:
    """``assert_same``, and every array of the same dtype and shape."""
    assert_same(a, b, where)
    if isinstance(a, dict):
        for key in a:
            assert_same_layout(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, np.ndarray):
        assert (a.dtype, a.shape) == (b.dtype, b.shape), where


@pytest.fixture(scope="module")
def three_worlds():
    envs = BatchedVectorEnv([SHORT] * 3, workers=0)
    yield envs
    envs.close()


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(infos=world_infos())
def test_merged_infos_are_gymnasiums_world_by_world_layout(three_worlds, infos):
    expected: dict = {}
    try:
        for i, info in enumerate(infos):
            expected = three_worlds._add_info(expected, info, i)
    except (TypeError, ValueError, OverflowError) as error:  # values Gymnasium cannot batch: ours cannot either
        with pytest.raises(type(error)):
            three_worlds.merged_infos(infos)
        return
    merged = three_worlds.merged_infos(infos)
    assert list(merged) == list(expected)  # the same keys, in the same order
    assert_same_layout(merged, expected)
