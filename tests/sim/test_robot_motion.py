"""The robot drives along the lane, noisily: wheel-speed noise and slipping."""

from __future__ import annotations

import numpy as np

from robopain.sim import DodgeBallEnv


def drive(env: DodgeBallEnv, action: int, steps: int, seed: int):
    observation, _ = env.reset(seed=seed)
    slips = []
    for _ in range(steps):
        observation, *_ = env.step(action)
        rim_speed = env.data.qvel[env.model.joint("wheel_left").dofadr[0]] * 0.035
        slips.append(abs(rim_speed - observation["state"][7]))
    return observation["state"], np.array(slips)


def yaw(state: np.ndarray) -> float:
    w, x, y, z = state[3:7]
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def test_actions_move_the_robot_right_and_left_at_two_speeds():
    env = DodgeBallEnv(0, camera_observation=False)
    positions = {action: np.mean([drive(env, action, 40, seed)[0][0] for seed in range(5)]) for action in range(5)}
    assert positions[0] > positions[1] > 0.05  # right, full faster than half
    assert positions[4] < positions[3] < -0.05  # left
    assert abs(positions[2]) < 1e-3  # stop stays put
    assert abs(positions[0] + positions[4]) < 0.05  # the robot is symmetric


def test_wheel_noise_and_friction_make_it_slip_and_drift_off_its_axis():
    env = DodgeBallEnv(0, camera_observation=False)
    finals, slips = zip(*(drive(env, 0, 80, seed) for seed in range(8)), strict=True)
    lateral = np.array([state[1] for state in finals])
    headings = np.array([yaw(state) for state in finals])
    assert lateral.std() > 0.01  # metres off the lane axis after 2 s, varying by seed
    assert np.degrees(headings).std() > 2.0
    assert max(s.max() for s in slips) > 0.05  # wheel rim and body speed differ: slipping


def test_without_noise_the_robot_drives_straight_and_deterministically():
    env = DodgeBallEnv(0, camera_observation=False, wheel_speed_noise=0.0)
    a, _ = drive(env, 0, 80, 0)
    b, _ = drive(env, 0, 80, 1)
    np.testing.assert_allclose(a, b, atol=1e-12)
    assert abs(a[1]) < 0.01
