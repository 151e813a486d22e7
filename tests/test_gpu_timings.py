"""benchmarks/gpu_timings.py: the MNIST epoch and PPO timings, measured here on the CPU."""

from __future__ import annotations

import json

import pytest

from tests.fixtures import benchmark_script


@pytest.fixture(scope="module")
def script():
    return benchmark_script("gpu_timings")


def test_a_cell_s_timed_batches_scale_to_the_full_epoch_and_grid(script, tmp_path):
    out = tmp_path / "timings.json"
    argv = ["--device", "cpu", "--parts", "mnist", "--cells", "rnn", "--batches", "2", "--json", str(out)]
    report = script.main(argv)
    figures = report["mnist"]["rnn"]
    images = 2 * 128
    assert figures["timed_seconds"] > 0
    assert figures["epoch_seconds"] == pytest.approx(figures["timed_seconds"] * 60_000 / (images + images // 10))
    assert figures["grid_hours"] == pytest.approx(figures["epoch_seconds"] * 200 / 3600)
    assert report["mnist_grid_hours"] == pytest.approx(figures["grid_hours"])
    assert json.loads(out.read_text())["mnist"]["rnn"] == figures
    assert report["device"] == "cpu" and report["errors"] == {}


def test_a_part_that_fails_is_recorded_and_leaves_the_figures_already_measured(script, tmp_path, monkeypatch):
    def no_frames(device, steps):
        raise RuntimeError("no EGL here")

    monkeypatch.setattr(script, "ppo_steps_per_second", no_frames)
    out = tmp_path / "timings.json"
    script.main(["--device", "cpu", "--cells", "rnn", "--batches", "1", "--json", str(out)])
    written = json.loads(out.read_text())
    assert set(written["mnist"]) == {"rnn"}
    assert written["ppo_env_steps_per_s"] == {}
    assert "no EGL here" in written["errors"]["ppo:cpu"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--batches", "0"], "--batches must be >= 1"),
        (["--svdrnn-checkpoint-steps", "-1"], "--svdrnn-checkpoint-steps must be >= 0"),
        (["--ppo-steps", "4"], "--ppo-steps must be >= 8"),
    ],
)
def test_bad_arguments_are_refused_before_any_work(script, tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit):
        script.main([*argv, "--json", str(tmp_path / "timings.json")])
    assert message in capsys.readouterr().err
    assert not (tmp_path / "timings.json").exists()


def test_naming_cuda_on_a_machine_without_it_says_what_would_run(script, tmp_path):
    if script.torch.cuda.is_available():
        pytest.skip("CUDA is available here")
    with pytest.raises(RuntimeError, match="--device='cuda' needs CUDA"):
        script.main(["--device", "cuda", "--json", str(tmp_path / "timings.json")])


def test_a_short_ppo_run_reports_its_throughput_with_the_networks_on_the_cpu(script, tmp_path):
    report = script.main(["--device", "cpu", "--parts", "ppo", "--ppo-steps", "16", "--json", str(tmp_path / "t.json")])
    assert report["errors"] == {}
    assert set(report["ppo_env_steps_per_s"]) == {"cpu"} and report["ppo_env_steps_per_s"]["cpu"] > 0
