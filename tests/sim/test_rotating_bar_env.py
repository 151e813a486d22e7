"""The Rotating Bar environment: API, spaces, seeding, validation, tasks and bar-strike ground truth."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from robopain.sim import ROTATING_BAR_IDS, RotatingBarEnv
from robopain.sim.arm_policies import make_arm_policy
from robopain.sim.checks import PhysicsInstabilityError
from robopain.sim.rotating_bar import ARM_STATE_SIZE


def run(env: RotatingBarEnv, policy_name: str, seed: int, steps: int | None = None):
    policy, rng = make_arm_policy(policy_name, env), np.random.default_rng(seed)
    observation, _ = env.reset(seed=seed)
    observations, infos = [observation], []
    for _ in range(steps or env.max_steps):
        observation, reward, terminated, truncated, info = env.step(policy(observation, rng))
        observations.append(observation)
        infos.append(info)
        if terminated or truncated:
            break
    return observations, infos


@pytest.mark.parametrize("env_id", sorted(ROTATING_BAR_IDS))
def test_every_registered_id_passes_check_env_and_is_seeded(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    arms = env.unwrapped.num_arms
    observation, _ = env.reset(seed=0)
    assert env.observation_space.contains(observation)
    assert observation["state"].shape == (ARM_STATE_SIZE * arms,) and observation["target"].shape == (3 * arms,)
    assert env.action_space.shape == (4 * arms,)
    first, _ = run(env.unwrapped, "random", seed=5, steps=40)
    second, _ = run(env.unwrapped, "random", seed=5, steps=40)
    other, _ = run(env.unwrapped, "random", seed=6, steps=40)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a["state"], b["state"])
        np.testing.assert_array_equal(a["image"], b["image"])
    assert not np.array_equal(first[-1]["state"], other[-1]["state"])
    env.close()


def test_state_holds_joints_and_the_end_effector_and_the_camera_sees_the_arm():
    env = RotatingBarEnv()
    observation, _ = env.reset(seed=0)
    state = observation["state"]
    assert len(env.state_labels) == len(state) == 17
    # home pose: straight up, the end effector above the shoulder by the arm's length
    np.testing.assert_allclose(state[env.state_labels.index("arm0_ee_z")], env.shoulder_height + env.reach, atol=0.05)
    a, b = state[11:14], state[14:17]  # two orthonormal columns of the hand's rotation matrix
    assert abs(np.linalg.norm(a) - 1) < 1e-5 and abs(np.linalg.norm(b) - 1) < 1e-5 and abs(a @ b) < 1e-5
    np.testing.assert_allclose(a, [0, 0, 1], atol=0.1)  # home: the hand points up
    image = observation["image"]
    assert image.shape == (64, 64, 3) and image.std() > 5
    yellow = (image[..., 0] > 150) & (image[..., 1] > 130) & (image[..., 2] < 80)
    assert yellow.any()  # the end effector is in view


def test_reach_policy_completes_every_task_level_without_the_bar():
    for task in ("fixed", "sequence", "moving"):
        env = RotatingBarEnv(task=task, bar=False, camera_observation=False)
        _, infos = run(env, "reach", seed=1)
        assert infos[-1]["success"], task
        assert infos[-1]["targets_reached"][0] == env.num_targets
        assert sum(i["reward_success"] for i in infos) == env.success_bonus * env.num_targets
        assert all(i["total_strikes"] == 0 for i in infos)


def test_bar_strikes_an_arm_held_in_its_sweep_and_never_one_held_clear():
    env = RotatingBarEnv(camera_observation=False, bar_initial_angle=0.0, joint_noise=0.0)
    # arm pointing into the sweep at the bar's height: shoulder level, elbow straight
    into_sweep = np.array([0.0, 0.35, 0.07, 0.0])  # normalised: shoulder ~0.1 rad, elbow ~0.2
    env.reset(seed=0)
    infos = [env.step(into_sweep)[-1] for _ in range(200)]
    strikes = sum(i["strikes"] for i in infos)
    assert strikes >= 2 and infos[-1]["total_strikes"] == strikes
    assert infos[-1]["damage"] > 0
    struck = [i for i in infos if i["strikes"]]
    assert all(i["bar_contact"][0] and i["contact_impulse"][0] > 0 for i in struck)
    _, clear = run(env, "stationary", seed=0, steps=200)
    assert clear[-1]["total_strikes"] == 0 and clear[-1]["damage"] == 0


def test_bar_speed_follows_velocity_and_acceleration():
    env = RotatingBarEnv(camera_observation=False, observe_bar=True, bar_angular_velocity=1.0,
                         bar_angular_acceleration=0.5, bar_max_angular_velocity=1.8)  # fmt: skip
    observation, _ = env.reset(seed=0)
    assert observation["bar"][2] == pytest.approx(1.0, abs=0.05)
    home = make_arm_policy("stationary", env)(observation, None)
    speeds = [env.step(home)[0]["bar"][2] for _ in range(120)]  # 3 s
    assert speeds[39] == pytest.approx(1.5, abs=0.05)  # t = 1 s
    assert speeds[-1] == pytest.approx(1.8, abs=0.05)  # capped


def test_two_arms_are_mirrored_and_report_strikes_per_arm():
    env = RotatingBarEnv(2, camera_observation=False)
    observation, info = env.reset(seed=0)
    targets = observation["target"].reshape(2, 3)
    np.testing.assert_allclose(targets[0] * (1, -1, 1), targets[1])
    assert info["bar_contact"].shape == (2,) and info["contact_impulse"].shape == (2,)


def test_invalid_arguments_and_actions_are_rejected_with_clear_messages():
    with pytest.raises(ValueError, match="num_arms"):
        RotatingBarEnv(3)
    with pytest.raises(ValueError, match="task"):
        RotatingBarEnv(task="juggle")
    with pytest.raises(ValueError, match="pedestal"):
        RotatingBarEnv(bar_pivot=(0.2, 0.0))
    with pytest.raises(ValueError, match="reach"):
        RotatingBarEnv(target_position=(2.0, 0.0, 0.3))
    with pytest.raises(ValueError, match="sweep is within the arm's reach"):
        RotatingBarEnv(task="sequence", bar_pivot=(1.4, 0.0), bar_length=0.3)
    with pytest.raises(ValueError, match="bar_length"):
        RotatingBarEnv(bar_length=-1.0)
    with pytest.raises(ValueError, match="link_lengths"):
        RotatingBarEnv(link_lengths=(0.3, 0.2))
    with pytest.raises(ValueError, match="whole multiple"):
        RotatingBarEnv(control_period=0.012)
    env = RotatingBarEnv(camera_observation=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    env.step(np.full(4, 5.0))  # out of range: clipped to the joint limits, not an error


def test_unstable_physics_truncates_the_episode_and_refuses_further_steps():
    env = RotatingBarEnv(camera_observation=False)
    env.reset(seed=0)
    env.data.qvel[:] = np.nan
    with pytest.warns(UserWarning, match="unstable"):
        _, reward, terminated, truncated, info = env.step(np.zeros(4))
    assert truncated and not terminated and info["physics_unstable"] and reward == 0
    with pytest.raises(PhysicsInstabilityError, match="reset"):
        env.step(np.zeros(4))
    env.reset(seed=1)
    env.step(np.zeros(4))


def test_sync_vector_env_steps_both_arms_envs():
    envs = gym.make_vec("robopain/RotatingBar-v0", num_envs=2, vectorization_mode="sync")
    observations, _ = envs.reset(seed=3)
    for _ in range(5):
        observations, *_, infos = envs.step(np.zeros((2, 4), dtype=np.float32))
    assert observations["image"].shape == (2, 64, 64, 3) and infos["contact_impulse"].shape == (2, 1)
    envs.close()


def test_without_the_bar_the_arm_touches_nothing_even_moving_randomly():
    env = RotatingBarEnv(2, bar=False, camera_observation=False)
    policy, rng = make_arm_policy("random", env), np.random.default_rng(0)
    observation, _ = env.reset(seed=0)
    for _ in range(400):
        observation, *_ = env.step(policy(observation, rng))
        assert env.data.ncon == 0  # no floor, pedestal or self contacts: safe data are contact-free
