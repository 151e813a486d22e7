"""Pain on an arm: the detection study on the Rotating Bar's arm (safe data, detector, grading)."""

from __future__ import annotations

import json

import gymnasium as gym
import h5py
import numpy as np

from robopain.bodies import ArmBody
from robopain.cli import main
from robopain.data.transitions import collect_transitions, load_transitions
from robopain.detect.detector import PerturbationDetector
from robopain.sim.rotating_bar import GROUND_TRUTH_INFO_KEYS
from robopain.study.bar_detect import BarCollectConfig

SMALL_ARM = BarCollectConfig(transitions=6400, num_envs=2, seed=2)


class WithoutGroundTruth(gym.Wrapper):
    """Deletes the bar's ground truth from ``info``: code that reads it fails with KeyError."""

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        return observation, {k: v for k, v in info.items() if k not in GROUND_TRUTH_INFO_KEYS}

    def step(self, action):
        *out, info = self.env.step(action)
        return (*out, {k: v for k, v in info.items() if k not in GROUND_TRUTH_INFO_KEYS})


def test_arm_safe_data_hold_continuous_joint_targets_and_need_no_ground_truth(tmp_path, monkeypatch):
    data = collect_transitions(SMALL_ARM, tmp_path / "arm.h5")
    train = data.splits["train"]
    assert train.state.shape[1] == 17 and data.state_labels[0] == "arm0_yaw_q"
    assert train.action.dtype == np.float32 and train.action.shape[1] == 4
    assert np.abs(train.action).max() <= 1.0
    repeats = np.mean(np.all(train.action[1:] == train.action[:-1], axis=1))
    assert 0.5 < repeats < 0.95  # held for 1-8 steps
    assert data.attrs["env"]["bar"] is False and data.attrs["action_size"] == 4
    original = ArmBody.make_env
    monkeypatch.setattr(ArmBody, "make_env", lambda self, *a, **k: WithoutGroundTruth(original(self, *a, **k)))
    stripped = collect_transitions(SMALL_ARM, tmp_path / "stripped.h5")
    with h5py.File(data.path) as a, h5py.File(stripped.path) as b:
        for name in ("state", "action", "next_state"):
            np.testing.assert_array_equal(a[name][:], b[name][:])


def test_nan_arm_actions_are_detected_as_corruption(tmp_path):
    path = tmp_path / "arm.h5"
    collect_transitions(SMALL_ARM, path)
    with h5py.File(path, "a") as handle:
        handle["action"][3, 1] = np.nan
    try:
        load_transitions(path)
    except ValueError as error:
        assert "actions hold NaN" in str(error)
    else:
        raise AssertionError("a NaN action was not detected")


def test_detect_run_on_the_arm_flags_bar_strikes(tmp_path, capsys):
    out = tmp_path / "bar-detect"
    overrides = ["collect.transitions=8000", "models.train.epochs=5", "noise.epochs=3", "passes=16",
                 "evaluate.simulations=5"]  # fmt: skip
    args = ["detect", "run", "--body", "rotating-bar", "--out", str(out)]
    assert main([*args, *(a for o in overrides for a in ("--set", o))]) == 0
    assert "Rotating Bar episodes" in capsys.readouterr().out
    report = json.loads((out / "evaluation.json").read_text())
    ours = [r for r in report["rows"] if r["threshold rule"].startswith("ours") and r["score"] == "normalised"][0]
    assert ours["hits"] >= 5 and ours["AUROC"] > 0.65  # strikes stand out even after 5 epochs on 8k transitions
    assert "bar touched the robot" in (out / "evaluation.md").read_text()
    detector = PerturbationDetector.load(out / "detector.pt")
    assert isinstance(detector.env_config(), ArmBody)
    assert detector.belief.state_size == 17
    assert main(["detect", "evaluate", "--detector", str(out / "detector.pt"), "--simulations", "2"]) == 0
    assert "reach: 2 episodes" in capsys.readouterr().out
