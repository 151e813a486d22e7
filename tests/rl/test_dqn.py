"""DQN and QRDQN on the pain reward: n-step targets over dictionary observations, training
without ground truth, resumption, and grading a saved model."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

from robopain.rl.dqn import DictNStepReplayBuffer, DQNConfig, dqn_finished, train_dqn
from robopain.rl.logs import read_progress
from robopain.rl.sb3_runs import SB3Agent
from robopain.rl.tasks import make_policy_vec_env
from robopain.study.rl import RLConfig, load_agent
from tests.rl.test_learners import BODY, ONE_BALL, _parameters, _reinforce_venv, trained_blind_to_ground_truth
from tests.rl.test_rewards import _detector

TINY = DQNConfig(
    env_steps=320,
    action_repeat=2,
    num_envs=2,
    buffer_size=64,
    learning_starts=8,
    batch_size=8,
    n_steps=2,
    target_update_interval=8,
    checkpoint_every=160,
    log_episodes=1,
    seed=1,
)  # fmt: skip: each env ends one 134-step episode


def _buffer(n_steps: int, gamma: float, size: int = 8) -> DictNStepReplayBuffer:
    space = spaces.Dict({"x": spaces.Box(-100, 100, (1,), np.float32)})
    return DictNStepReplayBuffer(size, space, spaces.Discrete(2), n_envs=1, n_steps=n_steps, gamma=gamma)


def _fill(buffer: DictNStepReplayBuffer, rewards, dones, truncated=()) -> None:
    for t, (reward, done) in enumerate(zip(rewards, dones, strict=True)):
        info = {"TimeLimit.truncated": t in truncated}
        buffer.add({"x": np.array([[t]])}, {"x": np.array([[t + 1]])}, np.array([0]), np.array([reward]),
                   np.array([done]), [info])  # fmt: skip


def test_n_step_targets_sum_rewards_up_to_an_episode_end_and_the_newest_decision():
    buffer = _buffer(n_steps=3, gamma=0.5)
    _fill(buffer, rewards=[1.0, 2.0, 4.0, 8.0, 16.0, 32.0], dones=[False, False, True, False, False, False])
    samples = buffer._get_samples(np.arange(6))
    returns = samples.rewards.numpy().ravel()
    # from 0: 1 + 0.5*2 + 0.25*4 (three decisions, the third ends the episode); from 2: its own 4 only
    np.testing.assert_allclose(returns, [3.0, 4.0, 4.0, 8 + 8 + 8, 16 + 16, 32.0])
    np.testing.assert_allclose(samples.discounts.numpy().ravel(), [0.125, 0.25, 0.5, 0.125, 0.25, 0.5])
    # the bootstrap observation is the last summed decision's next one; a terminated episode does not bootstrap
    np.testing.assert_array_equal(samples.next_observations["x"].numpy().ravel(), [3, 3, 3, 6, 6, 6])
    np.testing.assert_array_equal(samples.dones.numpy().ravel(), [1, 1, 1, 0, 0, 0])


def test_a_truncated_episode_bootstraps_and_one_step_targets_are_sb3s():
    buffer = _buffer(n_steps=3, gamma=0.9)
    _fill(buffer, rewards=[1.0, 1.0, 1.0, 1.0], dones=[False, True, False, False], truncated=(1,))
    samples = buffer._get_samples(np.array([0]))
    np.testing.assert_allclose(samples.rewards.numpy().ravel(), [1.9])
    assert samples.dones.item() == 0 and samples.discounts.item() == pytest.approx(0.81)
    one_step = _buffer(n_steps=1, gamma=0.9)
    _fill(one_step, rewards=[1.0, 2.0, 3.0], dones=[False, True, False])
    plain = one_step._get_samples(np.arange(3))
    np.testing.assert_allclose(plain.rewards.numpy().ravel(), [1.0, 2.0, 3.0])
    np.testing.assert_allclose(plain.discounts.numpy().ravel(), 0.9)
    np.testing.assert_array_equal(plain.dones.numpy().ravel(), [0, 1, 0])


def test_a_full_buffer_never_sums_across_its_write_position():
    buffer = _buffer(n_steps=3, gamma=1.0, size=4)
    _fill(buffer, rewards=[1.0, 2.0, 4.0, 8.0, 16.0, 32.0], dones=[False] * 6)  # 16 and 32 overwrite 1 and 2
    returns = buffer._get_samples(np.arange(4)).rewards.numpy().ravel()
    np.testing.assert_allclose(returns, [16 + 32, 32, 4 + 8 + 16, 8 + 16 + 32])


@pytest.mark.parametrize("algorithm", ["dqn", "qrdqn"])
def test_dqn_trains_on_pain_without_ground_truth_resumes_and_is_graded_from_its_files(tmp_path, algorithm):
    detector = _detector(threshold=1.0)
    config = DQNConfig(**{**TINY.__dict__, "algorithm": algorithm, "quantiles": 5})

    def train(venv, config, out_dir):
        return train_dqn(venv, config, out_dir, device="cpu").policy

    plain = trained_blind_to_ground_truth(train, config, detector, tmp_path)
    assert dqn_finished(config, tmp_path / "plain")
    assert list((tmp_path / "plain" / "checkpoints").glob("model_*_steps.zip"))
    assert np.isfinite(read_progress(tmp_path / "plain")["train/loss"]).all()
    torch.manual_seed(0)
    again = train_dqn(_reinforce_venv(detector, False), config, tmp_path / "plain", device="cpu")  # finished: loaded
    for a, b in zip(_parameters(plain), _parameters(again.policy), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="other settings"):
        longer = DQNConfig(**{**config.__dict__, "env_steps": 640})
        train_dqn(_reinforce_venv(detector, False), longer, tmp_path / "plain")
    agent = load_agent("saved", tmp_path / "plain" / "model.zip", RLConfig(task=ONE_BALL), BODY)
    assert isinstance(agent, SB3Agent) and agent.needs_camera and agent.model.action_repeat == 2
    venv = make_policy_vec_env(ONE_BALL, BODY, 2, 0)
    for a, b in zip(_parameters(plain), _parameters(agent.model.policy), strict=True):  # the trained weights
        np.testing.assert_array_equal(a, b)
    assert agent.act(venv.reset(), np.ones(2, dtype=bool)).shape == (2,)


@pytest.mark.parametrize(
    "override, message",
    [
        ({"algorithm": "sac"}, "'dqn' or 'qrdqn'"),
        ({"n_steps": 0}, "dqn.n_steps must be an integer >= 1"),
        ({"learning_starts": -1}, "dqn.learning_starts must be an integer >= 0"),
        ({"exploration_final_eps": 1.5}, "exploration_final_eps must be a probability"),
        ({"gamma": 2.0}, "dqn.gamma"),
        ({"action_repeat": 0}, "action_repeat"),
    ],
)
def test_bad_dqn_settings_are_refused_with_the_setting_named(override, message):
    with pytest.raises(ValueError, match=message):
        DQNConfig(**override)


def test_the_dqn_thesis_profile_trains_dqn_on_the_thesis_task_by_flagged_pain():
    from robopain.study.rl import RL_PROFILES, _learner_config

    config = RL_PROFILES.load("dqn-thesis", None, [])
    assert config.learners == ("dqn_cnn",) and config.task.task == "thesis" and config.reward.form == "flag"
    settings = _learner_config(config, "dqn_cnn")
    assert settings.env_steps == 1_000_000 and settings.n_steps == 3 and settings.decisions == 250_000
    assert (
        _learner_config(RL_PROFILES.load("dqn-thesis", None, ["learners=['qrdqn_cnn']"]), "qrdqn_cnn").algorithm
        == "qrdqn"
    )
