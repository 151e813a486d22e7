"""The batched vector env's Stable-Baselines3 face: a DummyVecEnv's episodes; PPO trains on it."""

from __future__ import annotations

import functools
import multiprocessing

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from robopain.bodies import DodgeBallBody
from robopain.rl.batched_vec_env import BatchedVecEnv
from robopain.rl.tasks import TaskConfig, make_policy_vec_env
from robopain.sim import DodgeBallEnv
from tests.sim.test_vector import SHORT, STEPS, actions, assert_same


def test_the_sb3_face_is_a_dummy_vec_env_with_the_same_seeds():
    reference, batched = DummyVecEnv([SHORT] * 4), BatchedVecEnv([SHORT] * 4, workers=2)
    try:
        reference.seed(3)
        batched.seed(3)
        np.testing.assert_array_equal(reference.reset()["state"], batched.reset()["state"])
        for a, b in zip(reference.reset_infos, batched.reset_infos, strict=True):
            assert_same(a, b)
        for action in actions(4, STEPS, seed=1):
            reference.step_async(action)
            batched.step_async(action)
            (obs_a, rew_a, done_a, info_a), (obs_b, rew_b, done_b, info_b) = reference.step_wait(), batched.step_wait()
            np.testing.assert_array_equal(obs_a["state"], obs_b["state"])
            np.testing.assert_array_equal(rew_a, rew_b)
            np.testing.assert_array_equal(done_a, done_b)
            for a, b in zip(info_a, info_b, strict=True):
                assert list(a) == list(b) and type(b["TimeLimit.truncated"]) is bool
                without_final = [{k: v for k, v in info.items() if k != "terminal_observation"} for info in (a, b)]
                assert_same(*without_final)  # the worlds' own info, value for value
                if "terminal_observation" in a:
                    np.testing.assert_array_equal(
                        a["terminal_observation"]["state"], b["terminal_observation"]["state"]
                    )
        assert batched.get_attr("num_balls") == [1] * 4 and batched.env_method("_state", indices=[1])[0].shape == (13,)
        batched.set_attr("pass_distance", 3.0, indices=[0, 3])
        assert batched.get_attr("pass_distance") == [3.0, 2.5, 2.5, 3.0]
        assert batched.env_is_wrapped(gym.Wrapper) == [False] * 4
    finally:
        reference.close()
        batched.close()


def test_sb3_ppo_trains_on_the_batched_env():
    venv = BatchedVecEnv([functools.partial(DodgeBallEnv, 1, camera_observation=False)] * 2, workers=0)
    try:
        model = PPO("MultiInputPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
        model.learn(total_timesteps=64)
        assert model.num_timesteps == 64
    finally:
        venv.close()


def test_the_learners_batched_envs_see_what_their_sync_envs_see():
    task, body = TaskConfig(task="tracking"), DodgeBallBody()
    sync, batched = (make_policy_vec_env(task, body, 3, 11, mode) for mode in ("sync", "batched"))
    try:
        assert isinstance(batched, BatchedVecEnv) and batched.workers == min(3, multiprocessing.cpu_count()) - 1
        assert_same(sync.reset(), batched.reset())
        for action in actions(3, 30, seed=2):
            a, b = sync.step(action), batched.step(action)
            assert_same(a[0], b[0], "observations")
            np.testing.assert_array_equal(a[1], b[1])
            np.testing.assert_array_equal(a[2], b[2])
    finally:
        sync.close()
        batched.close()
