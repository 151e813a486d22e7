"""The robopain command line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from robopain.cli import main
from robopain.sim.bench import BenchResults, format_results
from tests.fixtures import TINY_DETECT


def test_detect_run_then_evaluate_the_saved_detector(tmp_path, capsys):
    out = tmp_path / "detect"
    thesis_state = "--set=collect.env.wheel_encoders=false"  # evaluate must rebuild the env the detector knows
    assert main(["detect", "run", "--out", str(out), thesis_state, *(f"--set={item}" for item in TINY_DETECT)]) == 0
    assert "FN" in (out / "evaluation.md").read_text()
    for figure in ("max_score_histogram.png", "score_examples.png", "loss_curves.png"):
        assert (out / "figures" / figure).stat().st_size > 5000
    capsys.readouterr()
    code = main(["detect", "evaluate", "--detector", str(out / "detector.pt"), "--simulations", "3", "--seed", "7"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "stationary: 3 episodes" in printed and "random: 3 episodes" in printed


def test_detect_errors_name_the_problem(tmp_path, capsys):
    assert main(["detect", "evaluate", "--detector", str(tmp_path / "none.pt")]) == 2
    assert "does not exist" in capsys.readouterr().out
    assert main(["detect", "run", "--profile", "huge", "--out", str(tmp_path)]) == 2
    assert "unknown profile" in capsys.readouterr().out
    assert main(["detect", "run", "--out", str(tmp_path), "--set", "models.dropouts=[1.5]"]) == 2
    assert "dropout must be in [0, 1)" in capsys.readouterr().out


def test_run_rejects_a_bad_override_with_exit_code_2(tmp_path, capsys):
    assert main(["run", "--out", str(tmp_path), "--set", "simulate.episodes=-2"]) == 2
    assert "simulate.episodes must be >= 1" in capsys.readouterr().out


def test_run_reports_a_missing_config_file(tmp_path, capsys):
    assert main(["run", "--config", str(tmp_path / "missing.toml")]) == 2
    assert "does not exist" in capsys.readouterr().out


def test_sim_record_writes_a_gif(tmp_path, capsys):
    out = tmp_path / "ep.gif"
    assert main(["sim", "record", "--balls", "1", "--episodes", "1", "--out", str(out)]) == 0
    assert out.stat().st_size > 1000
    assert "hits/episode" in capsys.readouterr().out


def test_sim_record_writes_a_rotating_bar_video(tmp_path, capsys):
    out = tmp_path / "bar.gif"
    args = ["sim", "record", "--env", "rotating-bar", "--policy", "reach", "--episodes", "1", "--out", str(out)]
    assert main(args) == 0
    assert out.stat().st_size > 1000
    assert "strikes/episode" in capsys.readouterr().out


def test_sim_bench_prints_every_figure_and_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["sim", "bench", "--seconds", "0.15", "--rounds", "1", "--json", str(out)]) == 0
    figures = json.loads(out.read_text())["figures"]
    for name in ("physics_1ball", "camera_1ball", "floor_1ball", "overhead_1ball_pct", "async2_speedup",
                 "hopper_render", "ratio_vs_hopper_render", "physics_8ball", "bar_camera", "bar_camera_2arms",
                 "batched8_camera_vs_one_env", "batched8_state_vs_async8", "physics_1ball_vs_floor",
                 "physics_8ball_vs_floor", "independent2_camera_vs_one_env",
                 "independent2_state_vs_one_env", "independent2_blocks_camera_vs_one_env",
                 "independent2_blocks_state_vs_one_env"):  # fmt: skip
        assert name in figures
    assert figures["physics_1ball_vs_floor"] == figures["physics_1ball"] / figures["physics_floor_1ball"]
    measured = ("physics_1ball", "camera_1ball", "async2_1ball", "hopper_render", "bar_physics", "bar_camera",
                "batched8_camera", "async8_state", "independent2_camera", "independent2_state",
                "independent2_blocks_camera", "independent2_blocks_state", "physics_imu_1ball")  # fmt: skip
    assert all(figures[name] > 0 for name in measured)
    printed = capsys.readouterr().out
    assert "peer: Hopper-v5" in printed and "memory" in printed and "rss_per_further_world_mb" in printed
    assert printed.index("  64x64 camera, 1 ball (steps/s, one core): ") < printed.index("robopain sim bench")


def test_sim_bench_prints_ratios_to_two_decimals():
    results = BenchResults(seconds=1.0, rounds=1)
    results.add("physics_8ball", 100.0)
    results.add("physics_floor_8ball", 120.0)
    rows = dict(format_results(results))
    assert rows["physics only / its bare mj_step floor, 8 balls (target >= 0.9)"] == "0.83"
    assert rows["physics only, 8 balls (steps/s, one core)"] == "100.0"


def test_console_script_is_installed_beside_the_interpreter():
    script = Path(sys.executable).with_name("robopain")
    result = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "sim" in result.stdout


def test_detect_run_ray_flags_become_config_overrides():
    from robopain.cli import build_parser, detect_overrides

    parse = build_parser().parse_args
    assert detect_overrides(parse(["detect", "run", "--set", "passes=8"])) == ["passes=8"]
    assert detect_overrides(parse(["detect", "run", "--ray"])) == ["models.executor=ray"]
    assert detect_overrides(parse(["detect", "run", "--address", "10.0.0.1:6379"])) == [
        "models.executor=ray",
        "models.address=10.0.0.1:6379",
    ]
