"""Ball launch sampling and the launch schedule."""

from __future__ import annotations

import numpy as np
import pytest

from robopain.sim import BallLaunch, DodgeBallEnv
from robopain.sim.launch import GRAVITY, draw_launch


def test_draws_are_reproducible_from_the_generator():
    launch = BallLaunch()
    a = draw_launch(launch, 8, (0.0, 0.0), np.random.default_rng(3))
    b = draw_launch(launch, 8, (0.0, 0.0), np.random.default_rng(3))
    c = draw_launch(launch, 8, (0.0, 0.0), np.random.default_rng(4))
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.velocities, b.velocities)
    assert not np.array_equal(a.velocities, c.velocities)


def test_nominal_velocity_is_the_ballistic_shot_at_the_aim_point():
    launch = BallLaunch(velocity_spread=(0.0, 0.0, 0.0))
    draw = draw_launch(launch, 16, (0.0, 0.0), np.random.default_rng(0))
    for position, velocity in zip(draw.positions, draw.velocities, strict=True):
        flight = np.linalg.norm(position[:2]) / launch.speed
        landing = position + velocity * flight + np.array([0.0, 0.0, -0.5 * GRAVITY * flight**2])
        np.testing.assert_allclose(landing, [0.0, 0.0, launch.aim_height], atol=1e-9)


def test_aimed_from_the_launch_point_the_start_offset_carries_through():
    launch = BallLaunch(aim_from="launch_point", velocity_spread=(0.0, 0.0, 0.0))
    draw = draw_launch(launch, 16, (0.0, 0.0), np.random.default_rng(0))
    np.testing.assert_allclose(draw.velocities, np.broadcast_to(draw.velocities[0], draw.velocities.shape))
    np.testing.assert_allclose(draw.aim_origins, np.broadcast_to([0.0, launch.distance, launch.height], (16, 3)))
    for position, velocity in zip(draw.positions, draw.velocities, strict=True):
        flight = launch.distance / launch.speed  # the launch point's flight, the same for every ball
        landing = position + velocity * flight + np.array([0.0, 0.0, -0.5 * GRAVITY * flight**2])
        expected = np.array([0.0, 0.0, launch.aim_height]) + position - [0.0, launch.distance, launch.height]
        np.testing.assert_allclose(landing, expected, atol=1e-9)
    with pytest.raises(ValueError, match="aim_from"):
        BallLaunch(aim_from="sky")


def test_velocity_offsets_are_uniform_within_the_spread():
    launch = BallLaunch(position_std=(0.0, 0.0, 0.0), velocity_spread=(0.3, 0.5, 0.4))
    draws = draw_launch(launch, 4000, (0.0, 0.0), np.random.default_rng(0))
    nominal = draw_launch(
        BallLaunch(position_std=(0.0, 0.0, 0.0), velocity_spread=(0.0, 0.0, 0.0)),
        1,
        (0.0, 0.0),
        np.random.default_rng(0),
    ).velocities[0]
    offsets = draws.velocities - nominal
    assert np.all(np.abs(offsets) <= np.array(launch.velocity_spread) + 1e-12)
    np.testing.assert_allclose(offsets.std(axis=0), np.array(launch.velocity_spread) / np.sqrt(3), rtol=0.06)


def test_balls_arrive_in_under_two_seconds_on_average():
    launch = BallLaunch()
    draw = draw_launch(launch, 1000, (0.0, 0.0), np.random.default_rng(0))
    arrival = draw.positions[:, 1] / -draw.velocities[:, 1]
    assert arrival.mean() < 2.0


def test_launch_schedule_keeps_balls_parked_until_their_time():
    launch = BallLaunch(interval=0.5)
    env = DodgeBallEnv(3, launch=launch, camera_observation=False)
    env.reset(seed=0)
    y = lambda: env._ball_qpos[:, 1].copy()  # noqa: E731
    assert y()[0] < launch.distance + 2 and y()[1] > launch.distance + 10  # ball 0 flies, 1 and 2 wait
    for _ in range(8):  # 0.2 s
        env.step(2)
    parked = y()[1]
    assert abs(parked - y()[1]) < 1e-9 and y()[2] > launch.distance + 10
    for _ in range(13):  # past t = 0.5 s
        env.step(2)
    assert y()[1] < launch.distance + 2 and y()[2] > launch.distance + 10


@pytest.mark.parametrize("radius, mass", [(0.05, 0.1), (0.12, 0.6)])
def test_ball_size_and_mass_are_configurable(radius, mass):
    env = DodgeBallEnv(2, launch=BallLaunch(ball_radius=radius, ball_mass=mass), camera_observation=False)
    geom = env.model.geom("ball0")
    assert geom.size[0] == pytest.approx(radius)
    assert env.model.body("ball1").mass[0] == pytest.approx(mass)


def test_launch_draw_reports_the_episode_and_is_a_copy():
    env = DodgeBallEnv(num_balls=2, camera_observation=False)
    with pytest.raises(RuntimeError, match="reset"):
        env.launch_draw()
    env.reset(seed=5)
    draw = env.launch_draw()
    first_ball = env.data.xpos[env._ball_body_ids[0]].copy()  # launched at t=0 from its drawn position
    np.testing.assert_allclose(first_ball, draw.positions[0], atol=1e-9)
    assert np.all(np.abs(draw.velocity_offsets) <= np.asarray(env.launch.velocity_spread))
    draw.positions[:] = 0.0
    assert not np.array_equal(env.launch_draw().positions, draw.positions)
    other = DodgeBallEnv(num_balls=2, camera_observation=False)
    other.reset(seed=5)
    np.testing.assert_array_equal(other.launch_draw().velocities, env.launch_draw().velocities)
    env.close()
    other.close()
