"""MuJoCo Warp worlds on Warp's CPU device: the episodes of plain envs, within float32's tolerance.

The tolerance, measured on 64 two-second episodes of eight balls with held random actions
(the thesis launch; the tracking launch agrees more closely): the robot's position stays
within 1e-5 m of the plain env's for the first second (measured 9e-7 m); each world's
first hit comes at the same control step; after several balls have struck, the motion is
chaotic and a grazing contact can differ, so an episode's hits may differ by one (4
episodes of 64 did, with equal totals, 177 each). Ends and autoresets are equal.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("mujoco_warp", reason="the [gpu] extra (MuJoCo Warp) is not installed")

from robopain.sim.warp_vector import WarpDodgeBallVectorEnv, import_warp  # noqa: E402

SETTINGS = {"time_limit": 2.0, "reward": "ground_truth_hits"}  # 80 steps: balls arrive at about 1.2 s
WORLDS, EPISODE_STEPS, FIRST_SECOND = 32, 80, 40


@pytest.mark.parametrize("env_id", ["robopain/DodgeBall8-v0", "robopain/DodgeBall8Tracking-v0"])
def test_warp_worlds_have_the_episodes_of_plain_envs(env_id):
    """The thesis launch (all balls at t = 0) and the tracking launch (one ball every 0.6 s,
    aimed where the robot is then: launches at the plain env's steps)."""
    warp_envs = WarpDodgeBallVectorEnv(WORLDS, env_id=env_id, device="cpu", **SETTINGS)
    plain = gym.vector.SyncVectorEnv(
        [lambda: gym.make(env_id, camera_observation=False, **SETTINGS) for _ in range(WORLDS)]
    )
    observed, _ = warp_envs.reset(seed=7)
    expected, _ = plain.reset(seed=7)
    np.testing.assert_array_equal(observed["state"], expected["state"])
    held = np.random.default_rng(0).integers(0, 5, size=(EPISODE_STEPS // 8, WORLDS))
    actions = np.repeat(held, 8, axis=0)
    hits, plain_hits = np.zeros(WORLDS, dtype=int), np.zeros(WORLDS, dtype=int)
    first_hit, plain_first_hit = np.full(WORLDS, -1), np.full(WORLDS, -1)
    for step, action in enumerate(actions):
        observed, rewards, terminated, truncated, info = warp_envs.step(action)
        expected, plain_rewards, plain_terminated, plain_truncated, plain_info = plain.step(action)
        np.testing.assert_array_equal(terminated, plain_terminated)
        np.testing.assert_array_equal(truncated, plain_truncated)
        np.testing.assert_array_equal(rewards, -info["hits"])
        if step < FIRST_SECOND:
            robot_error = np.abs(observed["state"][:, :2] - expected["state"][:, :2]).max()
            assert robot_error < 1e-5, f"step {step}: robot {robot_error} m away from the plain env's"
        hits += info["hits"]
        plain_hits += plain_info["hits"]
        first_hit[(first_hit < 0) & (info["hits"] > 0)] = step
        plain_first_hit[(plain_first_hit < 0) & (plain_info["hits"] > 0)] = step
    assert np.all(terminated | truncated), "every episode ends within the time limit"
    np.testing.assert_array_equal(first_hit, plain_first_hit)
    assert np.count_nonzero(plain_first_hit >= 0) > WORLDS // 2, "the check needs hits"
    assert np.abs(hits - plain_hits).max() <= 1, (hits, plain_hits)
    assert abs(int(hits.sum()) - int(plain_hits.sum())) <= 0.05 * plain_hits.sum()
    observed, rewards, *_ = warp_envs.step(actions[0])  # NEXT_STEP: every world resets
    expected, *_ = plain.step(actions[0])
    np.testing.assert_array_equal(observed["state"], expected["state"])
    np.testing.assert_array_equal(rewards, 0.0)
    warp_envs.close()


def test_warp_worlds_name_bad_settings():
    with pytest.raises(ValueError, match="state only"):
        WarpDodgeBallVectorEnv(1, device="cpu", camera_observation=True)
    with pytest.raises(ValueError, match="Dodge Ball only"):
        WarpDodgeBallVectorEnv(1, env_id="robopain/RotatingBar-v0", device="cpu")
    with pytest.raises(ValueError, match="num_envs"):
        WarpDodgeBallVectorEnv(0, device="cpu")
    envs = WarpDodgeBallVectorEnv(2, device="cpu")
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="one action per world"):
        envs.step([0])
    with pytest.raises(ValueError, match=r"integers in \[0, 4\]"):
        envs.step([0, 5])


def test_too_few_contact_slots_raise_naming_the_setting():
    envs = WarpDodgeBallVectorEnv(1, device="cpu", contacts_per_world=2)
    envs.reset(seed=0)
    with pytest.raises(RuntimeError, match="contacts_per_world"):
        for _ in range(5):
            envs.step([2])


def test_a_missing_warp_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco_warp", None)
    with pytest.raises(ImportError, match=r"robopain\[gpu\]"):
        import_warp()
