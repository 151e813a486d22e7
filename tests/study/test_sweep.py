"""``robopain sweep``: trials from split keys and grids, shared base stages, Ray Tune, no reruns."""

from __future__ import annotations

import csv
import json

import pytest

from robopain.cli import main
from robopain.config import ConfigError
from robopain.study.run import RunConfig
from robopain.study.stages import read_record
from robopain.study.sweep import SweepConfig, SweepError, load_sweep_config, run_sweep, trial_config, trials
from robopain.study.sweep_bench import BENCH_SWEEP
from robopain.study.sweep_run import RUN_SWEEP, touched_stages

from .test_study import TINY_RUN

TINY_BASE = tuple(item.removeprefix("--set=") for item in TINY_RUN)
TINY_BENCH = ("cells=['rnn', 'lstm']", "tasks=['add']", "seeds=1", "epochs=1", "steps=5", "train_size=64",
              "validation_size=32", "batch_size=32", "hidden_size=4")  # fmt: skip


def test_split_keys_and_the_grid_multiply_into_trials():
    sweep = SweepConfig(study="run", profile="paper", split=("detect.models.widths", "detect.models.activations",
                        "detect.models.dropouts"), grid={"detect.passes": [16, 64]})  # fmt: skip
    points = trials(sweep, RUN_SWEEP.base_config(sweep))
    assert len(points) == 3 * 2 * 3 * 2 and len({t.id for t in points}) == len(points)
    first = points[0].settings
    assert first == {"detect.models.widths": [[60, 40, 30, 20, 20]], "detect.models.activations": ["leaky_relu"],
                     "detect.models.dropouts": [0.6], "detect.passes": 16}  # fmt: skip
    config = trial_config(points[0], RUN_SWEEP.base_config(sweep))
    assert [spec.name for spec in config.detect.models.specs()][0] == "w60-40-30-20-20_leaky_relu_p0.6"


def test_the_paper_dynamics_sweep_is_the_thesis_18_models():
    sweep = load_sweep_config("dynamics18", None, [])
    points = trials(sweep, RUN_SWEEP.base_config(sweep))
    configs = [trial_config(point, RUN_SWEEP.base_config(sweep)) for point in points]
    assert len(points) == 18
    assert all(len(c.detect.models.specs()) == 1 and not c.detect.models.ensemble for c in configs)
    assert touched_stages(RUN_SWEEP.base_config(sweep), configs[0]) == {"dynamics"}


def test_a_trial_asks_ray_for_gpus_only_when_told():
    assert SweepConfig(grid={"detect.passes": [8]}).trial_resources == {"cpu": 1}
    shared = SweepConfig(grid={"detect.passes": [8]}, cpus_per_trial=2, gpus_per_trial=0.25)
    assert shared.trial_resources == {"cpu": 2, "gpu": 0.25}
    with pytest.raises(ValueError, match="gpus_per_trial must be in"):
        SweepConfig(grid={"detect.passes": [8]}, gpus_per_trial=1.5)


def test_bad_sweeps_are_refused_with_the_reason(tmp_path):
    with pytest.raises(ValueError, match="needs split keys or a grid"):
        SweepConfig()
    with pytest.raises(ValueError, match="both in split and in grid"):
        SweepConfig(split=("detect.passes",), grid={"detect.passes": [1]})
    with pytest.raises(ValueError, match="at least one value"):
        SweepConfig(grid={"detect.passes": []})
    with pytest.raises(ConfigError, match="'detect.pases' is not a setting"):
        trials(SweepConfig(grid={"detect.pases": [1]}), RunConfig())
    with pytest.raises(ConfigError, match="split key 'detect.passes' must be a non-empty list"):
        trials(SweepConfig(split=("detect.passes",)), RunConfig())
    sweep = SweepConfig(grid={"detect.passes": [0]})
    with pytest.raises(ConfigError, match="trial detect.passes=0: invalid config"):
        trial_config(trials(sweep, RunConfig())[0], RunConfig())
    with pytest.raises(ConfigError, match="give a sweep"):
        load_sweep_config(None, None, [])
    with pytest.raises(ConfigError, match="no stage 'detectr'; the stages are simulate, safe_data"):
        run_sweep(SweepConfig(grid={"detect.passes": [8]}, until="detectr"), RUN_SWEEP, tmp_path / "sweep")
    with pytest.raises(ConfigError, match="of the 'run' study, not of 'bench-rnn'"):
        run_sweep(SweepConfig(grid={"detect.passes": [8]}), BENCH_SWEEP, tmp_path / "sweep")
    assert not (tmp_path / "sweep").exists()  # refused before anything is written


def test_touched_stages_are_those_whose_settings_change():
    base = RunConfig()
    sweep = SweepConfig(grid={"rl.ppo.seed": [3], "anticipate.avoidance.seeds": [2]})
    assert touched_stages(base, trial_config(trials(sweep, base)[0], base)) == {"rl_train", "anticipation"}


def test_a_run_sweep_shares_its_base_stages_and_never_reruns_a_trial(tmp_path, capsys):
    config = tmp_path / "passes.toml"
    config.write_text(
        f"study = 'run'\nbase = {json.dumps(list(TINY_BASE))}\nuntil = 'detector'\nexecutor = 'sequential'\n"
        "[grid]\n'detect.passes' = [8, 16]\n"
    )
    out = tmp_path / "sweep"
    assert main(["sweep", "--config", str(config), "--out", str(out)]) == 0
    with (out / "sweep.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [row["detect.passes"] for row in rows] == ["8", "16"] and all(row["FN"] != "" for row in rows)
    base_finished = read_record(out / "base", "safe_data")["finished"]
    assert read_record(out / "base", "detector") is None  # the stage every trial changes
    assert read_record(out / "base", "simulate") is None  # not needed for the detector
    results = sorted((out / "trials").glob("*/result.json"))
    assert len(results) == 2
    for result in results:
        run = result.parent / "run"
        assert read_record(run, "safe_data")["finished"] == base_finished  # shared, not recomputed
        assert read_record(run, "detector")["status"] == "done" and read_record(run, "videos") is None
        assert (run / "detect" / "safe_transitions.h5").stat().st_nlink >= 2  # hard-linked to the base's
        assert (run / "stages" / ".lock").stat().st_nlink == 1  # its own lock, not the base's
    stamps = [result.stat().st_mtime_ns for result in results]
    capsys.readouterr()
    assert main(["sweep", "--config", str(config), "--out", str(out)]) == 0
    assert [result.stat().st_mtime_ns for result in results] == stamps
    assert "2 trials" in capsys.readouterr().out


@pytest.mark.xdist_group("ray")
def test_a_benchmark_sweep_runs_its_trials_on_ray_tune(tmp_path):
    sweep = SweepConfig(study="bench-rnn", profile="smoke", base=TINY_BENCH, split=("cells",), executor="ray")
    records = run_sweep(sweep, BENCH_SWEEP, tmp_path)
    assert [record["settings"] for record in records] == [{"cells": ["rnn"]}, {"cells": ["lstm"]}]
    assert [row["cell"] for record in records for row in record["rows"]] == ["rnn", "lstm"]
    assert (tmp_path / "ray" / "tune").is_dir()  # Tune's own experiment records
    assert "| cells | task | cell |" in (tmp_path / "sweep.md").read_text()


def test_a_failed_trial_is_reported_and_the_others_are_kept(tmp_path):
    missing = tmp_path / "no-mnist"
    sweep = SweepConfig(study="bench-rnn", profile="smoke", base=(*TINY_BENCH, f"mnist_dir='{missing}'"),
                        grid={"tasks": [["add"], ["seq_mnist"]]}, executor="sequential")  # fmt: skip
    with pytest.raises(SweepError, match=r'1 of 2 trials failed[\s\S]*tasks=\["seq_mnist"\]: .*no-mnist'):
        run_sweep(sweep, BENCH_SWEEP, tmp_path / "sweep")
    table = (tmp_path / "sweep" / "sweep.md").read_text()
    assert "# Sweep: 1 trials" in table and "add" in table
