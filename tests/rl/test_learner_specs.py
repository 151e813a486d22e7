"""What a learner's name means comes from its spec, not from parsing the name."""

from __future__ import annotations

from robopain.rl.dqn import DQNConfig
from robopain.rl.held_q import HeldQConfig
from robopain.rl.learners import LEARNER_SPECS
from robopain.rl.networks import NETWORKS
from robopain.rl.ppo import PPOConfig
from robopain.rl.reinforce import ReinforceConfig
from robopain.study.rl import LEARNERS, RLConfig, _learner_config


def test_every_learner_gets_its_algorithms_settings_from_its_spec():
    config = RLConfig()
    kinds = {"reinforce": ReinforceConfig, "ppo": PPOConfig, "dqn": DQNConfig, "qrdqn": DQNConfig, "heldq": HeldQConfig}
    assert tuple(LEARNER_SPECS) == LEARNERS
    for name, spec in LEARNER_SPECS.items():
        settings = _learner_config(config, name)
        assert isinstance(settings, kinds[spec.algorithm]), name
        if spec.algorithm == "reinforce":
            assert settings.network == spec.network and spec.network in NETWORKS
        if spec.algorithm == "ppo":
            assert settings.recurrent == spec.recurrent
            assert (settings.extractor == "combined") == (not spec.sees), name
        if isinstance(settings, DQNConfig):
            assert settings.algorithm == spec.algorithm, name


def test_only_learners_that_see_feel_fear_and_held_action_q_never():
    feeling = {name for name, spec in LEARNER_SPECS.items() if spec.feels_fear}
    assert "ppo_cnn" in feeling and "reinforce_convirnn" in feeling
    assert not feeling & {"ppo_blind", "heldq_cnn", "heldq_ground_truth"}
    assert {n for n, s in LEARNER_SPECS.items() if s.reward == "ground_truth"} == {
        "ppo_ground_truth",
        "heldq_ground_truth",
    }
