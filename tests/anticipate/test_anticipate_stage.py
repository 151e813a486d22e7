"""The anticipate stage end to end on a tiny configuration, and its command line."""

from __future__ import annotations

import json
from dataclasses import asdict, replace

import numpy as np
import pytest

from robopain.anticipate.videos import VideoConfig
from robopain.cli import main
from robopain.config import ConfigError, load_config
from robopain.data.header import recorded_settings
from robopain.sim import BallLaunch, DodgeBallEnv
from robopain.sim.episodes import run_episode
from robopain.sim.policies import make_policy
from robopain.study.anticipate import ANTICIPATE_PROFILES, STUDY_LAUNCH, AnticipateConfig
from robopain.study.stages import changed_keys
from tests.fixtures import TINY_ANTICIPATE


def test_anticipate_run_writes_models_report_and_figures_then_reuses_the_models(detector_file, tmp_path, capsys):
    out = tmp_path / "anticipate"
    arguments = ["anticipate", "run", "--detector", str(detector_file), "--out", str(out)]
    assert main([*arguments, *(f"--set={item}" for item in TINY_ANTICIPATE)]) == 0
    printed = capsys.readouterr().out
    assert "Collision anticipation" in printed and "One-ball task" in printed
    summary = json.loads((out / "evaluation.json").read_text())
    assert set(summary["grades"]) == {"stateful", "window"}
    policies = {row["policy"] for row in summary["avoidance"]}
    assert policies == {"stationary", "random", "full right", "full left", "stateful"}
    assert all(len(table) == 1 and len(table[0]) == 2 for table in summary["avoidance hits"].values())
    assert summary["label agreement"]["moving"]["videos"] == 3
    for name in ("videos.h5", "moving_videos.h5", "anticipators/stateful.pt", "anticipators/window.pt",
                 "evaluation.md", "avoidance.csv", "figures/training_curves.png", "figures/accuracy_by_frame.png",
                 "figures/avoidance_boxplot.png", "figures/activations_layer0_hidden.png",
                 "figures/activations_layer2_cell.png"):  # fmt: skip
        assert (out / name).is_file(), name
    report = (out / "evaluation.md").read_text()
    assert "per-frame test accuracy" in report
    assert "aimed from the launch point; start offset std (0.2, 0, 0) m" in report  # the study's launch
    stamp = (out / "anticipators" / "stateful.pt").stat().st_mtime_ns
    assert main([*arguments, *(f"--set={item}" for item in TINY_ANTICIPATE)]) == 0
    assert (out / "anticipators" / "stateful.pt").stat().st_mtime_ns == stamp  # reused, not retrained


def test_benchmark_command_prints_and_writes_the_figures(tmp_path, capsys):
    out = tmp_path / "speed.json"
    assert main(["anticipate", "benchmark", "--steps", "5", "--json", str(out)]) == 0
    assert "stateful / window speed" in capsys.readouterr().out
    assert json.loads(out.read_text())["results"]["stateful"]["steps"] == 5


def test_bad_configs_and_a_missing_detector_are_named(tmp_path, capsys):
    assert main(["anticipate", "run", "--detector", str(tmp_path / "none.pt"), "--out", str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().out
    with pytest.raises(ConfigError, match="avoidance_modes"):
        load_config(AnticipateConfig, None, ["modes=['window']"])
    with pytest.raises(ConfigError, match="image_size must agree"):
        load_config(AnticipateConfig, None, ["videos.image_size=96"])
    with pytest.raises(ConfigError, match="camera_samples must agree"):
        load_config(AnticipateConfig, None, ["videos.camera_samples=4"])
    with pytest.raises(ConfigError, match="camera_samples must be an int"):
        load_config(AnticipateConfig, None, ["videos.camera_samples=-1", "moving_videos.camera_samples=-1"])
    with pytest.raises(ConfigError, match="launch must agree"):
        load_config(AnticipateConfig, None, ["videos.launch.aim_from=ball"])
    with pytest.raises(ConfigError, match="aim_from"):
        load_config(AnticipateConfig, None, ["videos.launch.aim_from=sky", "moving_videos.launch.aim_from=sky"])
    both = ["videos.launch.aim_from=ball", "moving_videos.launch.aim_from=ball"]
    assert load_config(AnticipateConfig, None, both).videos.launch.aim_from == "ball"
    with pytest.raises(ConfigError, match="moving_videos.policy"):
        load_config(AnticipateConfig, None, ["moving_videos.policy=stationary"])
    assert ANTICIPATE_PROFILES.load("paper", None, []).videos.videos == 2800


def test_the_study_launch_is_the_default_and_older_records_keep_the_benchmark_launch():
    config = AnticipateConfig()
    assert config.videos.launch == config.moving_videos.launch == STUDY_LAUNCH
    benchmark = ANTICIPATE_PROFILES.load("benchmark-launch", None, [])
    assert benchmark.videos.launch == benchmark.moving_videos.launch == BallLaunch()
    assert benchmark.moving_videos == replace(config.moving_videos, launch=BallLaunch())  # the rest kept
    # a video file or stage record from before `launch` existed has no launch key: it was the benchmark's
    older = {
        name: {key: value for key, value in asdict(getattr(benchmark, name)).items() if key != "launch"}
        for name in ("videos", "moving_videos")
    }
    assert recorded_settings(json.dumps(older["videos"]), VideoConfig) == benchmark.videos
    assert changed_keys(older, {"videos": benchmark.videos, "moving_videos": benchmark.moving_videos}) == []
    changed = changed_keys(older, {"videos": config.videos, "moving_videos": config.moving_videos})
    assert [key.split(":")[0] for key in changed] == ["moving_videos.launch", "videos.launch"]


def test_on_the_study_launch_the_ball_start_decides_the_outcome():
    env = DodgeBallEnv(num_balls=1, launch=STUDY_LAUNCH, camera_observation=False)
    stationary = make_policy("stationary")
    offsets, hits = [], []
    for seed in range(24):
        hits.append(run_episode(env, stationary, seed).hits > 0)
        offsets.append(abs(env.launch_draw().positions[0, 0]))  # the episode's draw, kept after it ends
    env.close()
    offsets, hits = np.array(offsets), np.array(hits)
    assert 0 < hits.sum() < len(hits)
    assert offsets[hits].max() < offsets[~hits].min()  # a sideways start of more than the robot's reach misses
