"""Exploration aids: action repeat (decisions held for k control steps, in training and in
grading) and exploring starts (training episodes starting anywhere on the lane)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from robopain.rl.action_repeat import RepeatedActions, VecActionRepeat
from robopain.rl.logs import env_steps, read_progress
from robopain.rl.ppo import AnnealEntropy, PPOConfig, train_ppo
from robopain.rl.reinforce import ReinforceConfig, train_reinforce
from robopain.rl.sb3_runs import SB3Agent
from robopain.study.rl import RLConfig, _learner_settings, load_agent
from tests.rl.test_learners import BODY, ONE_BALL, _reinforce_venv
from tests.rl.test_rewards import _detector


class CountingEnv(gym.Env):
    """Reward = the action taken; the observation counts the steps of the episode."""

    observation_space = gym.spaces.Box(0, np.inf, (1,), np.float32)
    action_space = gym.spaces.Discrete(5)

    def __init__(self, episode_length: int) -> None:
        self.episode_length = episode_length
        self.steps_taken = 0  # over all episodes

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self._t += 1
        self.steps_taken += 1
        return np.array([self._t], np.float32), float(action), self._t >= self.episode_length, False, {}


def test_a_decision_is_held_for_k_steps_with_their_rewards_summed_and_ends_with_any_episode():
    short, long = CountingEnv(4), CountingEnv(100)
    venv = VecActionRepeat(DummyVecEnv([lambda: short, lambda: long]), 3)
    venv.reset()
    observations, rewards, dones, infos = venv.step(np.array([1, 2]))
    assert short.steps_taken == long.steps_taken == 3
    np.testing.assert_array_equal(rewards, [3, 6])
    np.testing.assert_array_equal(observations[:, 0], [3, 3])
    assert not dones.any() and [i["control_steps"] for i in infos] == [3, 3]
    # the short episode ends one step into the next decision: it ends there for both envs
    observations, rewards, dones, infos = venv.step(np.array([2, 1]))
    np.testing.assert_array_equal(rewards, [2, 1])
    np.testing.assert_array_equal(dones, [True, False])
    assert [i["control_steps"] for i in infos] == [1, 1]
    assert infos[0]["terminal_observation"][0] == 4 and observations[0, 0] == 0  # reset by the vector env
    assert long.steps_taken == 4


class HurtOnceEnv(CountingEnv):
    """Reports ``info["pain"]`` like the reward wrapper: True at the second step only."""

    def step(self, action):
        observation, reward, terminated, truncated, info = super().step(action)
        return observation, reward, terminated, truncated, {"pain": self._t == 2}


def test_a_decision_hurts_if_any_of_its_steps_did():
    venv = VecActionRepeat(DummyVecEnv([lambda: HurtOnceEnv(100), lambda: CountingEnv(100)]), 3)
    venv.reset()
    _, _, _, infos = venv.step(np.array([0, 0]))  # steps 1-3: the second hurt
    assert infos[0]["pain"] is True and "pain" not in infos[1]  # no key where the env reports none
    _, _, _, infos = venv.step(np.array([0, 0]))  # steps 4-6
    assert infos[0]["pain"] is False


def test_policy_gradient_with_a_repeat_counts_env_steps_and_its_agent_holds_decisions(tmp_path, monkeypatch):
    detector = _detector(threshold=1.0)
    config = ReinforceConfig(network="cnn", env_steps=480, num_envs=2, episodes_per_update=2, action_repeat=2)
    venv = _reinforce_venv(detector, False)
    control_steps, step_wait = [], venv.venv.step_wait  # the vector env under the pain reward
    monkeypatch.setattr(venv.venv, "step_wait", lambda: control_steps.append(1) or step_wait())
    train_reinforce(venv, config, tmp_path)
    counters = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["counters"]
    assert counters["env_steps"] == 2 * len(control_steps) >= 480  # 2 envs: control steps, not decisions
    agent = load_agent("reinforce_cnn", tmp_path / "checkpoint.pt", RLConfig(task=ONE_BALL), BODY)
    calls = []
    forward = agent.network.forward
    monkeypatch.setattr(agent.network, "forward", lambda *a, **k: calls.append(1) or forward(*a, **k))
    venv = _reinforce_venv(detector, False)
    observations, starts = venv.reset(), np.ones(2, dtype=bool)
    for _ in range(6):
        observations, _, starts, _ = venv.step(agent.act(observations, starts))
    assert len(calls) == 3
    with pytest.raises(ValueError, match="action_repeat"):
        ReinforceConfig(action_repeat=0)


def test_a_repeating_agent_decides_every_k_steps_and_afresh_at_an_episode_start():
    decisions = []

    def decide(observations, starts):
        decisions.append(len(decisions))
        return np.full(len(starts), len(decisions) - 1)

    repeat = RepeatedActions(3)
    starts = [[True, True], *[[False, False]] * 4, [False, True], [False, False]]
    actions = [int(repeat.act(decide, {}, np.array(s))[0]) for s in starts]
    assert actions == [0, 0, 0, 1, 1, 2, 2]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_an_action_repeat_that_is_not_a_positive_integer_is_refused(bad):
    with pytest.raises(ValueError, match="action_repeat"):
        PPOConfig(action_repeat=bad)
    with pytest.raises(ValueError, match="action_repeat"):
        RepeatedActions(bad)


def test_ppo_trained_with_a_repeat_counts_env_steps_and_its_saved_policy_holds_decisions(tmp_path, monkeypatch):
    detector = _detector(threshold=1.0)
    config = PPOConfig(env_steps=64, action_repeat=2, num_envs=2, n_steps=8, batch_size=16, n_epochs=1, seed=1)
    model = train_ppo(_reinforce_venv(detector, False), config, tmp_path)
    assert model.num_timesteps == 32  # decisions: 64 env steps / 2
    assert env_steps(tmp_path, read_progress(tmp_path))[-1] == 64  # what the training curves plot
    agent = load_agent("ppo_cnn", tmp_path / "model.zip", RLConfig(task=ONE_BALL), BODY)  # the task it learned
    assert isinstance(agent, SB3Agent) and agent.model.action_repeat == 2
    with pytest.raises(ValueError, match="the task it was trained on"):
        load_agent("ppo_cnn", tmp_path / "model.zip", RLConfig(), BODY)  # 64 x 64 frames, not 16 x 16
    calls = []
    predict = agent.model.predict
    monkeypatch.setattr(agent.model, "predict", lambda *a, **k: calls.append(1) or predict(*a, **k))
    venv = _reinforce_venv(detector, False)
    observations = venv.reset()
    starts = np.ones(2, dtype=bool)
    for _ in range(6):  # one-ball episodes last longer than 6 steps
        actions = agent.act(observations, starts)
        observations, _, starts, _ = venv.step(actions)
        assert not starts.any()
    assert len(calls) == 3  # a decision every other step


def test_exploring_starts_are_recorded_with_a_learner_only_when_used_and_checked():
    detector = _detector(threshold=1.0)
    plain = _learner_settings(RLConfig(), "ppo_cnn", detector)
    assert "training_start_spread" not in plain["task"]  # learners trained before the option still resume
    spread = _learner_settings(RLConfig(training_start_spread=1.0), "ppo_cnn", detector)
    assert spread["task"]["training_start_spread"] == 1.0
    with pytest.raises(ValueError, match="training_start_spread"):
        RLConfig(training_start_spread=-1.0)


def test_an_annealed_entropy_bonus_falls_to_zero_over_its_fraction_of_training(tmp_path):
    detector = _detector(threshold=1.0)
    config = PPOConfig(env_steps=64, num_envs=2, n_steps=8, batch_size=16, n_epochs=1, ent_coef=0.05, ent_anneal=0.5)
    model = train_ppo(_reinforce_venv(detector, False), config, tmp_path)
    assert model.ent_coef == 0.0  # reached at 32 of 64 steps
    halfway = AnnealEntropy(0.05, 100)
    halfway.model = type("Model", (), {"num_timesteps": 50, "ent_coef": 0.05})()
    halfway._on_step()
    assert halfway.model.ent_coef == pytest.approx(0.025)
    with pytest.raises(ValueError, match="ent_anneal"):
        PPOConfig(ent_anneal=1.5)
