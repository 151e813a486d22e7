"""``robopain run`` end to end on a tiny config: stages, cache, --force, kill and resume, report."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from robopain.cli import main
from robopain.study.run import STAGE_NAMES
from robopain.study.stages import read_record
from tests.fixtures import TINY_ANTICIPATE, TINY_DETECT, TINY_RL

# one worker runs every test here (pytest -n --dist loadgroup), so the module's tiny study runs once
pytestmark = pytest.mark.xdist_group("tiny_study")

TINY_RUN = [
    "--set=simulate.episodes=3",
    "--set=simulate.video_episodes=1",
    "--set=simulate.video_balls=1",
    *(f"--set=detect.{item}" for item in TINY_DETECT),
    *(f"--set=anticipate.{item}" for item in TINY_ANTICIPATE),
    *(f"--set=rl.{item}" for item in TINY_RL),
]


def robopain(*args) -> list[str]:
    """The command line of ``robopain ARGS`` in a fresh interpreter of this environment."""
    return [sys.executable, "-m", "robopain.cli", *map(str, args)]


def results(run_dir: Path) -> dict:
    """A run's numbers that must not depend on how it was run (no timings)."""
    detect = json.loads((run_dir / "detect" / "evaluation.json").read_text())
    anticipate = json.loads((run_dir / "anticipate" / "evaluation.json").read_text())
    rl = json.loads((run_dir / "rl" / "evaluation.json").read_text())
    return {
        "detectors": [{k: v for k, v in row.items() if k != "calibration s"} for row in detect["rows"]],
        "models": [model["best_validation_loss"] for model in detect["models"]],
        "anticipation": anticipate["grades"],
        "label agreement": anticipate["label agreement"],
        "one ball": anticipate["avoidance hits"],
        "eight balls": rl["hits"],
    }


def finished(run_dir: Path) -> dict[str, str | None]:
    return {name: (read_record(run_dir, name) or {}).get("finished") for name in STAGE_NAMES}


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    """A whole tiny study, run once by a separate process (as the kill-and-resume run is)."""
    out = tmp_path_factory.mktemp("study") / "run"
    done = subprocess.run(robopain("run", "--out", out, *TINY_RUN), capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    (out / "stdout.txt").write_text(done.stdout)
    return out


def copy_of(run_dir: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(run_dir, tmp_path / "copy"))


def test_every_stage_writes_its_part_of_the_run_directory(tiny_run):
    printed = (tiny_run / "stdout.txt").read_text()
    assert "[10/10] report: done" in printed and "10 of 10 stages ran, 0 cached" in printed
    assert "This run beside the thesis" in printed
    assert all(read_record(tiny_run, name)["status"] == "done" for name in STAGE_NAMES)
    summary = json.loads((tiny_run / "simulate" / "summary.json").read_text())
    rows = {(row["num_balls"], row["policy"]): row for row in summary["summaries"]}
    assert set(rows) == {(1, "stationary"), (1, "random"), (8, "stationary"), (8, "random")}
    assert rows[(8, "stationary")]["mean_hits"] > 0  # eight balls at a stationary robot: some hit
    for name in ("simulate/dodgeball.mp4", "simulate/scene.png", "detect/safe_transitions.h5", "detect/detector.pt",
                 "detect/figures/loss_curves.png", "anticipate/videos.h5", "anticipate/anticipators/stateful.pt",
                 "anticipate/figures/avoidance_boxplot.png", "rl/learners/ppo_cnn/model.zip",
                 "rl/learners/reinforce_cnn/checkpoint.pt", "rl/figures/hits_boxplot.png", "report.html"):  # fmt: skip
        assert (tiny_run / name).stat().st_size > 1000, name
    record = json.loads((tiny_run / "config.json").read_text())
    assert record["config"]["simulate"]["episodes"] == 3
    assert record["seeds"]["detect.collect.seed"] == record["config"]["detect"]["collect"]["seed"]
    assert record["provenance"]["dependencies"]["mujoco"] and record["provenance"]["robopain"]
    for curves in ("dynamics/w128-128-128-128-128_tanh_p0.1", "anticipators/stateful", "learners/ppo_cnn",
                   "learners/reinforce_cnn"):  # fmt: skip
        header, *epochs = (tiny_run / "metrics" / f"{curves}.csv").read_text().splitlines()
        assert epochs and ("loss" in header or "timesteps" in header), curves
        assert list((tiny_run / "metrics" / "tensorboard" / curves).glob("events.out.tfevents.*")), curves
    rl = json.loads((tiny_run / "rl" / "evaluation.json").read_text())
    assert set(rl["agents"]) == {"stationary", "4", "reinforce_cnn", "ppo_cnn", "oracle"}
    assert rl["agents"]["oracle"]["hits"] <= rl["agents"]["stationary"]["hits"]


def test_a_rerun_skips_every_finished_stage(tiny_run, tmp_path, capsys):
    run = copy_of(tiny_run, tmp_path)
    before = finished(run)
    assert main(["run", "--out", str(run), *TINY_RUN]) == 0
    assert "0 of 10 stages ran, 10 cached" in capsys.readouterr().out
    assert finished(run) == before


def test_a_changed_setting_is_refused_until_its_stage_is_forced(tiny_run, tmp_path, capsys):
    run = copy_of(tiny_run, tmp_path)
    before = finished(run)
    changed = [*TINY_RUN, "--set=anticipate.avoidance.simulations=3"]
    assert main(["run", "--out", str(run), *changed]) == 2
    printed = capsys.readouterr().out
    assert "stage 'anticipation'" in printed and "avoidance.simulations: 2 -> 3" in printed
    assert "--force anticipation" in printed and finished(run) == before
    assert main(["run", "--out", str(run), *changed, "--force", "anticipation"]) == 0
    after = finished(run)
    redone = {name for name in STAGE_NAMES if after[name] != before[name]}
    assert redone == {"anticipation", "report"}  # the RL stages do not depend on it
    grades = json.loads((run / "anticipate" / "evaluation.json").read_text())["avoidance"]
    assert grades[0]["episodes"] == 3


def test_a_run_killed_mid_stage_resumes_to_the_same_result(tiny_run, tmp_path):
    out = tmp_path / "killed"
    process = subprocess.Popen(robopain("run", "--out", out, *TINY_RUN), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)  # fmt: skip
    record, deadline = out / "stages" / "anticipators.json", time.monotonic() + 600
    try:
        while not (record.is_file() and json.loads(record.read_text())["status"] == "running"):
            assert process.poll() is None, "the run ended before its anticipators stage began"
            assert time.monotonic() < deadline, "the anticipators stage never began"
            time.sleep(0.02)
        time.sleep(0.2)
    finally:
        process.kill()
        process.wait()
    assert read_record(out, "anticipators")["status"] == "running", "the kill came after the stage had finished"
    before = finished(out)
    resumed = subprocess.run(robopain("run", "--out", out, *TINY_RUN), capture_output=True, text=True, timeout=900)
    assert resumed.returncode == 0, resumed.stdout[-3000:] + resumed.stderr[-3000:]
    assert "5 of 10 stages ran, 5 cached" in resumed.stdout
    after = finished(out)
    assert all(after[name] == before[name] for name in ("simulate", "safe_data", "dynamics", "detector", "videos"))
    assert results(out) == results(tiny_run)


def test_the_report_has_every_thesis_figure_and_the_comparison(tiny_run):
    text = (tiny_run / "report.md").read_text()
    assert "## This run beside the thesis" in text and "0 FP / 10 FN of 150 simulations" in text
    assert "91.183 %" in text and "66 Hz / 5 Hz" in text and "| oracle |" in text
    for figure in ("3.1", "3.2", "3.3", "4.1", "4.2", "4.3", "4.4", "4.5", "5.2"):
        assert f"Fig. {figure}:" in text, figure
    assert "Figs. 3.4-3.8:" in text and "Figs. 5.1 and 5.3" in text
    page = (tiny_run / "report.html").read_text()
    assert page.count("<img ") == text.count("![") > 10
    assert page.count('src="data:image/png;base64,') == page.count("<img ")  # self-contained
    assert "<table>" in page and "<figcaption>" in page


def test_report_rebuilds_a_partial_run_and_refuses_a_stranger(tiny_run, tmp_path, capsys):
    run = copy_of(tiny_run, tmp_path)
    shutil.rmtree(run / "rl")
    (run / "report.md").unlink()
    assert main(["report", str(run)]) == 0
    text = (run / "report.md").read_text()
    assert "Not run yet: stage `rl_evaluation`" in text and "Fig. 3.2:" in text and "Fig. 5.2" not in text
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "is not a run directory" in capsys.readouterr().out


def test_a_saved_policy_of_the_run_is_graded_again(tiny_run, tmp_path, capsys):
    run = copy_of(tiny_run, tmp_path)
    policy = f"saved={run / 'rl' / 'learners' / 'ppo_cnn' / 'model.zip'}"
    tiny = [f"--set={item}" for item in TINY_RL]
    detector = ["--detector", str(run / "detect" / "detector.pt")]
    out = tmp_path / "regraded"
    evaluate = ["rl", "evaluate", "--out", str(out), *detector, *tiny, "--set=evaluation.seeds=1", "--set=learners=[]"]
    assert main([*evaluate, "--set=evaluation.simulations=2", "--policy", policy]) == 0
    regraded = json.loads((out / "evaluation.json").read_text())
    assert regraded["hits"]["saved"] == results(tiny_run)["eight balls"]["ppo_cnn"]
    assert main(["rl", "evaluate", "--out", str(tmp_path / "none"), *detector, *tiny]) == 2
    capsys.readouterr()
    graded = (run / "rl" / "evaluation.json").read_bytes()
    assert main(["rl", "evaluate", "--out", str(run / "rl"), *detector, *tiny, "--policy", policy]) == 2
    assert "inside the run directory" in capsys.readouterr().out
    assert (run / "rl" / "evaluation.json").read_bytes() == graded  # the run's results are kept


BROWSER = Path("/usr/bin/chromium")


def open_in_chromium(page_file: Path, screenshot: Path | None = None) -> dict:
    """Open ``page_file`` in headless Chromium: its images, title, h2 headings, the dialogs a
    script opened, and the elements that could run script (``[onerror]``, ``[onload]``, ``svg``,
    ``script``); optionally a full-page screenshot."""
    required = os.environ.get("ROBOPAIN_REQUIRE_BROWSER") == "1"  # CI installs Chromium and sets this
    try:
        from playwright.sync_api import sync_playwright
    except ModuleNotFoundError:
        if required:
            raise
        pytest.skip("playwright is not installed (pip install -e '.[test]')")
    if not BROWSER.is_file():
        if required:
            pytest.fail(f"{BROWSER} is missing: apt-get install chromium")
        pytest.skip(f"no Chromium at {BROWSER} (apt-get install chromium)")
    flags = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--no-first-run"]  # fmt: skip
    dialogs: list[str] = []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(BROWSER), args=flags)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            page.on("dialog", lambda dialog: (dialogs.append(dialog.message), dialog.dismiss()))
            page.goto(page_file.as_uri())
            page.wait_for_timeout(300)  # let any onerror / onload handler fire
            found = {
                "images": page.evaluate("Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.alt])"),
                "title": page.title(),
                "headings": page.evaluate("Array.from(document.querySelectorAll('h2')).map(h => h.textContent)"),
                "scripting": page.evaluate("document.querySelectorAll('[onerror], [onload], svg, script').length"),
                "text": page.inner_text("body"),
            }
            if screenshot is not None:
                page.screenshot(path=str(screenshot), full_page=True)
        finally:
            browser.close()
    return found | {"dialogs": dialogs}


def test_the_report_renders_in_headless_chromium(tiny_run, tmp_path):
    """Every figure of report.html decodes in a real browser; the screenshot is kept for people."""
    shot = tmp_path / "report.png"
    found = open_in_chromium(tiny_run / "report.html", shot)
    images = found["images"]
    assert len(images) > 10 and all(complete and width > 100 for complete, width, _ in images), images
    assert found["title"].startswith("robopain report") and "This run beside the thesis" in found["headings"]
    from PIL import Image

    screenshot = Image.open(shot).convert("RGB")
    assert screenshot.height > 5000  # the whole page: tables and thirteen figures
    assert len(screenshot.getcolors(maxcolors=1 << 20) or range(1 << 20)) > 1000  # figures drawn, not blank


def test_hostile_file_names_in_a_run_run_no_script_in_its_report(tiny_run, tmp_path):
    run = copy_of(tiny_run, tmp_path)
    video = "<img src=x onerror=alert(1)>.gif"
    figure = "<svg onload=alert(2)>](javascript:alert(3)).png"
    (run / "simulate" / video).write_bytes(b"GIF89a")
    shutil.copyfile(run / "detect" / "figures" / "loss_curves.png", run / "detect" / "figures" / figure)
    outside = tmp_path / "outside.png"
    outside.write_bytes(b"not for the report")
    (run / "detect" / "figures" / "link.png").symlink_to(outside)  # a figure that points out of the run
    assert main(["report", str(run)]) == 0
    page = (run / "report.html").read_text()
    assert "<img src=x" not in page and "<svg" not in page  # shown as &lt;img ..., text
    assert not re.search(r'(href|src)="\s*javascript:', page)
    assert base64.b64encode(outside.read_bytes()).decode() not in page
    found = open_in_chromium(run / "report.html")
    assert found["dialogs"] == [] and found["scripting"] == 0
    assert video in found["text"]  # shown as the file name it is


def test_the_paper_profile_composes_every_section_of_the_thesis_protocol():
    from robopain.study.run import RUN_PROFILES, study_stages

    config = RUN_PROFILES.load("paper", None, [])
    assert config.simulate.episodes == 200
    assert len(config.detect.models.specs()) == 19 and config.detect.models.train.epochs == 250
    assert config.anticipate.videos.videos == 2800 and len(config.rl.learners) == 7
    assert config.rl.evaluation.seeds == 10 and config.rl.evaluation.simulations == 50
    assert [stage.name for stage in study_stages(config)] == list(STAGE_NAMES)
    with pytest.raises(ValueError, match="unknown profile 'huge'"):
        RUN_PROFILES.load("huge", None, [])


def test_run_refuses_an_unknown_stage_to_force(tmp_path, capsys):
    assert main(["run", "--out", str(tmp_path / "run"), "--force", "dynamic"]) == 2
    printed = capsys.readouterr().out
    assert "--force dynamic: no such stage; the stages are simulate, safe_data, dynamics" in printed
    assert not (tmp_path / "run" / "config.json").exists()


def test_every_study_setting_decides_a_stage_and_names_only_real_stages():
    """A setting no stage's record holds would let a rerun reuse results made differently (the cache
    key is derived from the config's fields, robopain.config.decides); a misspelt stage would drop it."""
    from dataclasses import fields

    from robopain.study.run import RunConfig, study_stages

    stages = study_stages(RunConfig())
    for section in fields(RunConfig):
        for setting in fields(getattr(RunConfig(), section.name)):
            named = setting.metadata.get("stages", ())
            assert set(named) <= set(STAGE_NAMES), (section.name, setting.name, named)
            if setting.metadata.get("runtime"):
                assert not any(setting.name in (stage.config or {}) for stage in stages if stage.name in named)
                continue
            holders = [s.name for s in stages if s.config and setting.name in s.config]
            assert holders, f"{section.name}.{setting.name} decides no stage"


@pytest.mark.parametrize(
    "override, stages",
    [
        ("rl.deterministic=false", {"rl_evaluation"}),
        ("rl.training_start_spread=0.5", {"rl_train"}),
        ("rl.task.task='thesis'", {"rl_train", "rl_evaluation"}),
        ("detect.belief='sampled'", {"detector"}),
        ("detect.models.executor='ray'", set()),  # how it runs, not what it computes
        ("detect.models.device='cuda'", set()),
        ("rl.vectorization='async'", set()),
        ("simulate.video_name='v.gif'", {"simulate"}),
    ],
)
def test_a_changed_setting_changes_the_cache_key_of_the_stages_it_decides(override, stages):
    from robopain.config import as_json_data
    from robopain.study.run import RUN_PROFILES, RunConfig, study_stages

    before = {s.name: as_json_data(s.config) for s in study_stages(RunConfig())}
    after = {s.name: as_json_data(s.config) for s in study_stages(RUN_PROFILES.load(None, None, [override]))}
    assert {name for name in before if before[name] != after[name]} == stages
