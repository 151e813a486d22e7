"""Tables and figures of the ``detect`` stages (thesis figures 3.2-3.8)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from robopain.atomic import write_text_atomic
from robopain.bodies import DodgeBallBody
from robopain.detect.evaluation import EvalTrajectory
from robopain.plotting import save_figure, subplots
from robopain.tables import csv_records, markdown_table

TABLE_COLUMNS = (
    "belief", "score", "threshold rule", "threshold", "FP", "FN", "FN %",
    "precision", "recall", "AUROC", "trajectory AUROC", "median delay", "event recall",
    "event recall light/middle/heavy",
)  # fmt: skip


#: How the report names each ``DetectConfig.belief``.
BELIEF_WORDS = {
    "point": "point predictions (each model's dropout-off prediction, an ensemble's mean) with no variance "
    "of their own",
    "sampled": "sampled (Monte-Carlo dropout of a single model, eqs 3.1-3.2; the spread of an ensemble)",
}


def _cell(value: Any) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.3e}"
    return str(value)


def table_rows(rows: list[dict[str, Any]]) -> list[tuple[str, ...]]:
    return [tuple(_cell(row[c]) for c in TABLE_COLUMNS) for row in rows]


def detection_table(rows: list[dict[str, Any]]) -> str:
    """The detection table (:data:`TABLE_COLUMNS`) as Markdown."""
    return "\n".join(markdown_table(TABLE_COLUMNS, table_rows(rows)))


def write_report(result, trajectories: list[EvalTrajectory], examples: dict, beliefs: dict) -> list[Path]:
    """``evaluation.md``, ``evaluation.csv`` and the figures; returns the figure paths."""
    out = result.out_dir
    policies = sorted({t.policy for t in trajectories})
    hits = {p: sum(t.hit for t in trajectories if t.policy == p) for p in policies}
    counts = ", ".join(f"{p}: {sum(t.policy == p for t in trajectories)} episodes, {hits[p]} hit" for p in policies)
    body = result.body
    thesis = (
        ["The thesis (model 17, its threshold chosen with ground truth): 0 FP and 10 FN over 150 simulations."]
        if isinstance(body, DodgeBallBody)
        else []
    )
    text = [
        f"# Perturbation detection (thesis chapter 3): the {body.name.replace('_', ' ')} body",
        "",
        f"Safe data: {result.data['train']['transitions']} / {result.data['validation']['transitions']} / "
        f"{result.data['test']['transitions']} transitions (train / validation / test).",
        f"Evaluation: {body.evaluation_episodes}, {counts}.",
        f"Detector handed on (chosen without ground truth): `{' '.join(result.selected)}`.",
        f"Beliefs of the normalised score: {BELIEF_WORDS[result.belief_kind]}; the thesis score's: "
        f"{BELIEF_WORDS['sampled']}.",
        *thesis,
        "",
        "FP and FN count trajectories; precision, recall and AUROC count steps (a step is positive",
        f"when the {body.striker} touched the robot during it); delay is in control steps "
        f"({body.control_period * 1000:g} ms) from the first contact; event recall: runs of contact steps flagged",
        "during or up to 2 steps after them, overall and for the lightest, middle and heaviest third by impulse.",
        "",
        detection_table(result.rows),
        "",
        "## Per policy (FP / FN of hit trajectories)",
        "",
    ]
    per_policy = [
        [row["belief"], row["score"], row["threshold rule"],
         *(f"{row['per_policy'][p]['FP']} / {row['per_policy'][p]['FN']} of {row['per_policy'][p]['hits']}"
           for p in policies)]
        for row in result.rows
    ]  # fmt: skip
    text += markdown_table(("belief", "score", "threshold rule", *policies), per_policy)
    models = [(m["name"], m["seed"], m["best_epoch"], f"{m['best_validation_loss']:.4f}", f"{m['seconds']:.0f}")
              for m in result.models]  # fmt: skip
    text += [
        "",
        "## Models",
        "",
        *markdown_table(("model", "seed", "best epoch", "best validation loss", "seconds"), models),
    ]
    write_text_atomic(out / "evaluation.md", "\n".join(text) + "\n")
    columns = [k for k in result.rows[0] if k != "per_policy"]
    write_text_atomic(out / "evaluation.csv", csv_records(columns, result.rows))

    scores, threshold = examples[result.selected]
    name = " ".join(result.selected)
    thesis_row = next(
        (
            r
            for r in result.rows
            if (r["belief"], r["score"]) == result.selected and r["threshold rule"].startswith("thesis")
        ),
        None,
    )
    figures = [
        _histogram(
            out / "figures" / "max_score_histogram.png", trajectories, scores, threshold, thesis_row, name, body.striker
        ),
        _time_series(
            out / "figures" / "score_examples.png", trajectories, scores, threshold, name, body.control_period
        ),
        _loss_curves(out / "figures" / "loss_curves.png", beliefs),
    ]
    return figures


def _histogram(path, trajectories, scores, threshold, thesis_row, name, striker: str) -> Path:
    maxima = np.array([s.max() for s in scores])
    hit = np.array([t.hit for t in trajectories])
    figure, axis = subplots(figsize=(7, 3.8))
    bins = np.geomspace(max(maxima.min(), 1e-6), maxima.max() * 1.01, 40)
    axis.hist(maxima[~hit], bins=bins, color="tab:blue", alpha=0.7, label=f"no contact ({(~hit).sum()})")
    axis.hist(maxima[hit], bins=bins, color="tab:red", alpha=0.7, label=f"{striker} hit the robot ({hit.sum()})")
    axis.axvline(threshold, color="k", linestyle="--", label=f"ours, safe data only ({threshold:.3g})")
    if thesis_row is not None:
        theirs = thesis_row["threshold"]
        axis.axvline(theirs, color="tab:gray", linestyle=":", label=f"thesis rule ({theirs:.3g})")
    axis.set_xscale("log")
    axis.set_xlabel("largest score of the trajectory (log scale)")
    axis.set_ylabel("trajectories")
    axis.set_title(f"{name}: largest score per evaluation trajectory")
    axis.legend(fontsize=8)
    return save_figure(figure, path)


def _time_series(path, trajectories, scores, threshold, name, control_period: float) -> Path:
    """Example hits, misses and the worst errors: score against scaled ground truth over time."""
    maxima = np.array([s.max() for s in scores])
    hit = np.array([t.hit for t in trajectories])
    picks: list[tuple[str, int]] = []
    hit_idx, miss_idx = np.flatnonzero(hit), np.flatnonzero(~hit)
    if hit_idx.size:
        picks += [("hit", int(hit_idx[0])), ("weakest hit", int(hit_idx[np.argmin(maxima[hit_idx])]))]
    if miss_idx.size:
        picks += [("miss", int(miss_idx[0])), ("highest-scoring miss", int(miss_idx[np.argmax(maxima[miss_idx])]))]
    figure, axes = subplots(len(picks), 1, figsize=(7, 2.0 * len(picks)), squeeze=False)
    for axis, (label, index) in zip(axes[:, 0], picks, strict=True):
        trajectory, score = trajectories[index], scores[index]
        t = np.arange(len(score)) * control_period
        axis.plot(t, score, color="tab:blue", label="score")
        impulse = trajectory.contact_impulse
        if impulse.max() > 0:  # ground truth scaled to the score's range, as in the thesis' figures
            axis.plot(t, impulse / impulse.max() * score.max(), color="tab:red", label="contact impulse (scaled)")
        axis.axhline(threshold, color="k", linestyle="--", linewidth=0.8, label="threshold (ours)")
        axis.set_yscale("log")
        axis.set_title(f"{label}: {trajectory.policy} seed {trajectory.seed}", fontsize=9)
        axis.set_ylabel("score")
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    figure.suptitle(name, fontsize=10)
    figure.tight_layout()
    return save_figure(figure, path)


def _loss_curves(path, beliefs) -> Path:
    figure, axis = subplots(figsize=(7, 4))
    for name, members in beliefs.items():
        if len(members) > 1:
            continue
        history = members[0].history
        line = axis.plot(history["train_loss"], linewidth=0.8, label=f"{name} train")[0]
        axis.plot(history["validation_loss"], linewidth=0.8, linestyle="--", color=line.get_color())
    axis.set_xlabel("epoch")
    axis.set_ylabel("MSE (standardised change)")
    axis.set_title("dynamics models: training (solid) and validation (dashed) loss")
    if len(beliefs) <= 6:
        axis.legend(fontsize=7)
    return save_figure(figure, path)
