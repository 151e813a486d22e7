"""Torch threads beside a vector env's workers: fewer while the workers step, all while the learner trains."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.policies import MultiInputActorCriticPolicy
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

from robopain.rl import threads as threads_module
from robopain.rl.batched_vec_env import BatchedVecEnv
from robopain.rl.observations import PolicyObservation
from robopain.rl.ppo import PPOConfig
from robopain.rl.rewards import VecIntrinsicReward
from robopain.rl.sb3_runs import train_sb3
from robopain.rl.threads import env_worker_processes, threads_beside_workers, torch_threads
from robopain.sim import DodgeBallEnv
from tests.rl.test_rewards import _detector

STATE_ONLY = functools.partial(DodgeBallEnv, 1, camera_observation=False, time_limit=0.4)


def policy_env():
    env = DodgeBallEnv(1, camera_observation=False, wheel_encoders=True, time_limit=0.4)
    return PolicyObservation(env, frames=False)


@pytest.fixture
def two_threads():
    """Torch on two threads for the test (the suite runs each worker on one), on a machine of two CPUs."""
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(before)


def test_worker_processes_are_found_through_wrappers():
    assert env_worker_processes(DummyVecEnv([STATE_ONLY] * 2)) == 0
    batched = BatchedVecEnv([STATE_ONLY] * 3, workers=2)
    try:
        assert env_worker_processes(VecNormalize(VecMonitor(batched))) == 2
    finally:
        batched.close()
    assert env_worker_processes(BatchedVecEnv([STATE_ONLY] * 2, workers=0)) == 0


@pytest.mark.parametrize(
    "cpus, workers, threads, expected",
    [(2, 1, 2, 1), (2, 0, 2, 2), (2, 8, 2, 1), (4, 1, 2, 2), (4, 2, 4, 2), (2, 1, 1, 1)],
)
def test_threads_are_the_cpus_the_workers_leave_and_at_least_one(monkeypatch, cpus, workers, threads, expected):
    monkeypatch.setattr(threads_module, "available_cpus", lambda: cpus)
    monkeypatch.setattr(threads_module, "env_worker_processes", lambda venv: workers)
    assert threads_beside_workers(object(), threads) == expected


def test_torch_threads_restores_the_count_even_after_an_error(two_threads):
    with pytest.raises(RuntimeError, match="inside"), torch_threads(1):
        assert torch.get_num_threads() == 1
        raise RuntimeError("inside")
    assert torch.get_num_threads() == 2


def test_the_pain_reward_scores_on_the_cpus_the_workers_leave(monkeypatch, two_threads):
    monkeypatch.setattr(threads_module, "available_cpus", lambda: 2)
    detector = _detector(threshold=1.0)
    seen = []
    scores = detector.running_scores
    monkeypatch.setattr(detector, "running_scores", lambda *args: seen.append(torch.get_num_threads()) or scores(*args))
    batched = VecIntrinsicReward(BatchedVecEnv([policy_env] * 2, workers=1), detector)
    plain = VecIntrinsicReward(DummyVecEnv([policy_env] * 2), detector)
    try:
        for venv, expected in ((batched, 1), (plain, 2)):
            seen.clear()
            venv.reset()
            venv.step(np.array([0, 4]))
            assert seen == [expected] and torch.get_num_threads() == 2
    finally:
        batched.close()
        plain.close()


def test_an_sb3_learner_collects_on_the_cpus_the_workers_leave_and_trains_on_all(monkeypatch, two_threads, tmp_path):
    monkeypatch.setattr(threads_module, "available_cpus", lambda: 2)
    while_collecting, while_training = set(), set()

    train, forward = PPO.train, MultiInputActorCriticPolicy.forward  # patched on the classes: the model is saved
    monkeypatch.setattr(PPO, "train", lambda self: while_training.add(torch.get_num_threads()) or train(self))
    monkeypatch.setattr(
        MultiInputActorCriticPolicy,
        "forward",
        lambda self, *a, **k: while_collecting.add(torch.get_num_threads()) or forward(self, *a, **k),
    )

    def build(venv):
        return PPO("MultiInputPolicy", venv, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu")

    venv = BatchedVecEnv([policy_env] * 2, workers=1)
    try:
        config = PPOConfig(env_steps=64, num_envs=2, n_steps=16, batch_size=16, n_epochs=1, checkpoint_every=1000)
        train_sb3(venv, config, tmp_path, "settings.json", build)
    finally:
        venv.close()
    assert while_collecting == {1} and while_training == {2}
    assert torch.get_num_threads() == 2
