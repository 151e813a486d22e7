"""The sequence-benchmark harness: training, resuming, results and figures."""

from __future__ import annotations

import json

import pytest
import torch

from robopain.cells.benchmark import harness
from robopain.cells.benchmark.config import BENCH_PROFILES, RNNBenchConfig
from robopain.cells.benchmark.harness import RunKey, run_grid, train_run
from robopain.cells.benchmark.report import plot_curves, write_tables
from robopain.cli import main
from robopain.config import ConfigError

TINY = RNNBenchConfig(
    cells=("lstm", "irnn"), tasks=("add", "xor"), seeds=2, epochs=2, steps=8,
    train_size=64, validation_size=32, batch_size=32, hidden_size=6, learning_rate=1e-2,
)  # fmt: skip


def test_a_run_is_deterministic_for_its_seed_and_differs_between_seeds():
    first = train_run(TINY, RunKey("add", "lstm", 0))
    again = train_run(TINY, RunKey("add", "lstm", 0))
    other = train_run(TINY, RunKey("add", "lstm", 1))
    assert first["history"] == again["history"]
    assert first["history"] != other["history"]
    assert len(first["history"]["validation_loss"]) == TINY.epochs
    assert first["diverged_at_epoch"] is None and first["diverged_because"] is None


def test_an_lstm_learns_the_add_task():
    config = RNNBenchConfig(
        cells=("lstm",), tasks=("add",), seeds=1, epochs=12, steps=10, train_size=2000,
        validation_size=500, batch_size=50, hidden_size=16, learning_rate=1e-2,
    )  # fmt: skip
    record = train_run(config, RunKey("add", "lstm", 0))
    # predicting the mean sum gives the variance of a sum of two U(0,1): 1/6
    assert record["history"]["validation_loss"][-1] < 0.05 < 1 / 6


def test_grid_writes_every_run_and_a_rerun_trains_nothing(tmp_path, monkeypatch):
    records = run_grid(TINY, tmp_path)
    assert len(records) == 2 * 2 * 2
    assert (tmp_path / "runs" / "xor" / "irnn" / "seed1.json").is_file()
    assert "validation_accuracy" in records[-1]["history"]

    def must_not_train(*args, **kwargs):
        raise AssertionError("a finished run was trained again")

    monkeypatch.setattr(harness, "train_run", must_not_train)
    assert run_grid(TINY, tmp_path) == records


def test_an_interrupted_grid_resumes_with_the_missing_runs_only(tmp_path, monkeypatch):
    run_grid(TINY, tmp_path)
    (tmp_path / "runs" / "add" / "lstm" / "seed1.json").unlink()
    trained = []
    original = harness.train_run
    monkeypatch.setattr(harness, "train_run", lambda config, key, *a: trained.append(key) or original(config, key, *a))
    run_grid(TINY, tmp_path)
    assert trained == [RunKey("add", "lstm", 1)]


def test_an_interrupted_run_resumes_from_its_last_epoch_and_ends_as_an_uninterrupted_one(tmp_path, monkeypatch):
    config = RNNBenchConfig(**{**TINY.__dict__, "epochs": 3})
    key = RunKey("add", "lstm", 0)
    uninterrupted = train_run(config, key)
    checkpoint = tmp_path / "seed0.checkpoint.pt"
    evaluations = []
    real_evaluate = harness.evaluate

    def crash_in_the_second_epoch(*args):
        evaluations.append(1)
        if len(evaluations) == 2:
            raise KeyboardInterrupt
        return real_evaluate(*args)

    monkeypatch.setattr(harness, "evaluate", crash_in_the_second_epoch)
    with pytest.raises(KeyboardInterrupt):
        train_run(config, key, checkpoint)
    assert torch.load(checkpoint, weights_only=True)["epoch"] == 1
    monkeypatch.setattr(harness, "evaluate", lambda *args: evaluations.append(1) or real_evaluate(*args))
    evaluations.clear()
    resumed = train_run(config, key, checkpoint)
    assert len(evaluations) == 2  # epochs 2 and 3 only
    assert resumed["history"] == uninterrupted["history"]
    # a checkpoint of other settings is ignored, not resumed
    other = RNNBenchConfig(**{**config.__dict__, "learning_rate": 0.5})
    evaluations.clear()
    train_run(other, key, checkpoint)
    assert len(evaluations) == 3


def test_a_finished_run_leaves_no_checkpoint(tmp_path):
    run_grid(TINY, tmp_path)
    assert not list(tmp_path.rglob("*.checkpoint.pt"))


def test_changed_settings_invalidate_finished_runs(tmp_path):
    run_grid(TINY, tmp_path)
    longer = RNNBenchConfig(**{**TINY.__dict__, "epochs": 3})
    records = run_grid(longer, tmp_path)
    assert all(len(r["history"]["train_loss"]) == 3 for r in records)


def nan_forward(self, x):
    return torch.full((x.shape[0], self.head.out_features), float("nan"))


def nan_gradient_forward(self, x):
    zero = (self.head.bias * 0).sum()  # a finite output whose gradient is NaN (inf * 0)
    return torch.sqrt(zero).expand(x.shape[0], self.head.out_features)


def failed_svd_forward(self, x):
    raise torch.linalg.LinAlgError("linalg.svd: The algorithm failed to converge")


@pytest.mark.parametrize(
    ("forward", "because"),
    [
        (nan_forward, "non-finite training loss"),
        (nan_gradient_forward, "non-finite gradient"),
        (failed_svd_forward, "LinAlgError: linalg.svd: The algorithm failed to converge"),
    ],
)
def test_a_diverging_run_is_recorded_not_fatal(monkeypatch, forward, because):
    monkeypatch.setattr(harness.SequenceModel, "forward", forward)
    record = train_run(TINY, RunKey("add", "lstm", 0))
    assert record["diverged_at_epoch"] == 0
    assert record["diverged_because"] == because
    assert record["history"]["train_loss"] == [None, None]


def test_tables_and_figures(tmp_path):
    records = run_grid(TINY, tmp_path)
    markdown, csv_path = write_tables(records, tmp_path)
    text = markdown.read_text()
    assert "| add | lstm | 2 | 0 |" in text and "validation_accuracy" in text
    assert csv_path.read_text().count("\n") == 1 + 4
    figures = plot_curves(records, tmp_path)
    assert {p.name for p in figures} == {
        "add_train_loss.png", "add_validation_loss.png", "xor_train_loss.png", "xor_validation_loss.png",
        "xor_train_accuracy.png", "xor_validation_accuracy.png",
    }  # fmt: skip
    assert all(p.stat().st_size > 10_000 for p in figures)


def test_profiles_are_config_files_and_bad_values_name_the_key():
    smoke, paper = BENCH_PROFILES.load("smoke", None, []), BENCH_PROFILES.load("paper", None, [])
    assert paper.hidden_size == 50 and paper.learning_rate == 1e-4 and paper.epochs == 10 and paper.seeds == 10
    assert paper.layers == 2 and smoke.epochs < paper.epochs
    with pytest.raises(ConfigError, match="unknown cell 'lstn'"):
        BENCH_PROFILES.load("smoke", None, ["cells=['lstn']"])
    with pytest.raises(ValueError, match="unknown profile"):
        BENCH_PROFILES.load("huge", None, [])


def test_ray_executor_without_ray_explains_how_to_install_it(tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray":
            raise ModuleNotFoundError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(RuntimeError, match=r"pip install 'robopain\[ray\]'"):
        run_grid(TINY, tmp_path, executor="ray")


def test_cli_bench_rnn_with_a_config_file(tmp_path, capsys):
    config = tmp_path / "tiny.toml"
    config.write_text(
        'cells = ["gru"]\ntasks = ["multiply"]\nseeds = 2\nepochs = 2\nsteps = 6\n'
        "train_size = 32\nvalidation_size = 16\nbatch_size = 16\nhidden_size = 4\n"
    )
    out = tmp_path / "out"
    assert main(["bench", "rnn", "--config", str(config), "--out", str(out)]) == 0
    assert (out / "results.md").is_file() and (out / "figures" / "multiply_validation_loss.png").is_file()
    assert len(json.loads((out / "results.json").read_text())) == 2
    assert "multiply" in capsys.readouterr().out


@pytest.mark.xdist_group("ray")
def test_ray_executor_gives_the_sequential_results(tmp_path):
    ray = pytest.importorskip("ray")  # part of the test extra; skipped only outside it
    try:
        on_ray = run_grid(TINY, tmp_path / "ray", executor="ray")
    finally:
        ray.shutdown()
    sequential = run_grid(TINY, tmp_path / "sequential")
    assert [r["history"] for r in on_ray] == [r["history"] for r in sequential]
    assert (tmp_path / "ray" / "runs" / "add" / "irnn" / "seed0.json").is_file()


def test_where_a_run_trains_is_not_part_of_its_hash_and_the_record_names_it():
    key = RunKey("add", "lstm", 0)
    elsewhere = RNNBenchConfig(**{**TINY.__dict__, "device": "cuda:1", "gpus_per_run": 0.25})
    assert harness.run_hash(elsewhere, key) == harness.run_hash(TINY, key)
    assert train_run(RNNBenchConfig(**{**TINY.__dict__, "device": "cpu"}), key)["device"] == "cpu"


@pytest.mark.skipif(torch.cuda.is_available(), reason="on a CUDA machine auto trains on the GPU")
def test_auto_trains_on_the_cpu_here_exactly_as_cpu_does():
    key = RunKey("xor", "gru", 0)
    auto = train_run(TINY, key)
    assert auto["device"] == "cpu"
    assert auto["history"] == train_run(RNNBenchConfig(**{**TINY.__dict__, "device": "cpu"}), key)["history"]


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_a_run_on_cuda_learns_what_it_learns_on_the_cpu():
    key = RunKey("add", "lstm", 0)
    on_gpu = train_run(RNNBenchConfig(**{**TINY.__dict__, "device": "cuda"}), key)
    on_cpu = train_run(RNNBenchConfig(**{**TINY.__dict__, "device": "cpu"}), key)
    assert on_gpu["device"].startswith("cuda")
    assert on_gpu["history"]["validation_loss"] == pytest.approx(on_cpu["history"]["validation_loss"], rel=1e-3)


@pytest.mark.parametrize(("device", "gpus"), [("cpu", 0), ("cuda", 0.25)])
def test_on_ray_a_run_asks_for_a_gpu_share_only_when_it_trains_on_cuda(tmp_path, monkeypatch, device, gpus):
    asked = {}

    def record_the_request(fn, jobs, executor, address, num_gpus):
        asked["num_gpus"] = num_gpus
        return iter(())

    monkeypatch.setattr(harness, "run_jobs", record_the_request)
    run_grid(RNNBenchConfig(**{**TINY.__dict__, "device": device, "gpus_per_run": 0.25}), tmp_path, executor="ray")
    assert asked["num_gpus"] == gpus


@pytest.mark.parametrize(("override", "message"), [("device='gpu'", "device must be 'auto', 'cpu'"),
                                                    ("gpus_per_run=1.5", "gpus_per_run must be in")])  # fmt: skip
def test_a_bad_device_setting_names_the_key(override, message):
    with pytest.raises(ConfigError, match=message):
        BENCH_PROFILES.load("smoke", None, [override])


def test_svdrnns_tie_broadening_decides_svdrnn_runs_only():
    other = RNNBenchConfig(**{**TINY.__dict__, "svdrnn_tie_broadening": 0.1})
    assert harness.run_hash(other, RunKey("add", "lstm", 0)) == harness.run_hash(TINY, RunKey("add", "lstm", 0))
    assert harness.run_hash(other, RunKey("add", "svdrnn", 0)) != harness.run_hash(TINY, RunKey("add", "svdrnn", 0))
    model = harness.SequenceModel("svdrnn", 2, 4, 1, 2, **harness.cell_options(other, "svdrnn"))
    assert [cell.tie_broadening for cell in model.stack.cells] == [0.1, 0.1]
    with pytest.raises(ConfigError, match="svdrnn_tie_broadening must be >= 0"):
        BENCH_PROFILES.load("smoke", None, ["svdrnn_tie_broadening=-1.0"])


def test_checkpointing_is_not_part_of_the_hash_and_trains_the_same_run():
    key = RunKey("add", "gru", 0)
    chunked = RNNBenchConfig(**{**TINY.__dict__, "checkpoint_steps": 3})
    assert harness.run_hash(chunked, key) == harness.run_hash(TINY, key)
    plain, again = train_run(TINY, key), train_run(chunked, key)
    assert again["history"]["validation_loss"] == pytest.approx(plain["history"]["validation_loss"], rel=1e-5)


def test_a_run_interrupted_within_an_epoch_resumes_from_its_last_batch_checkpoint(tmp_path, monkeypatch):
    config = RNNBenchConfig(**{**TINY.__dict__, "epochs": 3, "checkpoint_every_batches": 1})  # 2 batches an epoch
    key = RunKey("xor", "gru", 0)
    uninterrupted = train_run(config, key)
    checkpoint = tmp_path / "seed0.checkpoint.pt"
    saves = []
    real_save = harness._save_checkpoint

    def crash_after_the_fourth_save(path, state):
        real_save(path, state)
        saves.append((state["epoch"], state["batch"]))
        if len(saves) == 4:
            raise KeyboardInterrupt

    monkeypatch.setattr(harness, "_save_checkpoint", crash_after_the_fourth_save)
    with pytest.raises(KeyboardInterrupt):
        train_run(config, key, checkpoint)
    assert saves == [(0, 1), (0, 2), (1, 0), (1, 1)]  # the second epoch's first batch done
    monkeypatch.setattr(harness, "_save_checkpoint", real_save)
    assert train_run(config, key, checkpoint)["history"] == uninterrupted["history"]
