"""No part of detector training or calibration, or of anticipator training, reads contact ground truth.

Two proofs: (1) the safe data are collected from an environment whose ``info``
carries no ground truth at all, and give the same file; (2) the whole detect stage,
run once with the evaluation episodes' true contacts and once with those contacts
scrambled, trains identical models and calibrates identical thresholds - only the
rows graded with ground truth (and the thesis' ground-truth threshold) change.
The anticipator's videos keep ground truth in a group of their own: (3) with that
group deleted, the videos load and train identical anticipators (their labels are
the detector's flags; test_videos proves those come from proprioception alone).
"""

from __future__ import annotations

import json

import gymnasium as gym
import h5py
import numpy as np
import pytest

from robopain.anticipate.anticipator import AnticipatorSpec
from robopain.anticipate.training import AnticipationTrainConfig, train_anticipator
from robopain.anticipate.videos import VideoDataError, load_video_ground_truth, load_videos
from robopain.bodies import DodgeBallBody
from robopain.config import load_config
from robopain.data.transitions import CollectConfig, collect_transitions
from robopain.detect import evaluation
from robopain.detect.detector import PerturbationDetector
from robopain.sim.dodgeball import GROUND_TRUTH_INFO_KEYS
from robopain.study import detect
from tests.fixtures import TINY_DETECT, same_weights


class WithoutGroundTruth(gym.Wrapper):
    """Deletes every ground-truth key from ``info``: code that reads one fails with KeyError."""

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        return observation, self._strip(info)

    def step(self, action):
        *out, info = self.env.step(action)
        return (*out, self._strip(info))

    @staticmethod
    def _strip(info):
        return {k: v for k, v in info.items() if k not in GROUND_TRUTH_INFO_KEYS}


def test_collection_needs_no_ground_truth(tmp_path, monkeypatch):
    config = CollectConfig(transitions=4800, num_envs=2, seed=1, validation_fraction=0.3, test_fraction=0.3)
    plain = collect_transitions(config, tmp_path / "plain.h5")
    original = DodgeBallBody.make_env
    monkeypatch.setattr(DodgeBallBody, "make_env", lambda self, *a, **k: WithoutGroundTruth(original(self, *a, **k)))
    stripped = collect_transitions(config, tmp_path / "stripped.h5")
    with h5py.File(plain.path) as a, h5py.File(stripped.path) as b:
        for name in ("state", "action", "next_state"):
            np.testing.assert_array_equal(a[name][:], b[name][:])


def test_training_and_calibration_do_not_depend_on_ground_truth(tmp_path, monkeypatch):
    config = load_config(detect.DetectConfig, None, [*TINY_DETECT, "models.ensemble=2"])
    true_result = detect.run_detect(config, tmp_path / "true")

    real_simulate = evaluation.simulate_evaluation

    def scrambled(*args, **kwargs):
        rng = np.random.default_rng(123)
        out = []
        for t in real_simulate(*args, **kwargs):
            impulse = rng.permutation(t.contact_impulse) if rng.random() < 0.5 else np.zeros_like(t.contact_impulse)
            out.append(evaluation.EvalTrajectory(t.policy, t.seed, t.states, t.actions, impulse))
        return out

    monkeypatch.setattr(detect, "simulate_evaluation", scrambled)
    fake_result = detect.run_detect(config, tmp_path / "fake")

    for name in sorted(p.name for p in (tmp_path / "true" / "detectors").iterdir()):
        a = PerturbationDetector.load(tmp_path / "true" / "detectors" / name)
        b = PerturbationDetector.load(tmp_path / "fake" / "detectors" / name)
        assert a.threshold == b.threshold, name  # our threshold: from safe data only
        for x, y in zip(a.belief.models(), b.belief.models(), strict=True):
            assert same_weights(x, y)

    def ours(rows):
        return [(r["belief"], r["score"], r["threshold"]) for r in rows if r["threshold rule"].startswith("ours")]

    assert ours(true_result.rows) == ours(fake_result.rows)
    assert true_result.selected == fake_result.selected
    assert true_result.selected[0].startswith("ensemble2_")  # the ensemble is handed on when trained
    assert len(PerturbationDetector.load(tmp_path / "true" / "detector.pt").belief.models()) == 2
    assert {row["belief"] for row in true_result.rows if row["ensemble"]}  # the ensemble was checked too
    graded = [(r["FN"], r["FP"], r["hits"]) for r in true_result.rows]
    assert graded != [(r["FN"], r["FP"], r["hits"]) for r in fake_result.rows]  # the grading did see the change
    report = json.loads((tmp_path / "true" / "evaluation.json").read_text())
    assert report["selected"] == "_".join(true_result.selected)
    # the default point belief scores the normalised detectors; the thesis score keeps its sampled belief
    detectors = tmp_path / "true" / "detectors"
    assert {PerturbationDetector.load(p).settings.belief for p in detectors.glob("*_normalised.pt")} == {"point"}
    assert {PerturbationDetector.load(p).settings.belief for p in detectors.glob("*_thesis.pt")} == {"sampled"}


def test_anticipator_training_never_opens_the_videos_ground_truth(videos, tmp_path):
    """Videos with their ground-truth group deleted load, and train identical anticipators."""
    stripped = tmp_path / "stripped.h5"
    stripped.write_bytes(videos.path.read_bytes())
    with h5py.File(stripped, "a") as handle:
        del handle["ground_truth"]
    without = load_videos(stripped)
    config = AnticipationTrainConfig(epochs=1, window_frames=4)
    spec = AnticipatorSpec(channels=(2, 2, 2))
    for mode in ("stateful", "window"):
        a = train_anticipator(videos.videos("train"), videos.videos("validation"), spec, mode, config)
        b = train_anticipator(without.videos("train"), without.videos("validation"), spec, mode, config)
        assert same_weights(a.model, b.model) and a.history[0]["train_loss"] == b.history[0]["train_loss"]
    with pytest.raises(VideoDataError, match="corrupt"):
        load_video_ground_truth(stripped)
