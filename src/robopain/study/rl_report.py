"""The ``rl`` stage's report: the hits table, the box plot and the training curves."""

from __future__ import annotations

from pathlib import Path

from robopain.atomic import write_text_atomic
from robopain.plotting import save_figure, subplots
from robopain.rl.logs import env_steps, read_progress
from robopain.tables import csv_text, markdown_table

COLUMNS = ("agent", "hits/sim", "s.d. over seeds", "hit-free sims", "damage (N s)", "x best constant", "steps")
CONSTANT_ACTIONS = ("0", "1", "stationary", "3", "4")
AGENT_LABELS = {
    "stationary": "constant 2 (stop)",
    "0": "constant 0 (full right)",
    "1": "constant 1 (half right)",
    "3": "constant 3 (half left)",
    "4": "constant 4 (full left)",
    "weave": "weave (scripted, blind)",
}


def best_constant(agents: dict[str, dict]) -> str | None:
    """The constant action with the fewest mean hits among the graded agents."""
    constants = [name for name in CONSTANT_ACTIONS if name in agents]
    return min(constants, key=lambda name: agents[name]["hits"]) if constants else None


def table_rows(summary: dict) -> list[list[str]]:
    agents = summary["agents"]
    best = best_constant(agents)
    rows = []
    for name, figures in agents.items():
        ratio = figures["hits"] / agents[best]["hits"] if best and agents[best]["hits"] > 0 else float("nan")
        rows.append(
            [
                AGENT_LABELS.get(name, name),
                f"{figures['hits']:.3f}",
                f"{figures['hits_seed_sd']:.3f}",
                f"{100 * figures['hit_free']:.1f} %",
                f"{figures['damage']:.3f}",
                f"{ratio:.2f}",
                f"{figures['steps']:.0f}",
            ]
        )
    return rows


def write_report(result) -> None:
    out_dir: Path = result.out_dir
    summary = result.summary
    config = summary["config"]
    rows = table_rows(summary)
    validation = summary.get("episodes") == "validation"
    evaluation = config["validation" if validation else "evaluation"]
    lines = [
        "# Intrinsic-reward RL: hits per simulation",
        "",
        f"Task `{config['task']['task']}` ({config['task']['num_balls']} balls), {evaluation['seeds']} seeds x "
        f"{evaluation['simulations']} simulations ({'validation' if validation else 'graded'} episodes from reset "
        f"seed {evaluation['seed']}), the same episodes for every agent;"
        f" detector `{summary['detector']}`.",
        "`x best constant`: mean hits over those of the best constant action. Learned policies act "
        + ("greedily." if config["deterministic"] else "by sampling."),
        "",
        *markdown_table(COLUMNS, rows),
        "",
    ]
    write_text_atomic(out_dir / "evaluation.md", "\n".join(lines))
    write_text_atomic(out_dir / "evaluation.csv", csv_text(COLUMNS, rows))
    figures = out_dir / "figures"
    figures.mkdir(exist_ok=True)
    _boxplot(result.evaluations, figures / "hits_boxplot.png")
    learners = {name: out_dir / "learners" / name for name in config["learners"]}
    plot_training_curves(learners, figures / "training_curves.png")


def _boxplot(evaluations, path: Path) -> None:
    figure, axis = subplots(figsize=(1.1 * len(evaluations) + 2, 4))
    names = list(evaluations)
    axis.boxplot([evaluations[n].seed_means() for n in names])
    axis.set_xticks(range(1, len(names) + 1), [AGENT_LABELS.get(n, n) for n in names], rotation=30, ha="right")
    axis.set_ylabel("mean hits per simulation (one point per seed)")
    axis.set_title("Hit count by policy (thesis figs 5.1, 5.3)")
    save_figure(figure, path)


def plot_training_curves(runs: dict[str, Path], path: Path) -> None:
    """Episode pain return against env steps of each learner's run directory (label -> dir)."""
    figure, axis = subplots(figsize=(7, 4))
    for label, run_dir in runs.items():
        columns = read_progress(run_dir)
        steps = env_steps(run_dir, columns)
        returns = columns.get("rollout/ep_intrinsic_return", columns.get("rollout/ep_rew_mean"))
        if steps is None or returns is None:
            continue
        axis.plot(steps, returns, marker=".", label=label)
    axis.set_xlabel("env steps")
    axis.set_ylabel("episode return (pain reward; -hits for ppo_ground_truth)")
    axis.set_title("Training rewards (thesis fig. 5.2)")
    if axis.get_legend_handles_labels()[0]:
        axis.legend(fontsize=8)
    save_figure(figure, path)
