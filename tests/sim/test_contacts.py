"""Ground-truth hits: MuJoCo contacts between balls and the robot, at every sub-step."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robopain.sim import BallLaunch, DodgeBallEnv
from robopain.sim.contacts import ContactTally

AIMED = BallLaunch(position_std=(0.0, 0.0, 0.0), velocity_spread=(0.0, 0.0, 0.0))


def run_stationary(env: DodgeBallEnv, seed: int = 0):
    env.reset(seed=seed)
    infos = []
    done = False
    while not done:
        _, reward, terminated, truncated, info = env.step(2)
        infos.append((reward, info))
        done = terminated or truncated
    return infos


def test_a_ball_aimed_at_the_robot_hits_it_and_the_info_reports_the_hit():
    env = DodgeBallEnv(1, launch=AIMED, camera_observation=False)
    infos = run_stationary(env)
    hit_steps = [i for i, (_, info) in enumerate(infos) if info["hit_balls"][0]]
    assert hit_steps, "an aimed ball must touch the robot"
    first = infos[hit_steps[0]][1]
    assert first["hits"] == 1 and first["contact_impulse"][0] > 0
    final = infos[-1][1]
    assert final["total_hits"] >= 1 and final["balls_hit"] == 1
    assert final["damage"] == pytest.approx(sum(info["contact_impulse"].sum() for _, info in infos))
    assert all(reward == 0.0 for reward, _ in infos)  # the benchmark ships no pain reward
    # the hit happens after the ball's flight (4 m at 3.5 m/s), not at launch
    assert 0.8 < first["time"] < 1.6


def test_a_ball_aimed_over_the_robot_misses():
    over = BallLaunch(position_std=(0.0, 0.0, 0.0), velocity_spread=(0.0, 0.0, 0.0), aim_height=1.5)
    infos = run_stationary(DodgeBallEnv(1, launch=over, camera_observation=False))
    assert infos[-1][1]["total_hits"] == 0 and infos[-1][1]["damage"] == 0.0


def test_ground_truth_reward_is_opt_in_and_minus_one_per_hit():
    env = DodgeBallEnv(1, launch=AIMED, camera_observation=False, reward="ground_truth_hits")
    infos = run_stationary(env)
    rewards = np.array([reward for reward, _ in infos])
    hits = np.array([info["hits"] for _, info in infos])
    np.testing.assert_array_equal(rewards, -hits)
    assert rewards.min() == -1.0
    assert all(info["reward_ground_truth_hits"] == reward for reward, info in infos)


def test_contact_sensor_sees_exactly_the_robot_ball_contacts():
    """The sensor the env reads agrees with a scan of MuJoCo's contact list."""
    env = DodgeBallEnv(2, camera_observation=False)
    model, data = env.model, env.data
    env.reset(seed=0)
    robot = model.body("robot").id
    ball0 = model.body("ball0").id
    # put ball 0 against the chassis side facing the launcher, ball 1 far away
    data.qpos[env.model.joint("ball0").qposadr[0] : env.model.joint("ball0").qposadr[0] + 3] = (0.0, 0.13, 0.045)
    mujoco.mj_forward(model, data)
    pairs = {
        (model.body_rootid[model.geom_bodyid[c.geom1]], model.geom_bodyid[c.geom2]) for c in data.contact[: data.ncon]
    } | {(model.body_rootid[model.geom_bodyid[c.geom2]], model.geom_bodyid[c.geom1]) for c in data.contact[: data.ncon]}
    assert (robot, ball0) in pairs
    np.testing.assert_array_equal(env._contact_found > 0, [True, False])


@pytest.mark.parametrize("seed", range(4))
def test_skipping_the_per_substep_check_when_no_ball_is_near_changes_nothing(seed, monkeypatch):
    """The proximity shortcut must give the same hits as checking every sub-step."""
    launch = BallLaunch()
    fast = DodgeBallEnv(8, launch=launch, camera_observation=False)
    reference = DodgeBallEnv(8, launch=launch, camera_observation=False)
    original = DodgeBallEnv._update_balls

    def always_check(self):
        done = original(self)
        self._contact_possible = True
        return done

    rng = np.random.default_rng(seed)
    actions = rng.integers(5, size=400).tolist()
    fast_infos = _rollout_infos(fast, seed, actions)
    monkeypatch.setattr(DodgeBallEnv, "_update_balls", always_check)
    reference_infos = _rollout_infos(reference, seed, actions)
    assert [i["hits"] for i in fast_infos] == [i["hits"] for i in reference_infos]
    assert [i["damage"] for i in fast_infos] == [i["damage"] for i in reference_infos]
    assert sum(i["hits"] for i in fast_infos) > 0


def _rollout_infos(env, seed, actions):
    env.reset(seed=seed)
    infos = []
    for action in actions:
        *_, terminated, truncated, info = env.step(action)
        infos.append(info)
        if terminated or truncated:
            break
    return infos


def test_a_stationary_robot_is_hit_by_some_balls_and_missed_by_others():
    env = DodgeBallEnv(1, camera_observation=False)
    hit = [run_stationary(env, seed)[-1][1]["balls_hit"] for seed in range(30)]
    assert 0.2 < np.mean(hit) < 0.8


def test_the_tally_counts_each_striker_that_touched_once():
    tally = ContactTally.empty(3, separation=0.1)
    assert tally.struck == 0
    for now, touching in ((0.0, [True, False, False]), (0.5, [True, True, False]), (1.0, [False, True, False])):
        tally.start_step()
        tally.record(np.array(touching), np.ones(3), now, 0.005)
    assert tally.total_hits == 4  # each touch 0.5 s after the last: a new hit (striker 0 twice, 1 twice)
    assert tally.struck == 2 == int(np.count_nonzero(tally.ever_hit))
