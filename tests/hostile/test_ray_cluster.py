"""The distributed path for real: a Ray head and a second worker node on this machine (loopback
only), a sweep sent there with ``--address``, the worker node killed mid-sweep."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from robopain.cli import main
from robopain.parallel import run_jobs
from tests.study.test_sweep import TINY_BENCH

pytestmark = pytest.mark.xdist_group("ray")  # one Ray test at a time (pytest -n --dist loadgroup)

CELLS = ["rnn", "lstm", "peephole_lstm", "gru", "ugrnn", "plus_rnn", "irnn", "indrnn"]
#: Ray resolves a loopback address to the machine's own IP unless its clusters are local-only
#: (this switch, made for single-machine platforms): with it every node and driver stays on 127.0.0.1.
LOOPBACK_ONLY = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}


def sweep_file(folder: Path, executor: str) -> Path:
    path = folder / f"sweep_{executor}.toml"
    base = [*TINY_BENCH, "epochs=4", "steps=30"]
    path.write_text(
        f"study = 'bench-rnn'\nprofile = 'smoke'\nbase = {json.dumps(base)}\nexecutor = '{executor}'\n"
        f"[grid]\ncells = {json.dumps([[cell] for cell in CELLS])}\n"
    )
    return path


def graded_rows(out: Path) -> list[dict]:
    """The sweep's rows without timings (those differ between any two runs)."""
    trials = json.loads((out / "sweep.json").read_text())["trials"]
    return [
        {k: v for k, v in row.items() if "second" not in k and "time" not in k} for t in trials for row in t["rows"]
    ]


def test_a_sweep_on_a_two_node_cluster_finishes_after_its_worker_node_is_killed(tmp_path, monkeypatch):
    pytest.importorskip("ray.tune")
    from ray.cluster_utils import Cluster

    for name, value in LOOPBACK_ONLY.items():
        monkeypatch.setenv(name, value)
    loopback = {"node_ip_address": "127.0.0.1", "include_dashboard": False}
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, **loopback})
    try:
        worker = cluster.add_node(num_cpus=1, **loopback)
        cluster.wait_for_nodes()
        out = tmp_path / "cluster"
        command = [sys.executable, "-m", "robopain.cli", "sweep", "--config", str(sweep_file(tmp_path, "ray")),
                   "--address", cluster.address, "--out", str(out)]  # fmt: skip
        environment = {**os.environ, **LOOPBACK_ONLY, "RAY_ADDRESS": ""}
        sweep = subprocess.Popen(command, env=environment, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline = time.monotonic() + 240
        while not list(out.glob("trials/*/result.json")) and sweep.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)  # until the first trial has finished: the others are running or waiting
        assert sweep.poll() is None, "the sweep ended before the node could be killed"
        cluster.remove_node(worker)  # kills the node's raylet and every worker process on it
        printed, _ = sweep.communicate(timeout=300)
        if sweep.returncode != 0:  # Tune gave a trial up: a rerun resumes the finished ones
            rerun = subprocess.run(command, env=environment, capture_output=True, text=True, timeout=300)
            assert rerun.returncode == 0, printed[-2000:] + rerun.stdout[-2000:]
    finally:
        cluster.shutdown()
    local = tmp_path / "local"
    assert main(["sweep", "--config", str(sweep_file(tmp_path, "sequential")), "--out", str(local)]) == 0
    assert graded_rows(out) == graded_rows(local) and len(graded_rows(local)) == len(CELLS)


def _double(x: int) -> int:
    return 2 * x


def test_no_address_means_a_local_ray_instance_even_when_ray_address_is_set(monkeypatch):
    pytest.importorskip("ray")
    import ray

    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:9")  # nothing listens there
    try:
        assert sorted(result for _, result in run_jobs(_double, [(1,), (2,)], "ray", None)) == [2, 4]
    finally:
        ray.shutdown()
