"""Fault injection: SIGKILL a long job at random points, rerun it, and check it resumed and lost
nothing it had finished. ``ROBOPAIN_KILL_POINTS`` (default 2) sets how many kill points each job
gets; ``benchmarks/reliability.py`` runs more of them for the docs' reliability table."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

KILL_POINTS = int(os.environ.get("ROBOPAIN_KILL_POINTS", "2"))

PRELUDE = """
import sys, torch
torch.set_num_threads(1)
from pathlib import Path
import robopain.anticipate.videos, robopain.study.detect, robopain.rl.ppo, robopain.rl.tasks  # the slow imports
out = Path(sys.argv[1])
print("ready", flush=True)
"""
"""Every job starts with this: it prints ``ready`` once its imports are done, when its work begins."""
JOBS = {
    "safe_data": """
from robopain.data.transitions import CollectConfig, collect_transitions
collect_transitions(CollectConfig(transitions=28_800, num_envs=4, seed=3), out / "safe.h5")
""",
    "videos": """
from robopain.anticipate.videos import VideoConfig, collect_videos
from robopain.detect.detector import PerturbationDetector
detector = PerturbationDetector.load(sys.argv[2])
collect_videos(VideoConfig(videos=12, num_envs=2, seed=5), detector, out / "videos.h5")
""",
    "dynamics": """
from robopain.data.transitions import load_transitions
from robopain.study.detect import DetectConfig, ModelGridConfig, train_models
from robopain.detect.dynamics import TrainConfig
grid = ModelGridConfig(widths=((16,) * 5, (24,) * 5, (32,) * 5), train=TrainConfig(epochs=4))
train_models(DetectConfig(models=grid), load_transitions(sys.argv[2]), out)
""",
    "ppo": """
from stable_baselines3.common.vec_env import DummyVecEnv
from robopain.rl.ppo import PPOConfig, train_ppo
from robopain.rl.rewards import VecIntrinsicReward
from robopain.detect.detector import PerturbationDetector
from robopain.rl.observations import PolicyObservation
from robopain.rl.tasks import TaskConfig
from robopain.bodies import DodgeBallBody
task = TaskConfig(task="thesis", num_balls=1, image_size=16)
make = lambda: PolicyObservation(task.make_env(DodgeBallBody()))
venv = VecIntrinsicReward(DummyVecEnv([make, make]), PerturbationDetector.load(sys.argv[2]))
config = PPOConfig(env_steps=640, num_envs=2, n_steps=16, batch_size=16, n_epochs=1, checkpoint_every=64)
train_ppo(venv, config, out / "ppo")
""",
}


def launch(job: str, out: Path, *extra: str) -> subprocess.Popen:
    out.mkdir(parents=True, exist_ok=True)
    code = PRELUDE + JOBS[job]
    environment = {**os.environ, "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen([sys.executable, "-c", code, str(out), *extra], env=environment,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    assert process.stdout.readline() == "ready\n", process.communicate()[1][-3000:]
    return process


def finish(process: subprocess.Popen, timeout: float = 300) -> None:
    _, errors = process.communicate(timeout=timeout)
    assert process.returncode == 0, errors[-3000:]


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every finished file under ``folder`` (not the temporary files of atomic writes)."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in folder.rglob("*")
        if p.is_file() and ".partial" not in p.name
    }


def h5_columns(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as handle:
        columns = {}
        handle.visititems(
            lambda name, item: columns.update({name: item[:]}) if isinstance(item, h5py.Dataset) else None
        )
        return columns


def model_weights(folder: Path) -> dict[str, list[np.ndarray]]:
    return {
        p.name: [t.numpy() for t in torch.load(p, weights_only=True)["state_dict"].values()]
        for p in sorted((folder / "models").glob("*.pt"))
    }


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    """A detector file and a safe-data file the jobs read."""
    from robopain.data.transitions import collect_transitions
    from tests.fixtures import SMALL_COLLECT
    from tests.rl.test_rewards import _detector

    folder = tmp_path_factory.mktemp("inputs")
    detector = _detector(threshold=1.0)
    detector.metadata = {"env": {}}
    detector.save(folder / "detector.pt")
    collect_transitions(SMALL_COLLECT, folder / "safe.h5")
    return {"detector": folder / "detector.pt", "safe": folder / "safe.h5"}


ARGUMENTS = {"safe_data": (), "videos": ("detector",), "dynamics": ("safe",), "ppo": ("detector",)}
REFERENCES: dict[str, tuple[Path, float]] = {}


def reference(job: str, inputs, tmp_path_factory) -> tuple[Path, float]:
    """The job run once without a kill: its output folder and the wall time of its work (s)."""
    if job not in REFERENCES:
        out = tmp_path_factory.mktemp(f"{job}_reference")
        process = launch(job, out, *(str(inputs[k]) for k in ARGUMENTS[job]))
        start = time.perf_counter()
        finish(process)
        REFERENCES[job] = (out, time.perf_counter() - start)
    return REFERENCES[job]


def check_resumed(job: str, resumed: Path, uninterrupted: Path, before_rerun: dict[str, bytes]) -> None:
    after = snapshot(resumed)
    if job in ("safe_data", "videos"):
        name = "safe.h5" if job == "safe_data" else "videos.h5"
        ours, theirs = h5_columns(resumed / name), h5_columns(uninterrupted / name)
        assert ours.keys() == theirs.keys()
        for key in ours:
            np.testing.assert_array_equal(ours[key], theirs[key], err_msg=key)
    elif job == "dynamics":
        finished = [name for name in before_rerun if name.startswith("models/")]
        assert all(after[name] == before_rerun[name] for name in finished)  # kept, not retrained
        ours, theirs = model_weights(resumed), model_weights(uninterrupted)
        assert ours.keys() == theirs.keys()
        for name in ours:
            for a, b in zip(ours[name], theirs[name], strict=True):
                np.testing.assert_array_equal(a, b, err_msg=name)
    else:
        kept = [name for name in before_rerun if name.startswith("ppo/checkpoints/")]
        assert all(after[name] == before_rerun[name] for name in kept)  # no checkpoint lost or rewritten
        settings = json.loads((resumed / "ppo" / "ppo_config.json").read_text())
        with zipfile.ZipFile(resumed / "ppo" / "model.zip") as archive:
            assert archive.testzip() is None
            assert json.loads(archive.read("data"))["num_timesteps"] >= settings["env_steps"]  # trained to the end


@pytest.mark.parametrize("point", range(KILL_POINTS))
@pytest.mark.parametrize("job", list(JOBS))
def test_a_job_killed_at_a_random_point_resumes_and_loses_nothing(job, point, inputs, tmp_path, tmp_path_factory):
    uninterrupted, seconds = reference(job, inputs, tmp_path_factory)
    delay = np.random.default_rng([point, len(job)]).uniform(0.05, 0.8) * seconds  # into its work
    extra = [str(inputs[k]) for k in ARGUMENTS[job]]
    out = tmp_path / "run"
    for _ in range(4):  # a job that ran faster than its reference finished first: kill it sooner
        shutil.rmtree(out, ignore_errors=True)
        process = launch(job, out, *extra)
        time.sleep(delay)
        if process.poll() is None:
            break
        delay /= 2
    assert process.poll() is None, f"the {job} job kept finishing before its kill point"
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    before_rerun = snapshot(out)
    finish(launch(job, out, *extra))
    check_resumed(job, out, uninterrupted, before_rerun)
