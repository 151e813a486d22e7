"""Step results in shared memory: Gymnasium's merged ``info``, exact round trips, a clear
refusal of what does not fit, and rows written in one process read in another."""

from __future__ import annotations

import multiprocessing

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import VectorEnv
from hypothesis import given, settings
from hypothesis import strategies as st

from robopain.sim.step_results import InfoLayout, StepResults
from robopain.sim.vector import BatchedVectorEnv
from tests.sim.test_vector import SHORT, actions, assert_same

CONTEXT = multiprocessing.get_context("forkserver")


class _Merger(VectorEnv):
    """Only Gymnasium's world-by-world ``info`` merge, for ``n`` worlds."""

    def __init__(self, n: int) -> None:
        self.num_envs = n

    def merged(self, infos: list[dict]) -> dict:
        out: dict = {}
        for i, info in enumerate(infos):
            out = self._add_info(out, info, i)
        return out


SCALARS = st.sampled_from(
    [
        st.integers(-(2**62), 2**62),
        st.floats(allow_nan=False),
        st.booleans(),
        st.builds(np.float32, st.floats(-1e6, 1e6, width=32)),
        st.builds(np.int16, st.integers(-100, 100)),
    ]
)
ARRAYS = st.sampled_from(
    [
        st.builds(lambda x: np.full(3, x), st.floats(-1e3, 1e3)),
        st.builds(lambda b: np.full((2, 2), b, dtype=bool), st.booleans()),
        st.builds(lambda k: np.arange(4, dtype=np.int32) * k, st.integers(-5, 5)),
    ]
)


@st.composite
def same_layout_infos(draw) -> list[dict]:
    """Up to five worlds' infos with the same keys and kinds of value, values drawn per world."""
    kinds = draw(st.dictionaries(st.sampled_from(["a", "hits", "time", "flag", "x"]), st.one_of(SCALARS, ARRAYS)))
    n = draw(st.integers(1, 5))
    return [{key: draw(kind) for key, kind in kinds.items()} for _ in range(n)]


@settings(max_examples=200, deadline=None)
@given(infos=same_layout_infos())
def test_the_shared_merge_is_gymnasiums_and_each_info_comes_back_exactly(infos):
    n = len(infos)
    results = StepResults(n, CONTEXT)
    layout = InfoLayout.of(infos[0])
    assert layout is not None and results.use_layout(layout)
    for i, info in enumerate(infos):
        assert results.write(i, float(i), i % 2 == 0, i % 3 == 0, info)
    expected = _Merger(n).merged(infos)
    merged = results.merged_info()
    assert list(merged) == list(expected)
    for key in expected:
        np.testing.assert_array_equal(merged[key], expected[key])
        assert (merged[key].dtype, merged[key].shape) == (expected[key].dtype, expected[key].shape), key
    for i, info in enumerate(infos):
        back = results.info(i)
        assert list(back) == list(info)
        for key, value in info.items():
            assert type(back[key]) is type(value), key
            np.testing.assert_array_equal(back[key], value)
    np.testing.assert_array_equal(results.rewards, np.arange(n, dtype=float))
    np.testing.assert_array_equal(results.terminated, [i % 2 == 0 for i in range(n)])
    np.testing.assert_array_equal(results.truncated, [i % 3 == 0 for i in range(n)])


def test_merged_arrays_are_copies_not_views_of_the_shared_rows():
    results = StepResults(2, CONTEXT)
    info = {"hits": 1, "impulse": np.zeros(3)}
    results.use_layout(InfoLayout.of(info))
    results.write(0, 0.0, False, False, info)
    merged, one = results.merged_info(), results.info(0)
    results.write(0, 0.0, False, False, {"hits": 5, "impulse": np.ones(3)})
    assert merged["hits"][0] == 1 and one["hits"] == 1
    np.testing.assert_array_equal(merged["impulse"][0], 0.0)
    np.testing.assert_array_equal(one["impulse"], 0.0)


@pytest.mark.parametrize(
    "info",
    [
        {"hits": 1.0, "impulse": np.zeros(3)},  # an int became a float
        {"hits": 1, "impulse": np.zeros(4)},  # another shape
        {"hits": 1, "impulse": np.zeros(3, dtype=np.float32)},  # another dtype
        {"hits": 1},  # a key missing
        {"hits": 1, "impulse": np.zeros(3), "extra": 0},  # a key more
        {"hits": 1, "other": np.zeros(3)},  # another key
        {"hits": 2**70, "impulse": np.zeros(3)},  # beyond int64
    ],
    ids=["type", "shape", "dtype", "missing", "extra", "renamed", "overflow"],
)
def test_an_info_that_does_not_fit_the_layout_is_refused(info):
    results = StepResults(1, CONTEXT)
    assert results.use_layout(InfoLayout.of({"hits": 0, "impulse": np.zeros(3)}))
    assert not results.write(0, 1.5, True, False, info)
    assert results.rewards[0] == 1.5 and results.terminated[0] and not results.truncated[0]  # the rest is kept


def test_no_info_fits_before_a_layout_is_set():
    assert not StepResults(1, CONTEXT).write(0, 0.0, False, False, {"hits": 0})


@pytest.mark.parametrize(
    "info",
    [
        {"name": "a"},
        {"nested": {"hits": 0}},
        {"objects": np.array([None, 1], dtype=object)},
        {"flag": np.bool_(True)},  # Gymnasium puts NumPy booleans in an object array
        {"final_obs": np.zeros(2)},
    ],
    ids=["string", "dict", "object-array", "numpy-bool", "final-obs"],
)
def test_values_gymnasium_does_not_lay_out_as_arrays_have_no_layout(info):
    assert InfoLayout.of(info) is None


def test_a_layout_larger_than_the_buffer_is_not_used():
    results = StepResults(2, CONTEXT, info_bytes_per_world=64)
    assert not results.use_layout(InfoLayout.of({"big": np.zeros(100)}))
    assert results.layout is None
    assert results.use_layout(InfoLayout.of({"small": np.zeros(2)}))


def _write_in_child(results: StepResults, layout: InfoLayout) -> None:
    results.use_layout(layout)
    results.write(1, 2.5, True, True, {"hits": 7, "impulse": np.full(3, 0.25)})


def test_rows_written_in_a_worker_process_are_read_in_this_one():
    results = StepResults(2, CONTEXT)
    layout = InfoLayout.of({"hits": 0, "impulse": np.zeros(3)})
    results.use_layout(layout)
    child = CONTEXT.Process(target=_write_in_child, args=(results, layout))
    child.start()
    child.join(timeout=60)
    assert child.exitcode == 0
    assert results.rewards[1] == 2.5 and results.terminated[1] and results.truncated[1]
    assert results.info(1)["hits"] == 7
    np.testing.assert_array_equal(results.info(1)["impulse"], 0.25)


class _ChangingInfo(gym.Wrapper):
    """A world whose ``info`` changes now and then: every third step adds a key, every fifth
    turns ``time`` into a string (neither fits the layout learnt at the first step)."""

    def __init__(self) -> None:
        super().__init__(SHORT())
        self._count = 0

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._count += 1
        if self._count % 3 == 0:
            info = {**info, "extra": self._count}
        if self._count % 5 == 0:
            info = {**info, "time": f"{info['time']:.3f} s"}
        return observation, reward, terminated, truncated, info


@pytest.mark.parametrize("workers, mode", [(0, "NextStep"), (2, "NextStep"), (2, "SameStep")])
def test_worlds_whose_info_leaves_the_layout_still_give_gymnasiums_info(workers, mode):
    reference = gym.vector.SyncVectorEnv([_ChangingInfo] * 3, autoreset_mode=gym.vector.AutoresetMode(mode))
    batched = BatchedVectorEnv([_ChangingInfo] * 3, workers=workers, autoreset_mode=mode)
    try:
        assert_same(reference.reset(seed=4)[1], batched.reset(seed=4)[1])
        for action in actions(3, 30, seed=2):
            a, b = reference.step(action), batched.step(action)
            for x, y in zip(a[1:4], b[1:4], strict=True):
                np.testing.assert_array_equal(x, y)
            assert_same(a[4], b[4])
        assert batched._pool.results.layout is not None  # the layout was learnt, and left at times
    finally:
        reference.close()
        batched.close()
