"""Tables and figures of the ``anticipate`` stages (thesis figures 4.1-4.5 and section 4.4)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from robopain.anticipate.anticipator import CollisionAnticipator, StreamingAnticipator
from robopain.anticipate.speed import format_comparison
from robopain.anticipate.videos import VideoData, VideoGroundTruth
from robopain.atomic import write_text_atomic
from robopain.plotting import save_figure, subplots
from robopain.tables import csv_records, format_cell, markdown_table

AVOIDANCE_COLUMNS = (
    "policy", "episodes", "hits", "hits per simulation", "s.d. over seeds", "episodes hit %",
    "reduction vs stationary %", "x best blind policy", "episodes dodged %",
)  # fmt: skip


#: The anticipators' grades: per-frame accuracy (P > 0.5) and ROC-AUC, on still and moving robots.
GRADE_COLUMNS = (
    "model", "best epoch", "test accuracy (ground truth)", "test AUROC", "test accuracy (detector labels)",
    "moving robot accuracy (ground truth)", "moving AUROC",
)  # fmt: skip


def _grade_rows(summary: dict[str, Any]) -> list[tuple[str, ...]]:
    rows = []
    for mode, grade in summary["grades"].items():
        test, moving = grade["test"]["ground truth"], grade["moving"]["ground truth"]
        labels = grade["test"]["detector labels"]
        rows.append((mode, str(summary["models"][mode]["best_epoch"]), f"{100 * test['accuracy']:.2f} %",
                     f"{test['auroc']:.4f}", f"{100 * labels['accuracy']:.2f} %", f"{100 * moving['accuracy']:.2f} %",
                     f"{moving['auroc']:.4f}"))  # fmt: skip
    return rows


def write_report(
    result,
    data: VideoData,
    truth: VideoGroundTruth,
    models: dict[str, CollisionAnticipator],
    predictions: dict[str, list[np.ndarray]],
) -> list[Path]:
    """``evaluation.md``, ``avoidance.csv`` and the figures; returns the figure paths."""
    out, summary = result.out_dir, result.summary
    text = ["# Collision anticipation (thesis chapter 4)", ""]
    counts = summary["data"]
    videos = summary["config"]["videos"]
    balls = videos.get("num_balls", 1)
    robot = (
        "stationary robot"
        if videos["policy"] == "stationary"
        else f"robot driving at random, actions held up to {videos['max_action_hold']} steps"
    )
    text += [
        f"Videos ({robot}, {balls} ball{'s' * (balls > 1)}): "
        + ", ".join(
            f"{s} {counts[s]['videos']} ({counts[s]['frames']} frames)" for s in ("train", "validation", "test")
        )
        + f"; moving robot (test only): {sum(summary['moving data'][s]['videos'] for s in counts if s != 'path')}.",
        _launch_text(summary["config"]["videos"]["launch"]),
        "Labels: the perturbation detector (proprioception only); frame t is positive when its flag rises "
        "later in the episode"
        + (
            f" (within {summary['config']['train']['horizon']} frames)."
            if summary["config"]["train"]["horizon"]
            else "."
        ),
        "",
        "## The detector's labels against ground truth",
        "",
        *markdown_table(
            ("videos", "frames agreeing", "videos agreeing (flagged = hit)", "missed hit videos", "false alarm videos"),
            [
                (
                    f"{name} ({row['videos']})",
                    f"{100 * row['frame agreement']:.2f} %",
                    f"{100 * row['video agreement']:.2f} %",
                    row["missed hit videos"],
                    row["false alarm videos"],
                )
                for name, row in summary["label agreement"].items()
            ],
        ),  # fmt: skip
    ]
    text += [
        "",
        "## Per-frame accuracy (P > 0.5) and ROC-AUC",
        "",
        f"The thesis: {100 * summary['thesis']['per-frame test accuracy']:.3f} % per-frame test accuracy.",
        "",
        *markdown_table(GRADE_COLUMNS, _grade_rows(summary)),
    ]
    avoidance = summary["avoidance"]
    config = summary["config"]["avoidance"]
    text += [
        "",
        "## One-ball task" if balls == 1 else f"## Avoidance task ({balls} balls)",
        "",
        f"{config['seeds']} seeds x {config['simulations']} simulations, the same episodes for every policy; "
        f"the avoidance policy moves from frame {config['start_frame']} on when P(collision) > {config['threshold']}"
        + (", and keeps moving once it has started." if config["commit"] else ", and stops when it falls again."),
        "",
        *markdown_table(AVOIDANCE_COLUMNS, ([format_cell(row[c]) for c in AVOIDANCE_COLUMNS] for row in avoidance)),
        "",
        "## Inference benchmark",
        "",
        format_comparison(summary["benchmark"]),
        "",
    ]
    write_text_atomic(out / "evaluation.md", "\n".join(text))
    write_text_atomic(out / "avoidance.csv", csv_records(AVOIDANCE_COLUMNS, avoidance))
    figures = out / "figures"
    paths = [
        _training_curves(figures / "training_curves.png", summary["histories"]),
        _accuracy_by_frame(figures / "accuracy_by_frame.png", summary["grades"]),
        _avoidance_boxplot(figures / "avoidance_boxplot.png", summary["avoidance hits"]),
    ]
    if "stateful" in models:
        paths += _activation_maps(figures, models["stateful"], data, truth, summary["config"]["activation_frame"])
    return paths


def _training_curves(path: Path, histories: dict[str, list[dict[str, float]]]) -> Path:
    """Figure 4.1: per-frame training loss and validation accuracy per epoch."""
    figure, (loss_axis, accuracy_axis) = subplots(1, 2, figsize=(10, 3.8))
    for mode, history in histories.items():
        epochs = [h["epoch"] for h in history]
        line = loss_axis.plot(epochs, [h["train_loss"] for h in history], label=f"{mode} train")[0]
        loss_axis.plot(
            epochs, [h["validation_loss"] for h in history], "--", color=line.get_color(), label=f"{mode} val"
        )
        accuracy_axis.plot(
            epochs, [100 * h["validation_accuracy"] for h in history], color=line.get_color(), label=mode
        )
    loss_axis.set(xlabel="epoch", ylabel="per-frame cross entropy", title="training (solid) and validation loss")
    accuracy_axis.set(xlabel="epoch", ylabel="accuracy %", title="per-frame validation accuracy (detector labels)")
    loss_axis.legend(fontsize=8)
    accuracy_axis.legend(fontsize=8)
    figure.tight_layout()
    return save_figure(figure, path)


def _accuracy_by_frame(path: Path, grades: dict[str, Any]) -> Path:
    """How early it knows: accuracy against ground truth at each frame index."""
    figure, axis = subplots(figsize=(7, 3.8))
    for mode, grade in grades.items():
        for setting, style in (("test", "-"), ("moving", ":")):
            curve = grade[setting]["by frame"]
            videos = np.array(curve["videos"])
            keep = videos >= max(5, 0.1 * videos[0])  # frames most videos still reach
            axis.plot(np.array(curve["frame"])[keep], 100 * np.array(curve["accuracy"])[keep], style,
                      label=f"{mode}, {'stationary test' if setting == 'test' else 'moving robot'}")  # fmt: skip
    axis.set(xlabel="frame (25 ms)", ylabel="accuracy % (ground truth)", title="per-frame accuracy by frame index")
    axis.set_ylim(0, 101)
    axis.legend(fontsize=8)
    axis.grid(alpha=0.3)
    return save_figure(figure, path)


def _avoidance_boxplot(path: Path, hits: dict[str, list[list[int]]]) -> Path:
    """Hits per simulation of each seed, one box per policy."""
    figure, axis = subplots(figsize=(6, 3.8))
    names = list(hits)
    axis.boxplot([np.array(hits[n]).mean(axis=1) for n in names])
    axis.set_xticks(range(1, len(names) + 1), names)
    axis.set(ylabel="hits per simulation (per seed)", title="one-ball task")
    axis.grid(alpha=0.3, axis="y")
    return save_figure(figure, path)


def _activation_maps(
    figures: Path, model: CollisionAnticipator, data: VideoData, truth: VideoGroundTruth, frame: int
) -> list[Path]:
    """Figures 4.2-4.5: hidden and cell maps of the first and last layer at ``frame`` of a test hit video."""
    videos = data.videos("test")
    hit = [v for v in videos if truth.of(v, data)[0].any() and len(v) > frame]
    video = (hit or [v for v in videos if len(v) > frame] or [max(videos, key=len)])[0]
    frame = min(frame, len(video) - 1)
    stream = StreamingAnticipator(model)
    stream.reset()
    for image in video.frames[: frame + 1]:
        probability = stream.step(image)
    maps = stream.state_maps()
    paths = []
    for layer in (0, len(maps) - 1):
        for kind, tensor in zip(("hidden", "cell"), maps[layer], strict=True):
            channels = tensor.shape[0]
            columns = min(channels, 8) + 1
            rows = -(-channels // (columns - 1))
            figure, axes = subplots(rows, columns, figsize=(1.5 * columns, 1.6 * rows), squeeze=False)
            for axis in axes.flat:
                axis.axis("off")
            axes[0, 0].imshow(video.frames[frame])
            axes[0, 0].set_title("frame", fontsize=8)
            for c in range(channels):
                axis = axes[c // (columns - 1), 1 + c % (columns - 1)]
                axis.imshow(tensor[c].numpy(), cmap="gray")
                axis.set_title(f"{kind[0].upper()}{c}", fontsize=8)
            figure.suptitle(
                f"layer {layer} {kind} state, frame {frame} of test video {video.index} "
                f"(P(collision) = {probability:.2f})",
                fontsize=9,
            )
            paths.append(save_figure(figure, figures / f"activations_layer{layer}_{kind}.png"))
    return paths


def _launch_text(launch: dict[str, Any]) -> str:
    """One line on the ball launch (a ``BallLaunch`` as a dict) of the videos and the one-ball task."""
    origin = "the launch point" if launch["aim_from"] == "launch_point" else "each ball's own start"
    return (
        f"Ball launch: fired from {launch['distance']:g} m at {launch['speed']:g} m/s, aimed from {origin}; "
        f"start offset std {_metres(launch['position_std'])} m, velocity offset half-width "
        f"{_metres(launch['velocity_spread'])} m/s (x, y, z)."
    )


def _metres(values: list[float]) -> str:
    return "(" + ", ".join(f"{v:g}" for v in values) + ")"
