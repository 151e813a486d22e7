"""The one episode loop: side-by-side episodes equal one-at-a-time ones; the one seed rule."""

from __future__ import annotations

import numpy as np
import pytest

from robopain.sim import DodgeBallEnv
from robopain.sim.episodes import StepRecord, each_env, episode_seed, play_episodes, run_episode
from robopain.sim.policies import make_policy


def test_episodes_side_by_side_are_those_played_one_at_a_time():
    seeds = [3, 4, 5]
    random = make_policy("random")
    alone_env = DodgeBallEnv(1, camera_observation=False)
    alone = [run_episode(alone_env, random, seed) for seed in seeds]
    envs = [DodgeBallEnv(1, camera_observation=False) for _ in seeds]
    steps: dict[int, list[StepRecord]] = {i: [] for i in range(len(seeds))}
    together = play_episodes(envs, each_env(random, seeds), seeds, lambda i, record: steps[i].append(record))
    assert together == alone
    assert len({result.steps for result in together}) > 1  # they end at different steps: the early ones waited
    for i, result in enumerate(together):
        assert steps[i][0].action is None and len(steps[i]) == result.steps + 1
        assert steps[i][-1].info["time"] == pytest.approx(result.duration)


def test_a_batch_policy_is_called_for_every_env_and_told_which_still_run():
    envs = [DodgeBallEnv(0, camera_observation=False, time_limit=limit) for limit in (0.1, 0.2)]
    calls = []

    def stop(observations, starts, running):
        calls.append((starts.tolist(), running.tolist(), len(observations)))
        return [2] * len(observations)

    results = play_episodes(envs, stop, [0, 1])
    steps = [r.steps for r in results]
    assert steps[0] < steps[1] == len(calls) and all(r.truncated and not r.terminated for r in results)
    assert [starts for starts, _, _ in calls] == [[True, True]] + [[False, False]] * (len(calls) - 1)
    assert [running for _, running, _ in calls] == [[c < steps[0], True] for c in range(len(calls))]
    assert {n for _, _, n in calls} == {2}


def test_play_episodes_needs_one_seed_per_env():
    with pytest.raises(ValueError, match="one seed per env, got 1 envs and 2 seeds"):
        play_episodes([DodgeBallEnv(1, camera_observation=False)], each_env(make_policy("random"), [0]), [0, 1])


def test_the_seed_rule_numbers_every_episode_once():
    grid = [episode_seed(100, s, k, stride=4) for s in range(3) for k in range(4)]
    assert grid == list(range(100, 112))
    assert episode_seed(7, 0, 5, stride=10) == 12  # one evaluation seed: first + simulation
    with pytest.raises(ValueError, match="simulation 4 is outside 0..3"):
        episode_seed(0, 1, 4, stride=4)
    assert np.unique(grid).size == len(grid)
