"""Task against pain on the Rotating Bar: the task-plus-pain reward, the learners, the grading."""

from __future__ import annotations

import json
from dataclasses import asdict

import mujoco
import numpy as np
import pytest
import torch

from robopain.bodies import ArmBody
from robopain.cli import main
from robopain.config import load_config
from robopain.detect.detector import DetectorSettings, PerturbationDetector
from robopain.detect.dynamics import DynamicsModel, ModelSpec
from robopain.rl.bar_task import BarTaskConfig, make_bar_vec_env
from robopain.rl.ppo import train_ppo
from robopain.rl.rewards import IntrinsicRewardConfig, VecIntrinsicReward
from robopain.study.bar_rl import BarRLConfig, run_bar_rl
from tests.detect.test_bar_detection import WithoutGroundTruth
from tests.rl.test_rewards import _detector

BODY = ArmBody()
TASK = BarTaskConfig()
TINY = [
    "seeds=[0]",
    "ppo.env_steps=256",
    "ppo.num_envs=2",
    "ppo.n_steps=64",
    "ppo.batch_size=64",
    "ppo.n_epochs=1",
    "evaluation.simulations=2",
    "evaluation.num_envs=2",
]


def arm_detector(threshold: float = 1.0) -> PerturbationDetector:
    """An untrained (but calibrated-looking) detector of the arm's 17-D state and 4 joint targets."""
    torch.manual_seed(0)
    model = DynamicsModel(17, 0, ModelSpec((16, 16, 16, 16, 16), "tanh", 0.2), action_size=4)
    detector = PerturbationDetector.from_models([model], DetectorSettings("thesis", passes=4))
    detector.set_threshold(threshold)
    detector.metadata = {"body": "rotating_bar", "env": asdict(BODY)}
    return detector


def _rollout(venv, steps: int = 40):
    rng = np.random.default_rng(0)
    observations = venv.reset()
    out = []
    for t in range(steps):
        actions = rng.uniform(-1, 1, (venv.num_envs, 4)).astype(np.float32)
        torch.manual_seed(t)
        next_observations, rewards, dones, infos = venv.step(actions)
        out.append((observations["state"].copy(), actions, next_observations["state"].copy(), rewards, dones, infos))
        observations = next_observations
    return out


def test_task_plus_pain_reward_is_the_task_reward_plus_the_detectors_pain_and_reads_no_ground_truth():
    detector = arm_detector()
    config = IntrinsicRewardConfig(scale=0.5, task_weight=1.0)
    plain = _rollout(make_bar_vec_env(TASK, BODY, 2, seed=4))
    with_pain = _rollout(VecIntrinsicReward(make_bar_vec_env(TASK, BODY, 2, seed=4), detector, config))
    flagged_any = False
    for t, (step, wrapped) in enumerate(zip(plain, with_pain, strict=True)):
        s, a, s_next, task, dones, _ = step
        rewards, infos = wrapped[3], wrapped[5]
        if dones.any():
            continue  # the next state of an ended episode is in terminal_observation
        torch.manual_seed(t)
        scores = detector.raw_scores(s, a, s_next)
        flagged = scores > detector.threshold
        flagged_any |= bool(flagged.any())
        np.testing.assert_allclose(rewards, task + np.where(flagged, -0.5 * scores, 0.0), rtol=1e-5)
        assert [i["pain"] for i in infos] == flagged.tolist()
    assert flagged_any

    class StrippedTask(BarTaskConfig):
        def make_env(self, body, camera=None):
            return WithoutGroundTruth(super().make_env(body, camera))

    stripped = _rollout(VecIntrinsicReward(make_bar_vec_env(StrippedTask(), BODY, 2, seed=4), detector, config))
    for a, b in zip(with_pain, stripped, strict=True):
        np.testing.assert_array_equal(a[3], b[3])


def test_rl_bar_trains_both_learners_grades_them_and_reuses_finished_runs(tmp_path, capsys):
    detector = arm_detector()
    detector.save(tmp_path / "arm_detector.pt")
    out = tmp_path / "rl-bar"
    args = ["rl", "bar", "--detector", str(tmp_path / "arm_detector.pt"), "--out", str(out)]
    assert main([*args, *(a for o in TINY for a in ("--set", o))]) == 0
    assert "task_pain against task" in capsys.readouterr().out
    model = out / "task_pain" / "seed_0" / "model.zip"
    stamp = model.stat().st_mtime_ns
    reloaded = PerturbationDetector.load(tmp_path / "arm_detector.pt")
    result = run_bar_rl(load_config(BarRLConfig, None, TINY), reloaded, out)
    assert model.stat().st_mtime_ns == stamp  # finished: loaded, not trained again
    agents = result.summary["agents"]
    assert set(agents) == {"task", "task_pain", "reach", "stationary"}
    assert agents["reach"]["success"] > 0 and agents["stationary"]["strikes"] == 0
    assert "strike_reduction" in result.summary["comparison"]
    assert "| task_pain |" in (out / "evaluation.md").read_text()
    recorded = json.loads((out / "evaluation.json").read_text())["provenance"]
    assert recorded["dependencies"]["mujoco"] == mujoco.__version__  # what the figures depend on


def test_a_detector_of_another_body_a_missing_one_or_a_bad_config_is_refused(tmp_path, capsys):
    assert main(["rl", "bar", "--detector", str(tmp_path / "none.pt"), "--out", str(tmp_path)]) == 2
    assert "detect run --body rotating-bar" in capsys.readouterr().out
    with pytest.raises(ValueError, match="another body"):
        run_bar_rl(load_config(BarRLConfig, None, TINY), _detector(1.0), tmp_path)
    with pytest.raises(ValueError, match="learners"):
        BarRLConfig(learners=("dance",))
    with pytest.raises(ValueError, match="task_weight"):
        BarRLConfig(pain=IntrinsicRewardConfig(task_weight=0.0))


def test_the_image_observation_trains_ppo_through_sb3s_own_extractor(tmp_path):
    task = BarTaskConfig(observation="image", image_size=40)
    venv = make_bar_vec_env(task, BODY, 2, seed=1)
    observations = venv.reset()
    assert set(observations) == {"image", "state", "target"} and observations["image"].shape == (2, 40, 40, 3)
    config = load_config(BarRLConfig, None, TINY).ppo
    model = train_ppo(venv, config, tmp_path)
    assert model.num_timesteps >= config.env_steps
    assert "NatureCNN" in type(model.policy.features_extractor.extractors["image"]).__name__


def test_the_pain_warm_up_fades_the_pain_in_and_a_resumed_learner_continues_it(tmp_path):
    detector = arm_detector(threshold=1e-6)  # every transition hurts
    config = IntrinsicRewardConfig(scale=0.5, task_weight=1.0, warmup_steps=40)
    plain = _rollout(make_bar_vec_env(TASK, BODY, 2, seed=4), steps=30)
    venv = VecIntrinsicReward(make_bar_vec_env(TASK, BODY, 2, seed=4), detector, config)
    with_pain = _rollout(venv, steps=30)
    for t, (step, wrapped) in enumerate(zip(plain, with_pain, strict=True)):
        task, rewards, infos = step[3], wrapped[3], wrapped[5]
        pain = np.array([i["pain_score"] for i in infos])
        assert all(i["pain"] for i in infos)
        weight = min(1.0, 2 * t / 40)  # two envs: 2 env steps per vector step
        np.testing.assert_allclose(rewards, task - weight * 0.5 * pain, rtol=1e-5, atol=1e-6)
    assert venv.env_steps == 60 and config.pain_weight(60) == 1.0 and config.pain_weight(10) == 0.25
    ppo = load_config(BarRLConfig, None, TINY).ppo
    train_ppo(VecIntrinsicReward(make_bar_vec_env(TASK, BODY, 2, seed=1), detector, config), ppo, tmp_path)
    resumed = VecIntrinsicReward(make_bar_vec_env(TASK, BODY, 2, seed=1), detector, config)
    model = train_ppo(resumed, ppo, tmp_path)  # finished: loaded, its clock set to the steps trained
    assert resumed.env_steps == model.num_timesteps >= ppo.env_steps
    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match="warmup_steps"):
            IntrinsicRewardConfig(warmup_steps=bad)
