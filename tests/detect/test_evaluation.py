"""Grading against ground truth: AUROC, trajectory FP/FN, delays, and the evaluation episodes."""

from __future__ import annotations

import itertools
from types import SimpleNamespace

import numpy as np
import pytest

from robopain.detect.evaluation import EvalConfig, EvalTrajectory, auroc, grade, simulate_evaluation
from robopain.study.detect import DetectConfig, handed_on


def _trajectory(contact_steps, length=10, policy="random"):
    impulse = np.zeros(length)
    impulse[list(contact_steps)] = 0.5
    return EvalTrajectory(policy, 0, np.zeros((length + 1, 13)), np.zeros(length, dtype=np.int64), impulse)


def test_auroc_equals_the_pairwise_definition_with_ties():
    rng = np.random.default_rng(0)
    scores = rng.integers(0, 5, size=60).astype(float)  # many ties
    labels = rng.random(60) < 0.3
    pairs = [1.0 if p > n else 0.5 if p == n else 0.0 for p, n in itertools.product(scores[labels], scores[~labels])]
    assert auroc(scores, labels) == pytest.approx(np.mean(pairs))
    assert auroc(np.array([1.0, 2.0]), np.array([False, True])) == 1.0
    assert np.isnan(auroc(np.array([1.0, 2.0]), np.array([True, True])))


def test_grade_counts_trajectories_steps_and_delays():
    trajectories = [_trajectory([3, 4]), _trajectory([5]), _trajectory([]), _trajectory([], policy="stationary")]
    scores = [np.zeros(10) for _ in trajectories]
    scores[0][4] = 9.0  # hit found one step after the first contact
    scores[1][:] = 0.1  # hit missed
    scores[2][7] = 9.0  # false alarm on a collision-free trajectory
    metrics = grade(trajectories, scores, threshold=1.0)
    assert (metrics.hit_trajectories, metrics.false_positives, metrics.false_negatives) == (2, 1, 1)
    assert metrics.delays == [1] and metrics.median_delay_steps == 1.0
    assert metrics.step_precision == pytest.approx(0.5) and metrics.step_recall == pytest.approx(1 / 3)
    assert metrics.per_policy["stationary"] == {"trajectories": 1, "hits": 0, "FP": 0, "FN": 0}
    assert metrics.as_row()["FN %"] == pytest.approx(50.0)
    assert metrics.event_recall == pytest.approx(0.5)  # [3, 4] felt at 4, [5] missed


def test_event_recall_splits_contact_events_by_impulse_and_allows_a_short_grace():
    impulse = np.zeros(40)
    for start, size in ((2, 0.1), (8, 0.2), (14, 1.0), (20, 2.0), (26, 5.0), (32, 9.0)):
        impulse[start : start + 2] = size / 2  # six two-step events, lightest first
    trajectory = EvalTrajectory("random", 0, np.zeros((41, 13)), np.zeros(40, dtype=np.int64), impulse)
    score = np.zeros(40)
    score[[5, 16, 23, 29, 38]] = 9.0  # flags 2 steps after events 0 and 2-4; 3 steps after event 5: too late
    metrics = grade([trajectory], [score], threshold=1.0)
    assert metrics.event_recall == pytest.approx(4 / 6)
    assert metrics.event_recall_by_impulse == [0.5, 1.0, 0.5]


def test_evaluation_episodes_are_seeded_and_carry_contacts():
    config = EvalConfig(simulations=4, policies=("stationary",), seed=5)
    a, b = simulate_evaluation(config), simulate_evaluation(config)
    assert [t.seed for t in a] == [5, 6, 7, 8]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.states, y.states)
        assert len(x.states) == len(x.actions) + 1 == len(x.contact_impulse) + 1
    assert np.all(a[0].actions == 2)


def test_invalid_evaluation_config_is_rejected():
    with pytest.raises(ValueError, match="simulations"):
        EvalConfig(simulations=0)
    with pytest.raises(ValueError, match="unknown policy 'dance'"):
        DetectConfig(evaluate=EvalConfig(policies=("dance",)))


def test_the_detector_handed_on_is_the_ensemble_when_trained_else_the_best_validated_model():
    def model(loss):
        return SimpleNamespace(best_validation_loss=loss)

    singles = {"a": [model(0.3)], "b": [model(0.2)], "c": [model(0.4)]}
    assert handed_on(singles) == "b"
    assert handed_on({**singles, "ensemble2_c": [model(0.5), model(0.4)]}) == "ensemble2_c"
