"""The physics-rate proprioception of Dodge Ball: an IMU and the wheel motors' torques, every sub-step."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import robopain.sim  # noqa: F401 - registers the ids
from robopain.bodies import ArmBody, DodgeBallBody
from robopain.sim.dodgeball import IMU_LABELS, DodgeBallEnv
from robopain.sim.imu import ImuNoise, proprioception, proprioception_labels
from robopain.sim.rotating_bar import RotatingBarEnv

EXACT = ImuNoise(0, 0, 0, 0, 0, 0)
GRAVITY = 9.81


def _play(env, actions, seed):
    observation, _ = env.reset(seed=seed)
    observations, infos = [observation], []
    for action in actions:
        observation, _, terminated, truncated, info = env.step(int(action))
        observations.append(observation)
        infos.append(info)
        if terminated or truncated:
            break
    return observations, infos


def test_the_imu_variants_add_the_imu_key_and_the_plain_ids_keep_their_spaces():
    for old in ("DodgeBall-v0", "DodgeBall8-v0", "DodgeBall8Tracking-v0"):
        new = old.replace("-v0", "IMU-v0")
        before = gym.make(f"robopain/{old}", camera_observation=False).observation_space
        after = gym.make(f"robopain/{new}", camera_observation=False).observation_space
        assert "imu" not in before.spaces and set(after.spaces) == {"state", "imu"}
        assert after["imu"].shape == (5, len(IMU_LABELS)) and after["imu"].dtype == np.float32
        assert after["state"] == before["state"]
    check_env(gym.make("robopain/DodgeBallIMU-v0", image_size=16).unwrapped, skip_render_check=True)


def test_turning_the_imu_on_changes_nothing_else_of_an_episode():
    actions = np.random.default_rng(0).integers(5, size=200)
    plain, plain_infos = _play(DodgeBallEnv(1, camera_observation=False), actions, seed=3)
    felt, felt_infos = _play(DodgeBallEnv(1, camera_observation=False, imu=True), actions, seed=3)
    assert len(plain) == len(felt)
    np.testing.assert_array_equal(np.stack([o["state"] for o in plain]), np.stack([o["state"] for o in felt]))
    assert [i["hits"] for i in plain_infos] == [i["hits"] for i in felt_infos]


def test_at_rest_the_imu_reads_gravity_and_no_turn_and_its_noise_has_the_stated_spread():
    exact = DodgeBallEnv(0, camera_observation=False, imu=True, imu_noise=EXACT)
    observation, _ = exact.reset(seed=0)
    window = observation["imu"]
    np.testing.assert_allclose(window[:, 2], GRAVITY, atol=0.05)  # specific force: up at rest
    np.testing.assert_allclose(window[:, [0, 1, 3, 4, 5]], 0.0, atol=0.05)
    noise = ImuNoise(accelerometer_std=0.5, accelerometer_bias=0.0, gyro_std=0.1, gyro_bias=0.0, torque_std=0.0,
                     torque_bias=0.0)  # fmt: skip
    noisy = DodgeBallEnv(0, camera_observation=False, imu=True, imu_noise=noise)
    windows = np.concatenate([o["imu"] for o in _play(noisy, [2] * 200, seed=0)[0]])
    residual = windows - np.concatenate([o["imu"] for o in _play(exact, [2] * 200, seed=0)[0]])
    np.testing.assert_allclose(residual[:, :3].std(), 0.5, rtol=0.05)
    np.testing.assert_allclose(residual[:, 3:6].std(), 0.1, rtol=0.05)
    np.testing.assert_array_equal(residual[:, 6:], 0.0)


def test_the_bias_is_drawn_once_per_episode():
    noise = ImuNoise(0, 1.0, 0, 0, 0, 0)
    env = DodgeBallEnv(0, camera_observation=False, imu=True, imu_noise=noise)
    first = np.stack([o["imu"] for o in _play(env, [2] * 20, seed=1)[0]])
    second = np.stack([o["imu"] for o in _play(env, [2] * 20, seed=2)[0]])
    exact = np.stack([o["imu"] for o in _play(DodgeBallEnv(0, camera_observation=False, imu=True, imu_noise=EXACT),
                                               [2] * 20, seed=1)[0]])  # fmt: skip
    bias = (first - exact)[..., :3].reshape(-1, 3)
    np.testing.assert_allclose(bias, np.broadcast_to(bias[0], bias.shape), atol=1e-4)  # constant in an episode
    assert not np.allclose(first[0, 0, :3], second[0, 0, :3], atol=1e-3)  # and another in the next


def test_a_hit_shakes_the_imu_far_beyond_its_noise():
    env = DodgeBallEnv(1, camera_observation=False, imu=True)
    observations, infos = _play(env, [2] * 240, seed=2)  # standing still, this launch hits
    impulse = np.array([i["contact_impulse"].sum() for i in infos])
    assert impulse.max() > 0
    windows = np.stack([o["imu"] for o in observations[1:]])
    first_touch = int(np.flatnonzero(impulse > 0)[0])
    quiet = windows[: first_touch - 2].reshape(-1, len(IMU_LABELS))
    jolt = np.abs(windows[first_touch] - quiet.mean(0)).max(0)
    assert (jolt[:3] > 50 * quiet[:, :3].std(0)).any()


def test_the_same_seed_gives_the_same_readings_and_a_snapshot_replays_them():
    actions = np.random.default_rng(1).integers(5, size=60)
    env = DodgeBallEnv(1, camera_observation=False, imu=True)
    first = [o["imu"] for o in _play(env, actions, seed=5)[0]]
    again = [o["imu"] for o in _play(env, actions, seed=5)[0]]
    np.testing.assert_array_equal(np.stack(first), np.stack(again))
    env.reset(seed=5)
    for action in actions[:20]:
        env.step(int(action))
    snapshot = env.snapshot()
    later = [env.step(int(a))[0]["imu"] for a in actions[20:40]]
    env.restore(snapshot)
    replayed = [env.step(int(a))[0]["imu"] for a in actions[20:40]]
    np.testing.assert_array_equal(np.stack(later), np.stack(replayed))


def test_bad_imu_settings_are_refused_by_name():
    with pytest.raises(ValueError, match="imu must be True or False"):
        DodgeBallEnv(0, imu="yes")
    with pytest.raises(ValueError, match="imu_noise.gyro_std"):
        DodgeBallEnv(0, imu=True, imu_noise={"gyro_std": -1.0})
    with pytest.raises(ValueError, match="no setting"):
        DodgeBallEnv(0, imu=True, imu_noise={"gyro_noise": 0.1})


def test_proprioception_follows_the_state_with_the_window_flattened_and_the_body_names_every_entry():
    body = DodgeBallBody(imu=True)
    env = body.make_env()
    observation, _ = env.reset(seed=0)
    felt = proprioception(observation)
    assert felt.shape == (len(body.state_labels),) == (15 + 5 * len(IMU_LABELS),)
    np.testing.assert_array_equal(felt[:15], observation["state"])
    np.testing.assert_array_equal(felt[15 : 15 + len(IMU_LABELS)], observation["imu"][0])
    assert body.state_labels[15] == "accel_x@0" and body.state_labels[-1] == "torque_wheel_right@4"
    batch = {"state": np.stack([observation["state"]] * 3), "imu": np.stack([observation["imu"]] * 3)}
    np.testing.assert_array_equal(proprioception(batch), np.stack([felt] * 3))
    assert proprioception({"state": observation["state"]}) is not None
    np.testing.assert_array_equal(proprioception({"state": observation["state"]}), observation["state"])
    assert proprioception_labels(("x",), (), 5) == ("x",)
    assert (
        DodgeBallBody().state_labels == DodgeBallBody(imu=False).state_labels
        and len(DodgeBallBody().state_labels) == 15
    )


def test_each_arm_feels_its_last_link_and_its_joint_torques_and_nothing_else_changes():
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, 0.3, size=(120, 8))
    plain = RotatingBarEnv(num_arms=2, camera_observation=False)
    felt = RotatingBarEnv(num_arms=2, camera_observation=False, imu=True)
    assert felt.observation_space["imu"].shape == (5, 20) and "imu" not in plain.observation_space.spaces
    assert felt.imu_labels[:3] == ("arm0_accel_x", "arm0_accel_y", "arm0_accel_z")
    assert felt.imu_labels[-1] == "torque_arm1_wrist"
    plain_states = [plain.reset(seed=1)[0]["state"]] + [plain.step(a)[0]["state"] for a in actions]
    observation, _ = felt.reset(seed=1)
    felt_observations = [observation] + [felt.step(a)[0] for a in actions]
    np.testing.assert_array_equal(np.stack(plain_states), np.stack([o["state"] for o in felt_observations]))
    torques = np.stack([o["imu"] for o in felt_observations])[..., 6:10]
    assert np.abs(torques).max() > 0.1  # the servos hold the arm against gravity and drive it
    body = ArmBody(imu=True)
    assert len(body.state_labels) == len(proprioception(body.make_env().reset(seed=0)[0])) == 17 + 5 * 10


def test_the_safe_arm_without_its_bar_feels_too():
    env = ArmBody(imu=True).make_env()
    env.reset(seed=0)
    observation = env.step(np.zeros(4))[0]
    assert observation["imu"].shape == (5, 10) and np.isfinite(observation["imu"]).all()
