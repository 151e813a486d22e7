"""The intrinsic reward: the detector's pain only, never the simulator's ground truth."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from robopain.bodies import DodgeBallBody
from robopain.detect.detector import DetectorSettings, PerturbationDetector
from robopain.detect.dynamics import DynamicsModel, ModelSpec
from robopain.rl.rewards import IntrinsicReward, IntrinsicRewardConfig, thesis_returns
from tests.detect.test_ground_truth_boundary import WithoutGroundTruth


def _detector(threshold: float) -> PerturbationDetector:
    torch.manual_seed(0)
    model = DynamicsModel(15, 5, ModelSpec((16, 16, 16, 16, 16), "tanh", 0.2))
    detector = PerturbationDetector.from_models([model], DetectorSettings("thesis", passes=4))
    detector.set_threshold(threshold)
    return detector


def _episode(env, seed: int = 3, steps: int = 60):
    torch.manual_seed(1)
    env.reset(seed=seed)
    rewards, infos = [], []
    for t in range(steps):
        _, reward, terminated, truncated, info = env.step([0, 4, 2][t % 3])
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(rewards), infos


def test_reward_is_minus_the_scaled_score_when_it_hurts_and_replaces_the_envs_own():
    env = DodgeBallBody().make_env(num_balls=1, reward="ground_truth_hits")
    detector = _detector(threshold=float(np.median(_scores(env))))
    config = IntrinsicRewardConfig(scale=0.5, alive_bonus=0.1)
    rewards, infos = _episode(IntrinsicReward(env, detector, config))
    score = np.array([i["pain_score"] for i in infos])
    pain = np.array([i["pain"] for i in infos])
    assert pain.any() and not pain.all()
    np.testing.assert_allclose(rewards, np.where(pain, -0.5 * score, 0.0) + 0.1)
    np.testing.assert_array_equal(pain, score > detector.threshold)


def test_the_flag_form_costs_the_same_on_every_flagged_step_and_bad_forms_are_refused():
    env = DodgeBallBody().make_env(num_balls=1, reward="ground_truth_hits")
    detector = _detector(threshold=float(np.median(_scores(env))))
    rewards, infos = _episode(IntrinsicReward(env, detector, IntrinsicRewardConfig(scale=2.0, form="flag")))
    pain = np.array([i["pain"] for i in infos])
    assert pain.any() and not pain.all()
    np.testing.assert_array_equal(rewards, np.where(pain, -2.0, 0.0))
    with pytest.raises(ValueError, match="form must be 'score' or 'flag'"):
        IntrinsicRewardConfig(form="binary")


def _scores(env) -> list[float]:
    _, infos = _episode(IntrinsicReward(env, _detector(threshold=1e300)))
    return [i["pain_score"] for i in infos]


def test_the_reward_never_reads_ground_truth():
    """The same episode from an env whose info has no ground-truth keys gives the same rewards."""
    detector = _detector(threshold=1.0)
    plain, _ = _episode(IntrinsicReward(DodgeBallBody().make_env(num_balls=1), detector))
    stripped_env = WithoutGroundTruth(DodgeBallBody().make_env(num_balls=1))
    stripped, _ = _episode(IntrinsicReward(stripped_env, detector))
    np.testing.assert_array_equal(plain, stripped)


def test_thesis_returns_reward_a_painless_trajectory():
    np.testing.assert_allclose(thesis_returns([0, 0, 0], [False] * 3, gamma=0.5), [1.75, 1.5, 1.0])
    np.testing.assert_allclose(thesis_returns([0, -2, 0], [False, True, False], gamma=0.5), [-1.0, -2.0, 0.0])
    with pytest.raises(ValueError, match="gamma"):
        thesis_returns([0], [False], gamma=2)


def test_misuse_is_refused():
    env = DodgeBallBody().make_env(num_balls=1)
    uncalibrated = PerturbationDetector.from_models([DynamicsModel(15, 5, ModelSpec((8,) * 5, "tanh", 0.1))])
    with pytest.raises(ValueError, match="no threshold"):
        IntrinsicReward(env, uncalibrated)
    with pytest.raises(RuntimeError, match="reset"):
        IntrinsicReward(env, _detector(1.0)).step(2)
    with pytest.raises(ValueError, match="scale"):
        IntrinsicRewardConfig(scale=0)


def test_a_threshold_scale_below_one_feels_lighter_transitions_and_old_records_still_match():
    env = DodgeBallBody().make_env(num_balls=1, reward="ground_truth_hits")
    detector = _detector(threshold=float(np.median(_scores(env))))
    config = IntrinsicRewardConfig(threshold_scale=0.5)
    _, infos = _episode(IntrinsicReward(env, detector, config))
    score = np.array([i["pain_score"] for i in infos])
    np.testing.assert_array_equal([i["pain"] for i in infos], score > 0.5 * detector.threshold)
    assert "threshold_scale" not in IntrinsicRewardConfig().record()
    assert config.record()["threshold_scale"] == 0.5
    with pytest.raises(ValueError, match="threshold_scale"):
        IntrinsicRewardConfig(threshold_scale=0.0)
