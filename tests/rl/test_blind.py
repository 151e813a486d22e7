"""The blind learner ``ppo_blind``: PPO on proprioception and the last action, trained and
graded without a camera, on the pain reward alone."""

from __future__ import annotations

import json

import numpy as np

from robopain.rl.evaluation import EvaluationConfig
from robopain.rl.ppo import PPOConfig, train_ppo
from robopain.rl.sb3_runs import SB3Agent
from robopain.rl.tasks import make_policy_vec_env
from robopain.study.rl import RL_PROFILES, RLConfig, load_agent, run_rl
from tests.rl.test_learners import BODY, ONE_BALL, _parameters, _reinforce_venv
from tests.rl.test_rewards import _detector

TINY_PPO = {"env_steps": 64, "num_envs": 2, "n_steps": 16, "batch_size": 16, "n_epochs": 1, "seed": 1}


def test_blind_policy_envs_observe_state_and_last_action_and_render_nothing():
    venv = make_policy_vec_env(ONE_BALL, BODY, 2, 0, camera=False)
    observations = venv.reset()
    assert set(observations) == {"state", "last_action"}
    assert observations["state"].shape == (2, len(BODY.state_labels))
    assert not any(env.unwrapped.camera_observation for env in venv.envs)
    observations, *_ = venv.step(np.array([0, 4]))
    assert observations["last_action"].tolist() == [[1, 0, 0, 0, 0], [0, 0, 0, 0, 1]]
    venv.close()


def test_blind_ppo_learns_the_same_without_any_ground_truth_and_asks_for_no_camera(tmp_path):
    detector = _detector(threshold=1.0)
    config = PPOConfig(extractor="combined", **TINY_PPO)
    plain = train_ppo(_reinforce_venv(detector, False, camera=False), config, tmp_path / "plain")
    stripped = train_ppo(_reinforce_venv(detector, True, camera=False), config, tmp_path / "stripped")
    for a, b in zip(_parameters(plain.policy), _parameters(stripped.policy), strict=True):
        np.testing.assert_array_equal(a, b)
    assert not SB3Agent(plain, "ppo_blind").needs_camera
    camera = train_ppo(_reinforce_venv(detector, False), PPOConfig(**TINY_PPO), tmp_path / "camera")
    assert SB3Agent(camera, "ppo_cnn").needs_camera


def test_the_rl_stage_trains_and_grades_ppo_blind_and_regrades_its_saved_model(tmp_path):
    detector = _detector(threshold=1.0).save(tmp_path / "detector.pt")
    config = RLConfig(
        task=ONE_BALL,
        learners=("ppo_blind",),
        ppo=PPOConfig(**TINY_PPO),
        evaluation=EvaluationConfig(seeds=1, simulations=2, num_envs=2),
        baselines=("4",),
        oracle=False,
    )
    result = run_rl(config, detector, tmp_path / "rl")
    learner = tmp_path / "rl" / "learners" / "ppo_blind"
    assert json.loads((learner / "learner.json").read_text())["settings"]["extractor"] == "combined"
    assert set(result.evaluations) == {"4", "ppo_blind"}
    saved = load_agent("saved", learner / "model.zip", config, BODY)
    assert not saved.needs_camera
    regraded = run_rl(config, detector, tmp_path / "rl", train=False, saved_policies={"saved": learner / "model.zip"})
    np.testing.assert_array_equal(regraded.evaluations["saved"].hits, result.evaluations["ppo_blind"].hits)


def test_the_blind_profile_is_the_recipe_the_readme_reports():
    config = RL_PROFILES.load("blind", None, [])
    assert config.learners == ("ppo_blind",) and config.training_start_spread == 1.2
    ppo = config.ppo
    assert (ppo.env_steps, ppo.action_repeat, ppo.ent_coef, ppo.ent_anneal) == (3_000_000, 4, 0.05, 0.7)
    assert (config.evaluation.seeds, config.evaluation.simulations) == (10, 50)
