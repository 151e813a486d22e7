"""Dataclass configs from TOML files and key=value overrides."""

from __future__ import annotations

import pytest

from robopain.config import ConfigError, Profiles, as_dict, load_config
from robopain.study.run import RUN_PROFILES, RunConfig
from robopain.study.simulate import SimulateConfig


def test_defaults_without_file_or_overrides():
    assert load_config(RunConfig) == RunConfig()


def test_toml_file_and_overrides_combine(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text('[simulate]\nepisodes = 7\nball_counts = [2, 3]\npolicies = ["random"]\n')
    config = load_config(RunConfig, path, ["simulate.episodes=4", "simulate.video_policy=stationary"])
    assert config.simulate.episodes == 4
    assert config.simulate.ball_counts == (2, 3)
    assert config.simulate.policies == ("random",)
    assert config.simulate.video_policy == "stationary"
    assert as_dict(config)["simulate"]["episodes"] == 4


@pytest.mark.parametrize(
    "override, message",
    [
        ("simulate.episodez=3", "unknown config key 'simulate.episodez'"),
        ("simulate.episodes=many", "simulate.episodes must be int"),
        ("simulate.episodes=0", "simulate.episodes must be >= 1"),
        ("simulate.ball_counts=[-1]", "ball_counts"),
        ("simulate.policies=['dodge']", "unknown policy 'dodge'"),
        ("simulate.video_name='v.avi'", "video_name"),
        ("simulate", "key=value"),
    ],
)
def test_invalid_values_are_rejected_naming_the_key(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config(RunConfig, None, [override])


def test_missing_or_corrupt_files_are_clear_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(RunConfig, tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulate\nepisodes = ")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(RunConfig, bad)


def test_a_partial_table_keeps_the_fields_own_defaults():
    """``models.train`` defaults to 30 epochs (TrainConfig's own default is 250): overriding
    its seed must not reset the epochs; the same for a default factory's policy."""
    from robopain.study.anticipate import AnticipateConfig
    from robopain.study.detect import DetectConfig

    detect = load_config(DetectConfig, None, ["models.train.seed=4"])
    assert (detect.models.train.seed, detect.models.train.epochs) == (4, 30)
    anticipate = load_config(AnticipateConfig, None, ["moving_videos.videos=3"])
    assert (anticipate.moving_videos.videos, anticipate.moving_videos.policy) == (3, "random")


def test_profiles_are_a_file_a_file_per_table_or_the_defaults(tmp_path):
    profiles = Profiles(
        RunConfig, {"none": None, "one": "simulate-paper.toml", "tables": {"simulate": "simulate-paper.toml"}}
    )
    paper = Profiles(SimulateConfig, {"paper": "simulate-paper.toml"}).load("paper", None, [])
    assert profiles.names == ("none", "one", "tables")
    assert profiles.load("none", None, []) == profiles.load(None, None, []) == RunConfig()
    assert profiles.load("tables", None, ["detect.passes=8"]).simulate == paper
    assert RUN_PROFILES.load("paper", None, []).simulate == paper
    with pytest.raises(ConfigError, match="unknown config key 'episodes'"):
        profiles.load("one", None, [])  # a simulate file is not a whole run's config
    with pytest.raises(ConfigError, match="unknown profile 'huge'; choose one of none, one, tables"):
        profiles.load("huge", None, [])
    with pytest.raises(ConfigError, match="give either --profile or --config, not both"):
        profiles.load("none", tmp_path / "run.toml", [])
