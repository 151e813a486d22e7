"""The Dodge Ball environment: API, spaces, seeding, validation and physics safety."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from robopain.sim import BallLaunch, DodgeBallEnv, RotatingBarEnv
from robopain.sim.checks import PhysicsInstabilityError
from robopain.sim.dodgeball import ROBOT_BOUNDING_RADIUS, STATE_LABELS


def rollout(env: DodgeBallEnv, seed: int, actions: list[int]):
    observation, _ = env.reset(seed=seed)
    observations, infos = [observation], []
    for action in actions:
        observation, reward, terminated, truncated, info = env.step(action)
        observations.append(observation)
        infos.append(info)
        if terminated or truncated:
            break
    return observations, infos


@pytest.mark.parametrize("env_id, balls", [("robopain/DodgeBall-v0", 1), ("robopain/DodgeBall8-v0", 8)])
def test_registered_ids_make_the_env(env_id, balls):
    env = gym.make(env_id)
    assert env.unwrapped.num_balls == balls
    observation, info = env.reset(seed=0)
    assert observation["image"].shape == (64, 64, 3) and observation["image"].dtype == np.uint8
    assert observation["state"].shape == (len(STATE_LABELS),) and observation["state"].dtype == np.float32
    assert env.action_space == gym.spaces.Discrete(5)
    assert env.observation_space.contains(observation)
    env.close()


@pytest.mark.parametrize(
    "env_id, balls", [("robopain/DodgeBall-v0", 0), ("robopain/DodgeBall-v0", 1), ("robopain/DodgeBall8-v0", 8)]
)
def test_gymnasium_check_env_passes(env_id, balls):
    env = gym.make(env_id, num_balls=balls, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_same_seed_gives_identical_observations_and_different_seeds_differ():
    env = DodgeBallEnv(8)
    actions = [0, 0, 4, 1, 3, 2] * 8
    first, first_infos = rollout(env, 7, actions)
    second, second_infos = rollout(env, 7, actions)
    other, _ = rollout(env, 8, actions)
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a["image"], b["image"])
        np.testing.assert_array_equal(a["state"], b["state"])
    assert [i["total_hits"] for i in first_infos] == [i["total_hits"] for i in second_infos]
    assert any(not np.array_equal(a["state"], b["state"]) for a, b in zip(first, other, strict=False))


def test_resolution_is_configurable_and_the_camera_sees_a_scene():
    env = DodgeBallEnv(1, image_size=(48, 80))
    observation, _ = env.reset(seed=0)
    image = observation["image"]
    assert image.shape == (48, 80, 3)
    assert image.std() > 5  # sky, floor and horizon, not a blank buffer
    assert not np.array_equal(image[0], image[-1])


@pytest.mark.parametrize("make", [lambda: DodgeBallEnv(1), lambda: RotatingBarEnv()], ids=["dodgeball", "rotating-bar"])
def test_a_step_renders_no_frame_while_frames_are_not_wanted_and_the_physics_stays_the_same(make):
    plain, skipping = make(), make()
    plain.reset(seed=3)
    skipping.reset(seed=3)
    skipping.want_camera_frame(False)
    for _ in range(6):
        action = plain.action_space.sample()
        rendered, *_ = plain.step(action)
        blank, *_ = skipping.step(action)
        assert not blank["image"].any() and rendered["image"].std() > 5
        np.testing.assert_array_equal(blank["state"], rendered["state"])
    again, _ = skipping.reset(seed=4)
    assert again["image"].std() > 5  # a reset always renders
    skipping.want_camera_frame(True)
    assert skipping.step(skipping.action_space.sample())[0]["image"].std() > 5


def test_multisampled_camera_shades_the_small_ball_by_pixel_coverage():
    """With one sample per pixel the ~1.5-pixel ball of an early frame lights whole pixels in
    its shaded colour; with 4 samples the same pixels are only partly red (coverage)."""

    def early_frame(samples: int) -> np.ndarray:
        env = DodgeBallEnv(1, camera_samples=samples)
        env.reset(seed=61_000)
        for _ in range(10):
            observation, *_ = env.step(2)  # stop
        env.close()
        assert env.model.vis.quality.offsamples == samples
        pixels = observation["image"].astype(int)
        return pixels[..., 0] - pixels[..., 2]  # redness: the ball is red, the scene is not

    point, covered = early_frame(0), early_frame(4)
    ball = point > 40
    assert 1 <= ball.sum() <= 4  # a ball of a pixel or two
    assert (covered[ball] < point[ball]).all()  # partly covered pixels are blended with the background
    assert not np.array_equal(point, covered)


def test_physics_only_observation_has_no_image_and_never_makes_a_gl_context():
    env = DodgeBallEnv(1, camera_observation=False)
    observation, _ = env.reset(seed=0)
    env.step(0)
    assert set(observation) == {"state"}
    assert env._camera is None


def test_renderer_is_created_lazily():
    env = DodgeBallEnv(1)
    assert env._camera._renderer is None  # nothing rendered yet
    env.reset(seed=0)
    assert env._camera._renderer is not None


def test_rgb_array_render_gives_the_third_person_view():
    env = DodgeBallEnv(1, render_mode="rgb_array", render_size=(120, 160))
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert DodgeBallEnv(1).render() is None  # no render_mode: warn and give nothing


@pytest.mark.parametrize("action", [5, -1, 1.0, "1", None, np.array([1, 2])])
def test_invalid_actions_are_rejected_with_the_valid_range(action):
    env = DodgeBallEnv(1, camera_observation=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"invalid action .*\[0, 4\].*full right"):
        env.step(action)


def test_numpy_integer_actions_are_accepted():
    env = DodgeBallEnv(1, camera_observation=False)
    env.reset(seed=0)
    env.step(np.int64(3))
    env.step(np.array(1))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"num_balls": -1}, "num_balls"),
        ({"num_balls": 1.5}, "num_balls"),
        ({"physics_timestep": 0.0}, "physics_timestep"),
        ({"control_period": 0.0}, "control_period"),
        ({"control_period": 0.012}, "whole multiple"),
        ({"image_size": 0}, "image_size"),
        ({"image_size": (64,)}, "image_size"),
        ({"max_wheel_speed": float("nan")}, "max_wheel_speed"),
        ({"wheel_speed_noise": -0.1}, "wheel_speed_noise"),
        ({"floor_friction": -1.0}, "floor_friction"),
        ({"time_limit": 0}, "time_limit"),
        ({"reward": "pain"}, "reward"),
        ({"start_x_spread": -0.1}, "start_x_spread"),
        ({"start_x_spread": 1.4}, "start_x_spread"),  # within 0.2 m of the wall at x = 1.5
        ({"render_mode": "human"}, "render_mode"),
        ({"camera_samples": -1}, "camera_samples"),
        ({"camera_samples": 17}, "camera_samples"),
        ({"camera_samples": 4.0}, "camera_samples"),
        ({"rest_speed": 1.3407807929942597e154}, "rest_speed"),  # hypothesis found its square overflowing
    ],
)
def test_invalid_config_values_name_the_argument(kwargs, message):
    kwargs = {"num_balls": 1, **kwargs}
    with pytest.raises(ValueError, match=message):
        DodgeBallEnv(**kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"speed": 0}, "speed"),
        ({"distance": -1}, "distance"),
        ({"ball_radius": 0}, "ball_radius"),
        ({"ball_mass": -0.1}, "ball_mass"),
        ({"interval": -1}, "interval"),
        ({"position_std": (0.1, 0.1)}, "position_std"),
        ({"velocity_spread": (0.1, -1, 0.1)}, "velocity_spread"),
    ],
)
def test_invalid_launch_values_name_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        BallLaunch(**kwargs)


def test_physics_blow_up_truncates_with_a_flag_and_then_requires_reset():
    env = DodgeBallEnv(1, camera_observation=False)
    env.reset(seed=0)
    env.step(2)
    env.data.qvel[:] = np.nan  # what a diverging simulation looks like
    with pytest.warns(UserWarning, match="unstable physics"):
        observation, reward, terminated, truncated, info = env.step(2)
    assert truncated and not terminated and reward == 0.0
    assert info["physics_unstable"] and "BADQVEL" in info["physics_message"]
    assert np.isfinite(observation["state"]).all()  # the last valid observation, never NaN
    with pytest.raises(PhysicsInstabilityError, match="reset"):
        env.step(2)
    env.reset(seed=1)
    _, _, _, _, info = env.step(2)
    assert not info["physics_unstable"]


def test_a_random_eight_ball_episode_runs_without_mujoco_warnings():
    env = DodgeBallEnv(8, camera_observation=False)
    rng = np.random.default_rng(0)
    for seed in range(3):
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(int(rng.integers(5)))
            done = terminated or truncated
            assert not info["physics_unstable"]
        assert terminated  # every ball passed, left or came to rest before the time limit
    assert all(w.number == 0 for w in env.data.warning)


def test_no_ball_episode_runs_to_the_time_limit():
    env = DodgeBallEnv(0, camera_observation=False, time_limit=0.5)
    env.reset(seed=0)
    steps, truncated, terminated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(0)
        steps += 1
    assert truncated and not terminated and steps == 20  # 0.5 s / 25 ms


def test_robot_geoms_lie_inside_the_bounding_sphere_of_the_contact_check():
    env = DodgeBallEnv(0, camera_observation=False)
    model, data = env.model, env.data
    mujoco.mj_forward(model, data)
    robot = model.body("robot").id
    origin = data.xpos[robot]
    for geom in range(model.ngeom):
        if model.body_rootid[model.geom_bodyid[geom]] == robot:
            assert np.linalg.norm(data.geom_xpos[geom] - origin) + model.geom_rbound[geom] <= ROBOT_BOUNDING_RADIUS


def test_episode_has_over_a_hundred_frames_on_average_with_default_settings():
    env = DodgeBallEnv(1, camera_observation=False)
    lengths = [len(rollout(env, seed, [2] * 400)[1]) for seed in range(20)]
    assert np.mean(lengths) > 100


def test_wheel_encoders_add_the_wheel_rim_speeds_to_the_state():
    from robopain.sim.dodgeball import WHEEL_STATE_LABELS

    env = DodgeBallEnv(0, camera_observation=False, wheel_encoders=True, wheel_speed_noise=0.0)
    observation, _ = env.reset(seed=0)
    assert env.state_labels == STATE_LABELS + WHEEL_STATE_LABELS
    assert observation["state"].shape == (15,) and env.observation_space["state"].shape == (15,)
    for _ in range(20):
        observation, *_ = env.step(0)  # full speed right
    np.testing.assert_allclose(observation["state"][13:], env.max_wheel_speed, rtol=0.1)
    plain = DodgeBallEnv(0, camera_observation=False, wheel_speed_noise=0.0)
    plain.reset(seed=0)
    for _ in range(20):
        plain_observation, *_ = plain.step(0)
    np.testing.assert_array_equal(plain_observation["state"], observation["state"][:13])  # same physics


def test_exploring_starts_draw_the_robots_start_from_the_episode_seed_and_aim_the_volley_there():
    plain = DodgeBallEnv(8, camera_observation=False)
    spread = DodgeBallEnv(8, camera_observation=False, start_x_spread=1.0)
    starts = []
    for seed in range(6):
        assert plain.reset(seed=seed)[0]["state"][0] == 0.0
        starts.append(spread.reset(seed=seed)[0]["state"][0])
        np.testing.assert_array_equal(spread.reset(seed=seed)[0]["state"], spread.reset(seed=seed)[0]["state"])
    assert all(-1.0 <= x <= 1.0 for x in starts) and np.ptp(starts) > 0.5
    # the volley's launch points centre on the start, wherever it is (sd 0.4 m per ball: 0.14 m for 8)
    spread.reset(seed=0)
    assert abs(spread.launch_draw().positions[:, 0].mean() - starts[0]) < 0.5


def test_the_wheels_grip_with_the_larger_friction_and_a_tilted_lane_pulls_downhill():
    def drive(steps=40, action=0, **settings):
        env = DodgeBallEnv(0, camera_observation=False, wheel_speed_noise=0.0, **settings)
        observation, _ = env.reset(seed=0)
        for _ in range(steps):
            observation = env.step(action)[0]
        return observation["state"]

    level = drive()
    np.testing.assert_array_equal(drive(floor_friction=0.3), level)  # the wheels' 1.0 is the larger
    assert not np.array_equal(drive(floor_friction=0.3, wheel_friction=0.3), level)
    assert not np.array_equal(drive(floor_friction=2.0), level)
    assert drive(steps=80, action=2, lane_tilt=5.0)[0] > drive(steps=80, action=2)[0] + 1e-3  # creeps toward +x
    for bad in ({"lane_tilt": 45.0}, {"lane_tilt": float("nan")}, {"wheel_friction": 0.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            DodgeBallEnv(0, **bad)
