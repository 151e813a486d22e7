"""Simulator copies (for planners) and the tracking launcher."""

from __future__ import annotations

import numpy as np
import pytest

from robopain.sim import TRACKING_LAUNCH, BallLaunch, DodgeBallEnv
from robopain.sim.launch import aimed_velocities


def _play(env, actions):
    states, hits = [], 0
    for action in actions:
        observation, _, terminated, truncated, info = env.step(int(action))
        states.append(observation["state"])
        hits += info["hits"]
        if terminated or truncated:
            break
    return np.array(states), hits


def test_a_restored_snapshot_replays_the_same_future_in_a_state_only_copy():
    rng = np.random.default_rng(0)
    env = DodgeBallEnv(8, image_size=16)
    env.reset(seed=4)
    for _ in range(12):
        env.step(int(rng.integers(5)))
    snapshot = env.snapshot()
    actions = rng.integers(5, size=80)
    states, hits = _play(env, actions)
    copy = DodgeBallEnv(**env.physics_settings, camera_observation=False)
    copy.restore(snapshot)
    copied_states, copied_hits = _play(copy, actions)
    np.testing.assert_array_equal(states, copied_states)  # the wheel noise to come included
    assert hits == copied_hits and hits > 0
    env.restore(snapshot)  # and back in the original
    again, _ = _play(env, actions)
    np.testing.assert_array_equal(states, again)


def test_a_snapshot_of_another_configuration_is_refused():
    env = DodgeBallEnv(2, camera_observation=False)
    env.reset(seed=0)
    other = DodgeBallEnv(2, camera_observation=False, wheel_speed_noise=0.1)
    with pytest.raises(ValueError, match="another configuration"):
        other.restore(env.snapshot())
    with pytest.raises(RuntimeError, match="reset"):
        DodgeBallEnv(1, camera_observation=False).snapshot()


def test_the_tracking_launcher_aims_each_ball_where_the_robot_is_when_it_launches():
    launch = BallLaunch(interval=0.5, aim="robot", velocity_spread=(0.0, 0.0, 0.0), position_std=(0.0, 0.0, 0.0))
    env = DodgeBallEnv(2, camera_observation=False, launch=launch)
    env.reset(seed=1)
    while env.data.time < 0.5 - 1e-9:  # the second ball launches at 0.5 s, after driving right
        env.step(0)
    robot_xy = (float(env._robot_qpos[0]), float(env._robot_qpos[1]))
    assert robot_xy[0] > 0.1
    ball_velocity = env._ball_qvel[1, :3]
    expected = aimed_velocities(launch, env.launch_draw().positions[1], robot_xy)[0]
    np.testing.assert_allclose(ball_velocity, expected, atol=0.05)  # one control step of gravity at most
    start_aimed = aimed_velocities(launch, env.launch_draw().positions[1], (0.0, 0.0))[0]
    assert ball_velocity[0] > start_aimed[0] + 0.1  # toward +x, where the robot went
    with pytest.raises(ValueError, match="aim"):
        BallLaunch(aim="ahead")
    assert TRACKING_LAUNCH.aim == "robot" and TRACKING_LAUNCH.interval > 0
