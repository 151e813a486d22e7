"""Hostile files and directories: each is refused with a clear error, and nothing already written is lost."""

from __future__ import annotations

import base64
import json
import os
import zipfile
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from robopain.atomic import write_bytes_atomic
from robopain.cli import main
from robopain.config import build
from robopain.data.rounds import RoundWriter
from robopain.data.transitions import TransitionDataError, collect_transitions, load_transitions
from robopain.detect.detector import PerturbationDetector
from robopain.rl.ppo import PPOConfig, ppo_finished, train_ppo
from robopain.study.rl import RLConfig, load_agent
from robopain.study.simulate import SimulateConfig
from robopain.study.stages import Stage, StageError, digest, run_stages
from tests.fixtures import SMALL_COLLECT
from tests.rl.test_learners import BODY, ONE_BALL, _reinforce_venv
from tests.rl.test_rewards import _detector


class _Touch:
    """A pickle that creates a file when it is loaded: the code a hostile checkpoint would run."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_a_checkpoint_that_would_run_code_is_refused_and_runs_nothing(tmp_path):
    marker = tmp_path / "pwned"
    hostile = tmp_path / "checkpoint.pt"
    torch.save({"config": {}, "network": _Touch(marker), "optimiser": {}, "counters": {"env_steps": 1}}, hostile)
    with pytest.raises(ValueError, match="holds more than tensors and plain data"):
        load_agent("hostile", hostile, RLConfig(task=ONE_BALL), BODY)
    with pytest.raises(ValueError, match="holds more than tensors"):
        PerturbationDetector.load(hostile)
    assert not marker.exists()


@pytest.fixture(scope="module")
def tiny_ppo(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ppo")
    config = PPOConfig(env_steps=32, num_envs=2, n_steps=16, batch_size=16, n_epochs=1, checkpoint_every=32)
    train_ppo(_reinforce_venv(_detector(1.0), False), config, out)
    return out


def test_an_sb3_model_with_a_hostile_pickle_inside_loads_its_weights_and_runs_nothing(tiny_ppo, tmp_path):
    marker = tmp_path / "pwned"
    folder = tmp_path / "policy"
    folder.mkdir()
    (folder / "ppo_config.json").write_text((tiny_ppo / "ppo_config.json").read_text())
    with zipfile.ZipFile(tiny_ppo / "model.zip") as source, zipfile.ZipFile(folder / "model.zip", "w") as target:
        for item in source.infolist():
            content = source.read(item)
            if item.filename == "data":
                data = json.loads(content)
                payload = base64.b64encode(__import__("pickle").dumps(_Touch(marker))).decode()
                data["observation_space"] = {":type:": "x", ":serialized:": payload}
                data["policy_class"] = {":type:": "x", ":serialized:": payload}
                content = json.dumps(data).encode()
            target.writestr(item, content)
    agent = load_agent("hostile", folder / "model.zip", RLConfig(task=ONE_BALL), BODY)
    assert agent.needs_camera and not marker.exists()
    (folder / "ppo_config.json").unlink()
    with pytest.raises(FileNotFoundError, match="must hold exactly one of ppo_config.json"):
        load_agent("hostile", folder / "model.zip", RLConfig(task=ONE_BALL), BODY)


def test_a_truncated_model_zip_is_not_finished_and_training_falls_back_to_the_newest_good_checkpoint(
    tiny_ppo, tmp_path
):
    out = tmp_path / "run"
    out.mkdir()
    for name in ("ppo_config.json", "model.zip"):
        (out / name).write_bytes((tiny_ppo / name).read_bytes())
    (out / "checkpoints").mkdir()
    good = out / "checkpoints" / "model_32_steps.zip"
    good.write_bytes((tiny_ppo / "checkpoints" / "model_32_steps.zip").read_bytes())
    config = build(PPOConfig, json.loads((out / "ppo_config.json").read_text()))
    assert ppo_finished(config, out)
    whole = (out / "model.zip").read_bytes()
    (out / "model.zip").write_bytes(whole[: len(whole) // 2])  # a kill mid-write without atomic writes
    assert not ppo_finished(config, out)
    newest = out / "checkpoints" / "model_48_steps.zip"
    newest.write_bytes(good.read_bytes()[:1000])
    with pytest.warns(UserWarning, match="skipping a damaged checkpoint"):
        model = train_ppo(_reinforce_venv(_detector(1.0), False), config, out)
    assert model.num_timesteps == 32 and ppo_finished(config, out)  # resumed from model_32, nothing left to train


def test_a_detector_with_a_nan_threshold_or_missing_parts_is_refused(tmp_path):
    detector = _detector(threshold=1.0)
    detector.save(tmp_path / "good.pt")
    payload = torch.load(tmp_path / "good.pt", weights_only=True)
    for name, change in (
        ("nan threshold", {"threshold": float("nan")}),
        ("zero threshold", {"threshold": 0.0}),
        ("unknown setting", {"settings": {**payload["settings"], "colour": "red"}}),
        ("no models", {"models": []}),
    ):
        path = tmp_path / f"{name}.pt"
        torch.save({**payload, **change}, path)
        with pytest.raises(ValueError, match="not a valid detector file"):
            PerturbationDetector.load(path)
    broken = {k: v for k, v in payload.items() if k != "threshold_info"}
    torch.save(broken, tmp_path / "partial.pt")
    with pytest.raises(ValueError, match="missing key 'threshold_info'"):
        PerturbationDetector.load(tmp_path / "partial.pt")
    assert PerturbationDetector.load(tmp_path / "good.pt").threshold == 1.0


def _chunk_offset(path: Path, name: str) -> int:
    with h5py.File(path, "r") as handle:
        return handle[name].id.get_chunk_info(0).byte_offset


def test_flipped_bytes_in_a_dataset_are_an_error_naming_the_file(tmp_path):
    path = tmp_path / "safe.h5"
    collect_transitions(SMALL_COLLECT, path)
    with h5py.File(path, "r") as handle:
        assert all(handle[name].fletcher32 for name in ("state", "action", "next_state", "episode", "split"))
    offset = _chunk_offset(path, "state")
    with open(path, "r+b") as handle:
        handle.seek(offset)
        block = bytearray(handle.read(4096))
        handle.seek(offset)
        handle.write(bytes(b ^ 0xFF for b in block))
    with pytest.raises(TransitionDataError, match=f"{path}.*Fletcher-32 checksum"):
        load_transitions(path, SMALL_COLLECT)


def _stop_before_assembly(monkeypatch) -> None:
    """Make collections stop after their last round, before the rounds are assembled (a kill there)."""

    def stop(self, extra=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(RoundWriter, "assemble", stop)


def test_a_damaged_round_file_is_written_again_and_rounds_of_other_settings_are_refused(tmp_path, monkeypatch):
    whole = collect_transitions(SMALL_COLLECT, tmp_path / "whole.h5")
    path, rounds = tmp_path / "safe.h5", tmp_path / "safe.h5.rounds"
    with monkeypatch.context() as patch:
        _stop_before_assembly(patch)
        with pytest.raises(KeyboardInterrupt):
            collect_transitions(SMALL_COLLECT, path)
    files = sorted(rounds.glob("round_*.h5"))
    assert len(files) == SMALL_COLLECT.rounds and not path.exists()
    with pytest.raises(TransitionDataError, match="holds rounds of another collection"):
        collect_transitions(replace(SMALL_COLLECT, seed=4), path)
    assert len(sorted(rounds.glob("round_*.h5"))) == SMALL_COLLECT.rounds  # nothing deleted
    files[2].write_bytes(files[2].read_bytes()[:500])  # a round truncated (a full disk)
    resumed = collect_transitions(SMALL_COLLECT, path)
    for name in ("train", "validation", "test"):
        np.testing.assert_array_equal(resumed.splits[name].state, whole.splits[name].state)
    assert not rounds.exists()


def test_a_video_name_with_folders_is_refused():
    for name in ("../../outside.gif", "/tmp/outside.mp4", "a/b.mp4", "..", ".hidden.gif", "a\\b.gif"):
        with pytest.raises(ValueError, match="video_name must be a plain file name"):
            SimulateConfig(video_name=name)
    assert SimulateConfig(video_name="my video.gif").video_name == "my video.gif"


def test_force_in_a_directory_that_is_not_a_run_directory_deletes_nothing(tmp_path):
    precious = tmp_path / "simulate" / "precious.txt"
    precious.parent.mkdir()
    precious.write_text("keep me")
    stage = Stage("simulate", "writes simulate/", lambda run_dir: None, None, (), ("simulate",))
    with pytest.raises(StageError, match="is not a run directory"):
        run_stages([stage], tmp_path, force=("simulate",))
    assert precious.read_text() == "keep me" and not (tmp_path / "stages").exists()
    assert main(["run", "--out", str(tmp_path), "--force", "simulate"]) == 2
    assert precious.read_text() == "keep me"


def test_a_standalone_command_refuses_a_folder_of_a_run_directory(tmp_path, capsys):
    run_dir = tmp_path / "run"
    stage = Stage("simulate", "writes nothing", lambda run_dir: None, None, (), ())
    run_stages([stage], run_dir)
    (run_dir / "rl").mkdir()
    (run_dir / "rl" / "evaluation.json").write_text("{}")
    assert main(["rl", "evaluate", "--out", str(run_dir / "rl"), "--detector", str(tmp_path / "none.pt")]) == 2
    assert "inside the run directory" in capsys.readouterr().out
    assert (run_dir / "rl" / "evaluation.json").read_text() == "{}"


def test_markup_in_an_error_message_prints_as_text(capsys):
    assert main(["run", "--set", "a[/x]=1", "--out", "unused"]) == 2
    assert "unknown config key 'a[/x]'" in capsys.readouterr().out


def test_hostile_policy_names_are_refused(capsys):
    assert main(["rl", "evaluate", "--policy", "<img src=x onerror=alert(1)>=model.zip"]) == 2
    assert "--policy name" in capsys.readouterr().out


def test_partial_files_of_a_killed_atomic_write_do_not_change_a_folder_digest(tmp_path):
    (tmp_path / "model.pt").write_bytes(b"weights")
    before = digest(tmp_path)
    leftover = tmp_path / ".model.pt.abc123.partial"
    leftover.write_bytes(b"half")
    assert digest(tmp_path) == before
    (tmp_path / "other.pt").write_bytes(b"x")
    assert digest(tmp_path) != before


def test_an_interrupted_atomic_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "result.json"
    path.write_text("old")

    def fail(handle):
        handle.write(b"new, half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_bytes_atomic(path, fail)
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["result.json"]


def test_error_hints_name_commands_that_exist():
    import re

    from robopain.cli import build_parser

    source = Path(__file__).parents[2] / "src" / "robopain"
    mentioned = set()
    for file in source.rglob("*.py"):
        mentioned |= set(re.findall(r"robopain ((?:detect|anticipate|rl|sim|bench) [a-z]+)", file.read_text()))
    parser = build_parser()
    for command in sorted(mentioned):
        with pytest.raises(SystemExit) as exit_code:
            parser.parse_args([*command.split(), "--help"])
        assert exit_code.value.code == 0, command
    assert {"detect run", "rl evaluate"} <= mentioned
    assert np.all([" " in c for c in mentioned])


@pytest.mark.parametrize(
    "override",
    ["rl.reward.scale=inf", "rl.ppo.learning_rate=inf", "anticipate.train.learning_rate=inf", "simulate.seed=-1",
     "detect.collect.seed=-5", "detect.collect.env.time_limit=inf", "detect.collect.env.time_limit=1e300",
     "detect.collect.env.control_period=1e308", "rl.ppo.learning_rate=nan"],
)  # fmt: skip
def test_values_that_used_to_fail_late_are_refused_naming_their_key(override, capsys):
    assert main(["run", "--set", override, "--out", "unused"]) == 2
    key = override.partition("=")[0]
    assert key.rsplit(".", 1)[-1] in capsys.readouterr().out
    assert not Path("unused").exists()


def test_a_second_command_on_a_locked_output_directory_stops_at_once(tmp_path, capsys):
    from robopain.study.stages import standalone_output

    with standalone_output(tmp_path / "out"):
        assert main(["rl", "evaluate", "--out", str(tmp_path / "out"), "--detector", str(tmp_path / "none.pt")]) == 2
    assert "another robopain command is using" in capsys.readouterr().out
