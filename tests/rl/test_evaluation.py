"""The evaluation protocol, the baselines and the oracle planner."""

from __future__ import annotations

import numpy as np
import pytest

from robopain.data.transitions import SafeEnvConfig
from robopain.rl.agents import FixedAgent
from robopain.rl.evaluation import EvaluationConfig, evaluate_agent
from robopain.rl.oracle import OracleAgent, OracleConfig
from robopain.rl.tasks import TaskConfig

TASK = TaskConfig(task="tracking", image_size=16)
CONFIG = EvaluationConfig(seeds=2, simulations=3, num_envs=2, seed=123)


def make_env(camera: bool):
    return TASK.make_env(SafeEnvConfig(), camera)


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
