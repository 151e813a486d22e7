"""The evaluation protocol, the baselines and the oracle planner."""

from __future__ import annotations

import numpy as np
import pytest

from robopain.bodies import DodgeBallBody
from robopain.rl.agents import FixedAgent, WeaveAgent
from robopain.rl.evaluation import EvaluationConfig, evaluate_agent
from robopain.rl.oracle import OracleAgent, OracleConfig
from robopain.rl.tasks import TaskConfig

TASK = TaskConfig(task="tracking", image_size=16)
CONFIG = EvaluationConfig(seeds=2, simulations=3, num_envs=2, seed=123)


def make_env(camera: bool):
    return TASK.make_env(DodgeBallBody(), camera)


def test_every_agent_plays_the_same_episodes_and_hits_are_the_simulators_count():
    first = evaluate_agent(FixedAgent("stationary"), make_env, CONFIG)
    second = evaluate_agent(FixedAgent("stationary"), make_env, CONFIG)
    np.testing.assert_array_equal(first.hits, second.hits)
    assert first.hits.shape == (2, 3) and first.seed_means().shape == (2,)
    env = make_env(False)  # simulation 2 of seed 1, replayed by hand
    env.reset(seed=CONFIG.episode_seed(1, 2))
    hits, done = 0, False
    while not done:
        _, _, terminated, truncated, info = env.step(2)
        hits += info["hits"]
        done = terminated or truncated
    assert hits == first.hits[1, 2] > 0
    with pytest.raises(ValueError, match="seeds"):
        EvaluationConfig(seeds=0)


def test_the_oracle_beats_every_constant_action_on_the_tracking_task():
    constants = {a: evaluate_agent(FixedAgent(a), make_env, CONFIG).hits.sum() for a in ("0", "stationary", "4")}
    oracle = OracleAgent(OracleConfig())
    result = evaluate_agent(oracle, make_env, CONFIG)
    assert result.hits.sum() < min(constants.values())
    assert result.hits.sum() <= 1 and oracle.searches > 0
    with pytest.raises(ValueError, match="switch_steps"):
        OracleConfig(horizon=10, switch_steps=(12,))
    with pytest.raises(TypeError, match="Dodge Ball"):
        OracleAgent().attach([object()])


def test_the_weave_reads_only_the_robots_position_and_turns_back_near_the_ends():
    weave = WeaveAgent(turn_at=0.8)
    weave.attach([None, None])
    xs = [(0.0, 0.0), (0.5, 0.9), (0.9, 0.1), (-0.5, -0.9), (0.0, 0.0)]
    starts = [True, False, False, False, True]
    actions = []
    for (a, b), start in zip(xs, starts, strict=True):
        state = np.zeros((2, 15), np.float32)
        state[:, 0], state[:, 3] = (a, b), 1.0  # x, and qw: heading +x
        actions.append(weave.act({"state": state}, np.array([start, start])).tolist())
    assert actions == [[0, 0], [0, 4], [4, 4], [4, 0], [0, 0]]  # 0 full right, 4 full left
    with pytest.raises(ValueError, match="turn_at"):
        WeaveAgent(turn_at=0)


def test_the_blind_weave_beats_every_constant_action_on_the_tracking_task():
    config = EvaluationConfig(seeds=1, simulations=24, num_envs=4, seed=7)
    constants = [evaluate_agent(FixedAgent(a), make_env, config).hits.mean() for a in ("1", "3")]  # the best two
    assert evaluate_agent(WeaveAgent(), make_env, config).hits.mean() < 0.75 * min(constants)


def test_a_blindfolded_agent_sees_black_frames_and_everything_else_as_before():
    from robopain.rl.agents import BlindfoldedAgent, WeaveAgent

    class Seeing:
        name, needs_camera = "eyes", True

        def attach(self, envs):
            self.envs = envs

        def seed(self, seed):
            self.seeded = seed

        def act(self, observations, episode_starts):
            self.seen = observations
            return np.zeros(len(episode_starts), dtype=np.int64)

    inner = Seeing()
    agent = BlindfoldedAgent(inner)
    frames = np.full((2, 6, 4, 4), 200, dtype=np.uint8)
    state = np.ones((2, 15), dtype=np.float32)
    agent.seed(7)
    agent.act({"frames": frames, "state": state}, np.array([True, False]))
    assert agent.name == "eyes_blindfolded" and inner.seeded == 7
    assert not inner.seen["frames"].any() and inner.seen["frames"].shape == frames.shape
    np.testing.assert_array_equal(inner.seen["state"], state)
    assert frames.all()  # the caller's observation is left alone
    with pytest.raises(ValueError, match="nothing to blindfold"):
        BlindfoldedAgent(WeaveAgent())


def test_a_video_of_an_agent_replays_its_graded_episodes(tmp_path):
    from robopain.rl.agents import AgentPolicy
    from robopain.sim.video import record_video

    config = EvaluationConfig(seeds=1, simulations=2, num_envs=2, seed=123)
    graded = evaluate_agent(WeaveAgent(turn_at=0.3), make_env, config)
    env = TASK.make_env(DodgeBallBody(), True, render_mode="rgb_array", render_size=(48, 64))
    agent = AgentPolicy(WeaveAgent(turn_at=0.3), env)
    seeds = [config.episode_seed(0, k) for k in range(2)]
    shown = record_video(env, agent, seeds, tmp_path / "weave.gif", "weave", episode_start=agent.start)
    assert [r.hits for r in shown] == graded.hits[0].tolist()
    assert (tmp_path / "weave.gif").stat().st_size > 0


def test_the_stage_grades_validation_episodes_apart_from_the_graded_ones(tmp_path):
    from robopain.study.rl import RLConfig, run_rl
    from tests.rl.test_rewards import _detector

    detector = _detector(threshold=1.0).save(tmp_path / "detector.pt")
    graded, validation = EvaluationConfig(seeds=1, simulations=2, seed=500), EvaluationConfig(seeds=1, simulations=2)
    config = RLConfig(task=TASK, learners=(), baselines=("stationary",), oracle=False, evaluation=graded,
                      validation=validation)  # fmt: skip
    result = run_rl(config, detector, tmp_path / "rl", episodes="validation")
    expected = evaluate_agent(FixedAgent("stationary"), make_env, validation)
    np.testing.assert_array_equal(result.evaluations["stationary"].hits, expected.hits)
    assert result.summary["episodes"] == "validation"
    assert "validation episodes from reset seed 40000" in (tmp_path / "rl" / "evaluation.md").read_text()
    with pytest.raises(ValueError, match="overlap the graded"):
        RLConfig(evaluation=EvaluationConfig(seed=60_100))  # the default validation range: 60,000-60,199
