"""Render the README's headline results table from the result files in ``benchmarks/results/``.

    python benchmarks/headline_table.py [--update README.md]

Every figure comes from a result file (the folder is named in each row; ``INDEX.md``
there names the command that made it); the thesis' figures and the targets are the
specification. With ``--update`` the table between ``<!-- headline:start -->`` and
``<!-- headline:end -->`` of that file is replaced; otherwise it is printed.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from docs_tables import (
    HELDQ_CURRICULUM_SEEDS,
    HELDQ_EXPLORING_FULL_SPEEDS_SEEDS,
    HELDQ_FULL_SPEEDS_SEEDS,
    HELDQ_TRACKING_SEEDS,
    HELDQ_TRAINED_FULL_SPEEDS_DE2_SEEDS,
    HELDQ_TRAINED_FULL_SPEEDS_SEEDS,
    THESIS_STOP_GRADED,
    graded_seeds,
)
from markers import replace_between
from robopain.rl.learners import LEARNER_SPECS
from robopain.study.report import anticipation_rows, detection_rows, eight_ball_rows
from robopain.study.rl_report import best_constant
from robopain.tables import markdown_table

RESULTS = Path(__file__).resolve().parent / "results"
START, END = "<!-- headline:start -->", "<!-- headline:end -->"


def _read(name: str):
    return json.loads((RESULTS / name).read_text())


def sequence_rows() -> list[tuple[str, str, str, str, str]]:
    """Chapter 2: the add task's final validation MSE, mean over seeds, best cell and SVDRNN."""
    finals: dict[str, list[float]] = {}
    for record in _read("rnn_paper_add/results.json"):
        if record.get("diverged_at_epoch") is None:
            finals.setdefault(record["cell"], []).append(record["history"]["validation_loss"][-1])
    means = {cell: statistics.mean(values) for cell, values in finals.items()}
    best = min(means, key=means.get)
    exact = f"exact gradient: {means['svdrnn']:.3f} ({len(finals['svdrnn'])} seeds)"
    rerun = sorted((RESULTS / "rnn_paper_add_svdrnn").glob("seed*.json"))
    broadened = [json.loads(path.read_text()) for path in rerun]
    broadened_finals = [r["history"]["validation_loss"][-1] for r in broadened if r["diverged_at_epoch"] is None]
    seeds = _read("rnn_paper_add_svdrnn/config.json")["seeds"]
    if broadened_finals:
        svdrnn = (
            f"broadened gradient: {statistics.mean(broadened_finals):.3f} ({len(broadened_finals)} of "
            f"{seeds} seeds; {len(broadened) - len(broadened_finals)} diverged); {exact}"
        )
    else:
        svdrnn = f"broadened gradient: no seed finished yet; {exact}"
    return [
        ("ch. 2: add task, validation MSE, best cell (mean over seeds; the mean predictor: 0.167)",
         "cells learn the average", f"{best} {means[best]:.3f}", "below 0.167", "rnn_paper_add"),
        ("ch. 2: add task, SVDRNN, validation MSE (mean over seeds)", "learns the average", svdrnn,
         "below 0.167", "rnn_paper_add_svdrnn, rnn_paper_add"),
    ]  # fmt: skip


IMU_DETECTION_SEEDS = {
    "Dodge Ball": (
        tuple(f"detect_imu_correlations8_seed{seed}" for seed in range(3)),
        "detect_imu_correlations8_seed0, 1, 2",
    ),
    "the arm": (
        tuple(f"bar_detect_imu_correlations_seed{seed}" for seed in range(3)),
        "bar_detect_imu_correlations_seed0, 1, 2",
    ),
}
"""Each body's kept IMU detector recipe, one result folder per seed of the whole detect stage."""


def detection() -> list[tuple[str, str, str, str, str]]:
    ours = detection_rows(_read("detect_default_point/evaluation.json"))[0]
    rows = [("ch. 3: " + ours[0], ours[1], ours[2], "0 FP, <= 2 % FN", "detect_default_point")]
    for body, (folders, source) in IMU_DETECTION_SEEDS.items():
        graded = [
            next(r for r in _read(f"{folder}/evaluation.json")["rows"]
                 if r["score"] == "normalised" and r["threshold rule"].startswith("ours"))
            for folder in folders
        ]  # fmt: skip
        figures = ", ".join(f"{r['FP']} FP / {r['FN']} FN" for r in graded)
        rows.append((
            f"ch. 3, {body}, with an IMU and motor torques (physics rate), threshold from safe data only, per seed "
            "of the whole stage: FP / FN (episodes), step AUROC",
            "-", f"{figures} of {graded[0]['hits']} hit episodes; step AUROC "
            + " / ".join(f"{r['AUROC']:.4f}" for r in graded),
            "0 FP, <= 1 % FN; AUROC >= 0.99", source,
        ))  # fmt: skip
    return rows


def anticipation() -> list[tuple[str, str, str, str, str]]:
    # the default's anticipator; its one-ball task graded again on the thesis' 10 x 50
    sources = {"stateful: per-frame": "anticipate_default", "one-ball": "anticipate_default_10x50"}
    targets = {"stateful: per-frame": ">= 97 %", "one-ball": "-80 % hits"}
    out = []
    for key, folder in sources.items():
        for result, thesis, ours in anticipation_rows(_read(f"{folder}/evaluation.json")):
            if key in result:
                out.append((f"ch. 4: {result}", thesis, ours, targets[key], folder))
    speed = _read("anticipation_speed.json")["results"]  # the inference benchmark, on a quiet machine
    out.append(("ch. 4: inference, stateful / sliding window (one CPU thread), steps/s", "66 Hz / 5 Hz",
                f"{speed['stateful']['steps_per_s']:,.0f} / {speed['window']['steps_per_s']:,.0f}",
                ">= 1,000 stateful", "anticipation_speed.json"))  # fmt: skip
    return out


def eight_balls() -> list[tuple[str, str, str, str, str]]:
    out = []
    for folder, task in (("rl_thesis", "thesis task"), ("rl_blind", "tracking task")):
        for agent, hits, _, ratio in eight_ball_rows(_read(f"{folder}/evaluation.json"))[1:]:
            learner = agent not in ("oracle", "weave (scripted, blind)")  # the others are reference rows
            out.append((f"ch. 5, {task}: {agent}, hits per simulation (x the best constant action)",
                        "1x (a constant action)" if learner else "-", f"{hits} ({ratio}x)",
                        "<= 0.5x" if learner else "-", folder))  # fmt: skip
    default = _read("default_run/rl_evaluation.json")
    best = default["agents"][best_constant(default["agents"])]["hits"]
    graded = default["config"]["evaluation"]
    for name in default["config"]["learners"]:
        hits = default["agents"][name]["hits"]
        thesis_reference = LEARNER_SPECS[name].algorithm == "reinforce"
        out.append((f"`make run`, tracking task: {name}, hits per simulation, graded {graded['seeds']} x "
                    f"{graded['simulations']} (x the best constant action)", "1x (a constant action)",
                    f"{hits:.3f} ({hits / best:.2f}x)", "- (the thesis' learner)" if thesis_reference else "<= 0.9x",
                    "default_run"))  # fmt: skip
    tracking, thesis = HELDQ_TRACKING_SEEDS[0][1], "rl_blind_thesis/evaluation.json"
    tracking_target, thesis_target = "<= 0.5x each, mean <= 0.35x", "<= 0.5x each"
    for task, baselines, learner, seeds, what, folder, target in (
        ("tracking", tracking, "heldq_cnn", HELDQ_TRACKING_SEEDS, "", "heldq_tracking_graded", tracking_target),
        ("tracking", tracking, "heldq_cnn_full_speeds", HELDQ_FULL_SPEEDS_SEEDS, ", choosing among the full speeds",
         "heldq_full_speeds_graded", tracking_target),
        ("tracking", tracking, "heldq_cnn_exploring_full_speeds", HELDQ_EXPLORING_FULL_SPEEDS_SEEDS,
         ", exploring starts, choosing among the full speeds", "heldq_exploring_full_speeds_graded", tracking_target),
        ("tracking", tracking, "heldq_cnn_trained_full_speeds", HELDQ_TRAINED_FULL_SPEEDS_SEEDS,
         ", trained choosing among the full speeds", "heldq_trained_full_speeds_graded", tracking_target),
        ("tracking", tracking, "heldq_cnn_trained_full_speeds_de2", HELDQ_TRAINED_FULL_SPEEDS_DE2_SEEDS,
         ", trained choosing among the full speeds, deciding every 50 ms", "heldq_trained_full_speeds_de2_graded",
         tracking_target),
        ("tracking", tracking, "heldq_cnn_curriculum", HELDQ_CURRICULUM_SEEDS,
         ", trained choosing among the full speeds after rounds on 2 and 4 balls", "heldq_tracking_curriculum_graded",
         tracking_target),
        ("thesis", thesis, "heldq_cnn_stop_h64", THESIS_STOP_GRADED, ", choosing among full right, stop, full left",
         "heldq_thesis_stop_graded", thesis_target),
    ):  # fmt: skip
        rows = graded_seeds(baselines, seeds, learner)
        ratios, weave = [row["x best constant"] for row in rows], [row["x weave"] for row in rows]
        out.append((f"ch. 5, {task} task: heldq_cnn (camera, pain only{what}), x the best constant action, "
                    f"each of {len(rows)} training seeds (mean; x the blind weave)", "1x (a constant action)",
                    f"{', '.join(f'{r:.2f}' for r in ratios)} ({statistics.mean(ratios):.2f}; "
                    f"{statistics.mean(weave):.2f}x)", target, folder))  # fmt: skip
    return out


def simulator() -> list[tuple[str, str, str, str, str]]:
    figures = _read("sim_speed.json")["figures"]
    return [("Dodge Ball, 64x64 camera, 1 ball: steps/s on one core", "5 Hz renderer (V-REP)",
             f"{figures['camera_1ball']:,.0f}", ">= 1,000", "sim_speed.json")]  # fmt: skip


def table() -> str:
    rows = [*simulator(), *sequence_rows(), *detection(), *anticipation(), *eight_balls()]
    columns = ("result", "thesis", "robopain", "target", "result file (`benchmarks/results/`)")
    return "\n".join(markdown_table(columns, ((*row[:4], f"`{row[4]}`") for row in rows)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--update", type=Path, help="replace the table between the markers in this file")
    args = parser.parse_args()
    text = table()
    if args.update:
        replace_between(args.update, START, END, text)
    print(text)


if __name__ == "__main__":
    main()
