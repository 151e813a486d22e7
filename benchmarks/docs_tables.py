"""Render the docs' results tables from the result files in ``benchmarks/results/``.

    python benchmarks/docs_tables.py [--check]

A docs page holds a generated table between ``<!-- table:NAME:start -->`` and
``<!-- table:NAME:end -->``; :data:`TABLES` maps each NAME to the function that renders it
from its result files. Without ``--check`` every such block in ``docs/*.md`` is rewritten;
with it, the command exits 1 when a block differs from what its result files give.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path

import torch

from robopain.cells.benchmark.tasks import MNIST_VALIDATION_SIZE
from robopain.study.rl_report import AGENT_LABELS, COLUMNS, best_constant, table_rows
from robopain.tables import markdown_table

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
BLOCK = re.compile(r"(<!-- table:(?P<name>[\w-]+):start -->\n)(?P<body>.*?)(<!-- table:(?P=name):end -->)", re.DOTALL)


def _read(name: str) -> dict:
    return json.loads((RESULTS / name).read_text())


def anticipation_speed() -> str:
    """Inference of the stateful and window anticipators, one and two threads."""
    one, two = _read("anticipation_speed.json"), _read("anticipation_speed_2threads.json")
    carried = {"stateful": "(h, c of 3 layers)", "window": "({} frames)"}
    rows = []
    for mode, figures in one["results"].items():
        label = "window ({} frames)".format(figures["window"]) if mode == "window" else mode
        kib = {key: f"{figures[key] / 1024:,.0f} KiB" for key in ("weights_bytes", "carried_bytes",
                                                                   "peak_live_bytes", "peak_bytes")}  # fmt: skip
        what = carried[mode].format(figures["window"])
        rows.append((label, f"{figures['steps_per_s']:,.0f}", f"{two['results'][mode]['steps_per_s']:,.0f}",
                     kib["weights_bytes"], f"{kib['carried_bytes']} {what}", kib["peak_live_bytes"],
                     kib["peak_bytes"]))  # fmt: skip
    columns = ("mode", "steps/s, 1 thread", "2 threads", "weights", "carried between frames", "peak live tensors",
               "peak memory")  # fmt: skip
    lines = markdown_table(columns, rows)
    lines += [
        "",
        f"Stateful / window speed: {one['speed_ratio']:.1f}x; the stateful peak memory is "
        f"{100 * one['memory_ratio']:.1f} % of the window's (one thread).",
    ]
    return "\n".join(lines)


def cell_speed() -> str:
    """Forward + backward time of every cell over ``torch.nn.LSTM``'s, from ``benchmarks/cell_speed.py`` runs."""
    main = _read("cell_speed.json")
    reference = main["seconds"]["torch.nn.LSTM"]
    rows = [
        (cell, f"{seconds / reference:.2f}") for cell, seconds in main["seconds"].items() if cell != "torch.nn.LSTM"
    ]
    for name in ("cell_speed_svdrnn.json", "cell_speed_svdrnn_t50.json"):
        run = _read(name)
        args, seconds = run["args"], run["seconds"]
        ratio = seconds["svdrnn"] / seconds["torch.nn.LSTM"]
        zoo = seconds["lstm"] / seconds["torch.nn.LSTM"]
        command = f"--cells {' '.join(args['cells'])} --batch {args['batch']} --steps {args['steps']}"
        rows.append((f"svdrnn (batch {args['batch']}, T = {args['steps']}, `{command}`; zoo LSTM {zoo:.2f} there)",
                     f"{ratio:.0f}"))  # fmt: skip
    return "\n".join(markdown_table(("cell", f"x `torch.nn.LSTM` ({reference:.2f} s)"), rows))


def _threshold(value: float) -> str:
    return f"{value:,.0f}" if value >= 100 else f"{value:.2f}"


def _fn(row: dict) -> str:
    share = row["FN %"]
    return f"{row['FN']} ({share:.0f} %)" if share >= 10 else f"{row['FN']} ({share:.1f} %)"


def cell_memory() -> str:
    """Peak memory and time of one forward + backward pass per cell and checkpoint chunk
    (``benchmarks/cell_memory.py``)."""
    results = _read("cell_memory.json")
    reference = next(run["seconds"] for run in results["runs"] if run["cell"] == "torch.nn.LSTM")
    rows = [(run["cell"], run["checkpoint_steps"] or "none", f"{run['peak_mb']:,.0f}", f"{run['seconds']:.1f}",
             f"{run['seconds'] / reference:.1f}") for run in results["runs"]]  # fmt: skip
    columns = (f"cell ({results['steps']} steps x batch {results['batch']}, two layers of {results['hidden']})",
               "checkpoint chunk (steps)", "peak memory (MB)", "seconds, one thread", "x torch.nn.LSTM")  # fmt: skip
    return "\n".join(markdown_table(columns, rows))


def svdrnn_gradient() -> str:
    """SVDRNN's gradient at initialisation by SVD path, precision and backward pass
    (``benchmarks/svdrnn_gradient.py``)."""
    results = _read("svdrnn_gradient.json")
    rows = [(name, f"{figures['norm']:.3g}", f"{figures['relative_difference']:.3g}")
            for name, figures in results["gradients"].items()]  # fmt: skip
    return "\n".join(
        markdown_table(("gradient (SVD path, precision, backward)", "norm", "vs float64 LAPACK autograd"), rows)
    )


SVDRNN_BROADENINGS = ("0", "1e-06", "0.0001", "0.01", "0.1")
"""The ``svdrnn_tie_broadening`` values of the smoke runs in ``benchmarks/results/svdrnn_broadening/``."""


def svdrnn_broadening() -> str:
    """SVDRNN on the smoke profile at each tie broadening: the final validation figure of each
    seed per task (MSE; xor: accuracy), or the epoch it diverged at."""
    lines = []
    for broadening in SVDRNN_BROADENINGS:
        records = _read(f"svdrnn_broadening/{broadening}.json")
        cells = {}
        for task in ("add", "multiply", "xor"):
            runs = sorted((r for r in records if r["task"] == task), key=lambda r: r["seed"])
            metric = "validation_accuracy" if task == "xor" else "validation_loss"
            cells[task] = ", ".join(
                f"diverged (epoch {r['diverged_at_epoch'] + 1}: {r['diverged_because']})"
                if r["diverged_at_epoch"] is not None else f"{r['history'][metric][-1]:.4f}"
                for r in runs
            )  # fmt: skip
        label = "0 (autograd through the SVD)" if broadening == "0" else broadening
        lines.append((label, cells["add"], cells["multiply"], cells["xor"]))
    columns = ("tie broadening", "add: validation MSE per seed", "multiply: validation MSE per seed",
               "xor: validation accuracy per seed")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


def svdrnn_paper_seeds(folder: str, metric: str, label: str, best: Callable[[list[float]], float]) -> Callable[[], str]:
    """The table of SVDRNN's paper-profile run of one task, seed by seed
    (``benchmarks/results/<folder>/``): the final and best epoch's validation ``metric``
    (``best``: ``max`` for an accuracy, ``min`` for a loss), whether it diverged, and its
    time; a seed without a record is named as in training where its per-epoch checkpoint
    (``seed<k>.checkpoint.pt``) is kept there, with the epochs it has done, else as not run."""

    def table() -> str:
        config = _read(f"{folder}/config.json")
        rows = []
        for seed in range(config["seeds"]):
            path = RESULTS / folder / f"seed{seed}.json"
            if not path.exists():
                checkpoint = path.with_suffix(".checkpoint.pt")
                if checkpoint.exists():
                    done = _checkpoint_progress(checkpoint, "epoch")
                    rows.append((seed, f"in training: {done} of {config['epochs']} epochs done", "", "", ""))
                else:
                    rows.append((seed, "not run", "", "", ""))
                continue
            record = json.loads(path.read_text())
            values = record["history"][metric]
            diverged = record["diverged_at_epoch"]
            outcome = "no" if diverged is None else f"epoch {diverged + 1} ({record['diverged_because']})"
            hours = f"{record['seconds'] / 3600:.1f}"
            rows.append((seed, f"{values[-1]:.4g}", f"{best(values):.4g}", outcome, hours))
        columns = ("seed", f"{label} after {config['epochs']} epochs", "best epoch's", "diverged", "hours, one thread")
        return "\n".join(markdown_table(columns, rows))

    return table


MNIST_ANCHORS = (
    ("LSTM (Li et al. 2018, IndRNN's comparison)", "98.9", "95.1"),
    ("IndRNN, 6 layers (Li et al. 2018)", "99.0", "96.0"),
    ("S4 (Gu et al. 2022)", "99.63", "98.70"),
)
"""Published test accuracies (%) on sequential / permuted MNIST under a full protocol
(many epochs, tuned models): references for the reduced table, not figures of ours."""
MNIST_TASKS = ("seq_mnist", "perm_seq_mnist")
SVDRNN_MNIST_OWN = ("cells", "checkpoint_every_batches", "checkpoint_steps")
"""The settings in which SVDRNN's reduced MNIST run may differ from the other cells' (none in its hash)."""
MNIST_TRAIN_IMAGES = 60_000
"""The official MNIST training set's size; its last ``MNIST_VALIDATION_SIZE`` are the validation split."""


def _checkpoint_progress(checkpoint: Path, unit: str) -> int:
    """How many ``unit``s (``"epoch"``: epochs, ``"batch"``: batches of the epoch) a sequence
    benchmark run's in-training checkpoint has done."""
    return torch.load(checkpoint, weights_only=True, map_location="cpu")[unit]


def rnn_mnist_reduced() -> str:
    """The reduced MNIST protocol (one seed, one epoch per cell): each cell's validation accuracy
    per task, from ``benchmarks/results/rnn_mnist_reduced/`` and SVDRNN's own run of it in
    ``benchmarks/results/rnn_mnist_reduced_svdrnn/`` (``<task>/seed0.json`` once finished,
    ``<task>/seed0.checkpoint.pt`` while in training); a cell without a record is named as
    not run, SVDRNN with the batches its checkpoint has done or the hours its measured batch
    time implies (``cell_memory.json``); the published full-protocol figures below."""
    config = _read("rnn_mnist_reduced/config.json")
    records = {(r["task"], r["cell"]): r for r in _read("rnn_mnist_reduced/results.json")}
    if config["seeds"] != 1 or config["epochs"] != 1:
        raise ValueError(f"rnn_mnist_reduced is the one-seed, one-epoch protocol, its config says {config}")

    def accuracy(task: str, cell: str) -> str:
        record = records.get((task, cell))
        if record is None:
            return "not run"
        if record["diverged_at_epoch"] is not None:
            return f"diverged ({record['diverged_because']})"
        return f"{100 * record['history']['validation_accuracy'][-1]:.1f}"

    rows = [(f"{cell}, one epoch, seed 0", accuracy(MNIST_TASKS[0], cell), accuracy(MNIST_TASKS[1], cell))
            for cell in config["cells"]]  # fmt: skip
    memory = _read("cell_memory.json")
    svdrnn = next(run for run in memory["runs"] if run["cell"] == "svdrnn")
    train_images = MNIST_TRAIN_IMAGES - MNIST_VALIDATION_SIZE
    if config["mnist_size"] is not None:
        train_images = min(train_images, config["mnist_size"])
    batches = -(-train_images // config["batch_size"])
    hours = svdrnn["seconds"] * batches / 3600
    if "svdrnn" not in config["cells"]:
        svdrnn_folder = RESULTS / "rnn_mnist_reduced_svdrnn"
        svdrnn_config = _read("rnn_mnist_reduced_svdrnn/config.json")
        if {k: v for k, v in svdrnn_config.items() if k not in SVDRNN_MNIST_OWN} != {
            k: v for k, v in config.items() if k not in SVDRNN_MNIST_OWN
        }:
            raise ValueError("rnn_mnist_reduced_svdrnn/config.json differs from rnn_mnist_reduced's beyond "
                             f"{SVDRNN_MNIST_OWN}: not the same protocol")  # fmt: skip

        def svdrnn_accuracy(task: str) -> str:
            path = svdrnn_folder / task / "seed0.json"
            if path.exists():
                records[(task, "svdrnn")] = json.loads(path.read_text())
                return accuracy(task, "svdrnn")
            checkpoint = path.with_suffix(".checkpoint.pt")
            if checkpoint.exists():
                done = _checkpoint_progress(checkpoint, "batch")
                return f"in training: {done} of {batches} batches done"
            return "not run"

        rows.append((f"svdrnn, one epoch, seed 0 ({svdrnn['seconds']:.0f} s per batch measured: about {hours:.0f} h "
                     "per task)", *(svdrnn_accuracy(task) for task in MNIST_TASKS)))  # fmt: skip
    rows += [(f"{name}: full protocol, test set (published)", seq, perm) for name, seq, perm in MNIST_ANCHORS]
    columns = ("cell", "sequential MNIST: validation accuracy (%)", "permuted: validation accuracy (%)")
    return "\n".join(markdown_table(columns, rows))


def detection_beliefs() -> str:
    """The default detector's model under each belief and state, both threshold rules."""
    runs = (  # (state, belief of the normalised score, result folder)
        ("15-D", "point", "detect_default_point"),
        ("15-D", "MC dropout", "detect_default"),
        ("13-D", "MC dropout", "detect_default_13d_sampled"),
    )
    lines = []
    rule = {"thesis (ground truth)": "thesis (ground truth)", "ours (safe data)": "ours (safe data only)"}
    for index, (state, belief, folder) in enumerate(runs):
        rows = _read(f"{folder}/evaluation.json")["rows"]
        scores = ("thesis", "normalised") if index == 0 else ("normalised",)  # the thesis score: MC dropout always
        for score in scores:
            for row in sorted(
                (r for r in rows if r["score"] == score), key=lambda r: r["threshold rule"], reverse=True
            ):
                shown = "MC dropout" if score == "thesis" else belief
                lines.append((state, shown, score, rule[row["threshold rule"]], _threshold(row["threshold"]),
                              row["FP"], _fn(row), f"{row['AUROC']:.3f}", f"{row['trajectory AUROC']:.3f}",
                              f"{row['median delay']:.0f}"))  # fmt: skip
    columns = ("state", "belief", "score", "threshold rule", "threshold", "FP", "FN", "step AUROC",
               "trajectory AUROC", "median delay")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


def eight_ball_agents(folder: str) -> Callable[[], str]:
    """The graded agents of an RL result, as ``robopain rl evaluate`` tabulates them."""

    def render() -> str:
        summary = _read(f"{folder}/evaluation.json")
        return "\n".join(markdown_table(COLUMNS, table_rows(summary)))

    return render


def _blind_references(evaluation: dict, seeds: int | None = None) -> tuple[str, float, float]:
    """An RL evaluation's best constant action, its hits per simulation and the weave's (over
    its first ``seeds`` evaluation seeds only, when given)."""
    agents = evaluation["agents"]
    if seeds is not None:
        hits = evaluation["hits"]
        agents = {name: {"hits": _mean([v for row in hits[name][:seeds] for v in row])} for name in agents}
    name = best_constant(agents)
    return name, agents[name]["hits"], agents["weave"]["hits"]


def _mean(values: list[float]) -> float:
    return sum(values) / len(values)


def heldq_validation(rows: tuple[tuple[str, str, tuple[str, ...], str], ...]) -> Callable[[], str]:
    """Held-action Q on validation episodes, from ``benchmarks/heldq_margins.py`` files:
    ``(task, env steps label, margins files, baselines evaluation file)`` rows, one line per
    switch margin, beside the best constant action and the weave on the same episodes (the
    validation seeds the row was graded on)."""

    def render() -> str:
        lines = []
        for task, steps, margins, baselines in rows:
            for row in (row for path in margins for row in _read(path)["rows"]):
                name, best, weave = _blind_references(_read(baselines), len(row["per seed"]))
                hits = row["hits per simulation"]
                seeds = ", ".join(f"{v:.2f}" for v in row["per seed"])
                lines.append((task, steps, f"{row['switch_margin']:g}",
                              "blindfolded" if row.get("blindfolded") else "seeing", f"{hits:.3f}", seeds,
                              f"{best:.3f} ({name})", f"{hits / best:.2f}x", f"{weave:.3f}"))  # fmt: skip
        columns = ("task", "env steps", "switch margin", "camera", "hits/sim", "per validation seed",
                   "best constant", "x best constant", "weave")  # fmt: skip
        return "\n".join(markdown_table(columns, lines))

    return render


HELDQ_TRACKING_SEEDS = tuple(
    (seed, f"heldq_tracking_graded/{'' if seed == 0 else f'seed{seed}/'}evaluation.json") for seed in range(5)
)
"""``(training seed, evaluation file)`` of the kept tracking held-action Q policies, graded
on the 10 x 50 graded episodes; seed 0's file holds the baselines too."""

HELDQ_TRACKING_MARGINS: dict[int, tuple[str, ...]] = {
    0: ("heldq_validation/tracking_600k_margins.json", "heldq_validation/tracking_600k_margins_wide.json"),
    **{seed: (f"heldq_validation/tracking_seed{seed}_margins.json",) for seed in range(1, 5)},
}
"""Per training seed, the ``benchmarks/heldq_margins.py`` files its switch margin was chosen from."""

EXPLORING_SEEDS = range(5)
"""Training seeds of the 600,000-step tracking recipe trained with exploring starts."""

HELDQ_EXPLORING_FULL_SPEEDS_SEEDS = tuple(
    (seed, f"heldq_exploring_full_speeds_graded/seed{seed}/evaluation.json") for seed in EXPLORING_SEEDS
)
"""``(training seed, evaluation file)`` of the kept exploring-starts policies choosing among the
full speeds, on the graded episodes; their margins were chosen from ``seedK_full_speeds.json``."""

HELDQ_GROUND_TRUTH_SEEDS = tuple(
    (seed, f"heldq_ground_truth_tracking/{'' if seed == 0 else f'seed{seed}/'}evaluation.json") for seed in range(3)
)
"""``(training seed, evaluation file)`` of the kept tracking held-action Q policies trained on
ground-truth hits, graded on the 10 x 50 graded episodes."""

HELDQ_GROUND_TRUTH_MARGINS: dict[int, tuple[str, ...]] = {
    0: ("heldq_ground_truth_tracking/validation_margins.json",),
    **{seed: (f"heldq_ground_truth_tracking/seed{seed}_validation_margins.json",) for seed in (1, 2)},
}
"""Per training seed, the validation files the ground-truth learner's switch margin was chosen from."""

HELDQ_FULL_SPEEDS_MARGINS: dict[int, tuple[str, ...]] = {
    seed: (f"heldq_policy_actions/seed{seed}.json", f"heldq_policy_actions/seed{seed}_wide.json") for seed in range(5)
}
"""Per training seed, the validation files of its kept policy choosing among full speeds only
(``heldq_margins.py --actions 0 4``), which its switch margin was chosen from."""

HELDQ_FULL_SPEEDS_SEEDS = tuple((seed, f"heldq_full_speeds_graded/seed{seed}/evaluation.json") for seed in range(5))
"""``(training seed, evaluation file)`` of the kept full-speeds-only policies on the graded episodes."""

HELDQ_TRAINED_FULL_SPEEDS_MARGINS: dict[int, tuple[str, ...]] = {
    seed: (f"heldq_trained_full_speeds/seed{seed}.json", f"heldq_trained_full_speeds/seed{seed}_wide.json")
    for seed in range(5)
}
"""Per training seed, the validation files of held-action Q trained choosing among the full
speeds (``heldq.policy_actions=[0, 4]``), which its switch margin was chosen from."""

HELDQ_TRAINED_FULL_SPEEDS_1M_MARGINS: dict[int, tuple[str, ...]] = {
    seed: (f"heldq_trained_full_speeds_1m/seed{seed}.json", f"heldq_trained_full_speeds_1m/seed{seed}_wide.json")
    for seed in range(5)
}
"""The same runs continued to 1,000,000 env steps (10 rounds): their validation files."""

HELDQ_TRAINED_FULL_SPEEDS_SEEDS = tuple(
    (seed, f"heldq_trained_full_speeds_graded/seed{seed}/evaluation.json") for seed in range(5)
)
"""``(training seed, evaluation file)`` of those policies on the graded episodes."""

HELDQ_CURRICULUM_MARGINS: dict[int, tuple[str, ...]] = {
    seed: (f"heldq_tracking_curriculum/seed{seed}.json", f"heldq_tracking_curriculum/seed{seed}_wide.json")
    for seed in range(5)
}
"""Trained choosing among the full speeds after two curriculum rounds on two and four balls
(``heldq.curriculum_balls=[2, 4]``, 8 rounds, 800,000 env steps): their validation files."""

HELDQ_CURRICULUM_SEEDS = tuple(
    (seed, f"heldq_tracking_curriculum_graded/seed{seed}/evaluation.json") for seed in range(5)
)
"""``(training seed, evaluation file)`` of those policies on the graded episodes."""

HELDQ_TRAINED_FULL_SPEEDS_DE2_MARGINS: dict[int, tuple[str, ...]] = {
    seed: (f"heldq_trained_full_speeds_de2/seed{seed}.json",) for seed in range(5)
}
"""The same 600,000-step policies deciding every 2 control steps instead of 4: their validation files."""

HELDQ_COMMIT_FULL_SPEEDS_MARGINS: dict[int, tuple[str, ...]] = {
    seed: (f"heldq_commit_full_speeds/seed{seed}.json",) for seed in range(3)
}
"""Trained choosing among the full speeds with every commitment holding one of them too
(``heldq.commit_actions=[0, 4]``): their validation files."""

HELDQ_TRAINED_FULL_SPEEDS_DE2_SEEDS = tuple(
    (seed, f"heldq_trained_full_speeds_de2_graded/seed{seed}/evaluation.json") for seed in range(5)
)
"""``(training seed, evaluation file)`` of those policies on the graded episodes."""

THESIS_STOP_SEEDS = (0, 1, 2, 3, 4)
"""Training seeds of held-action Q on the thesis task choosing among full right, stop and full left."""

THESIS_STOP_MARGINS: dict[int, tuple[str, ...]] = {
    seed: (f"heldq_thesis_stop/h64_seed{seed}.json", f"heldq_thesis_stop/h64_seed{seed}_wide.json")
    for seed in THESIS_STOP_SEEDS
}
"""Their validation files (``heldq_margins.py --task thesis --actions 0 2 4``), horizon 64."""

THESIS_OPEN_MARGINS: dict[int, tuple[str, ...]] = {0: ("heldq_thesis_open/seed0.json",)}
"""Validation files of the same recipe with half of the training episodes opened by a
commitment among the three actions (``heldq.open_with_commitment=0.5``,
``heldq.commit_actions=[0, 2, 4]``)."""

THESIS_IMU_MARGINS: dict[int, tuple[str, ...]] = {seed: (f"heldq_thesis_imu/seed{seed}.json",) for seed in range(4)}
"""Validation files of the same recipe rewarded by the IMU detector's pain (seed 0 of its recipe)."""

THESIS_SHIFT_SEEDS = (0, 1, 2, 3)
"""Training seeds of the recipe with random shifts (seed 4 not trained)."""

THESIS_SHIFT_MARGINS: dict[int, tuple[str, ...]] = {
    seed: (f"heldq_thesis_shift/seed{seed}.json", f"heldq_thesis_shift/seed{seed}_wide.json")
    for seed in THESIS_SHIFT_SEEDS
}
"""Validation files of the same recipe with its fit augmented by random shifts of up to 4
pixels (``heldq.frame_shift=4``), at margins 0-0.3 and 0.45-0.6."""

THESIS_STACK_MARGINS: dict[int, tuple[str, ...]] = {
    0: ("heldq_thesis_stack/seed0.json", "heldq_thesis_stack/seed0_wide.json")
}
"""Validation files of the same recipe seeing four frames 100 ms apart (``heldq.frame_stack=4``,
``heldq.frame_stride=4``), at margins 0-0.3 and 0.45-0.6."""

THESIS_STOP_GRADED = tuple(
    (seed, f"heldq_thesis_stop_graded/h64_seed{seed}/evaluation.json") for seed in THESIS_STOP_SEEDS
)
"""``(training seed, evaluation file)`` of those policies on the thesis task's graded episodes."""


def chosen_margin(margins: tuple[str, ...]) -> float:
    """The switch margin with the fewest hits per simulation on the validation episodes (seeing)."""
    rows = [row for path in margins for row in _read(path)["rows"] if not row.get("blindfolded")]
    return min(rows, key=lambda row: row["hits per simulation"])["switch_margin"]


def heldq_variants(variants: tuple[tuple[str, dict[int, tuple[str, ...]]], ...], baselines: str) -> Callable[[], str]:
    """Recipes of held-action Q side by side, one line per training seed: each recipe's
    fewest hits per simulation on the validation episodes over the switch margins it was
    graded at (the margin in brackets), and its ratio to the best constant action there.
    ``variants``: ``(label, {training seed: benchmarks/heldq_margins.py files})``."""

    def render() -> str:
        first = next(iter(variants[0][1].values()))[0]
        validation_seeds = len(_read(first)["rows"][0]["per seed"])  # the episodes every file was graded on
        name, best, weave = _blind_references(_read(baselines), validation_seeds)
        seeds = sorted({seed for _, files in variants for seed in files})
        lines, figures = [], {label: [] for label, _ in variants}
        for seed in seeds:
            cells = []
            for label, files in variants:
                if seed not in files:
                    cells.append("-")
                    continue
                rows = [row for path in files[seed] for row in _read(path)["rows"] if not row.get("blindfolded")]
                row = min(rows, key=lambda row: row["hits per simulation"])
                figures[label].append(row["hits per simulation"])
                cells.append(f"{row['hits per simulation']:.3f} ({row['switch_margin']:g}), "
                             f"{row['hits per simulation'] / best:.2f}x")  # fmt: skip
            lines.append((str(seed), *cells))
        means = [
            f"{_mean(figures[label]):.3f}, {_mean(figures[label]) / best:.2f}x (of {len(figures[label])})"
            for label, _ in variants
        ]
        lines.append((f"mean; best constant {best:.3f} (action {name}), weave {weave:.3f}", *means))
        columns = ("training seed", *(f"{label}: hits/sim (margin), x best constant" for label, _ in variants))
        return "\n".join(markdown_table(columns, lines))

    return render


def policy_motion(rows: tuple[tuple[str, str], ...]) -> Callable[[], str]:
    """How policies drive, from ``benchmarks/policy_motion.py`` files: ``(label, file)`` rows."""

    def render() -> str:
        lines = []
        for label, path in rows:
            figures = _read(path)
            shares = ", ".join(f"{100 * share:.0f} %" for share in figures["action_share"])
            margin = figures["switch_margin"]  # None: a policy other than held-action Q
            margin = "-" if margin is None else f"{margin:g}"
            lines.append((label, margin, shares, f"{100 * figures['slow_share']:.0f} %",
                          f"{100 * figures['near_wall_share']:.0f} %", f"{figures['hits_per_simulation']:.2f}",
                          f"{figures['hits_while_slow']} of {figures['hits']}"))  # fmt: skip
        columns = ("policy", "switch margin", "share of steps per action 0-4", "steps slower than 0.2 m/s",
                   "steps beyond 1.2 m", "hits/sim", "hits while slow")  # fmt: skip
        return "\n".join(markdown_table(columns, lines))

    return render


def heldq_labels() -> str:
    """How often held-action Q's samples hurt by where the robot is and what it holds, per run
    (``benchmarks/heldq_labels.py``, ``heldq_labels.json``)."""
    results = _read("heldq_labels.json")
    groups = ("into the wall", "away from the wall", "middle, full speed", "middle, half speed")
    lines = [
        (name.replace("_", " "), f"{run['samples']:,}", f"{run['hurt']:.2f}",
         *(f"{run[group]:.2f} ({run[group + ' samples']:,})" for group in groups))
        for name, run in results["runs"].items()
    ]  # fmt: skip
    columns = ("run (labels)", "samples", "hurt, all", *(f"hurt: {group} (samples)" for group in groups))
    return "\n".join(markdown_table(columns, lines))


def thesis_plans() -> str:
    """The thesis task's open-loop plans and the per-episode choices of direction between them,
    from ``benchmarks/thesis_plans.py`` files (the default detector at its threshold and at half
    of it, then the IMU detector)."""
    lines = []
    for file, detector in (
        ("thesis_plans/validation.json", ""),
        ("thesis_plans/validation_half_threshold.json", ""),
        ("thesis_plans/validation_imu.json", "the IMU detector's "),
    ):
        results = _read(file)
        scale = results["threshold_scale"]
        pain = detector + ("pain" if scale == 1 else f"pain at {scale:g}x the threshold")
        for choice in results["choices"]:
            right, left = (results["plans"][name] for name in choice["pair"])
            horizons = {key.split()[-2]: value for key, value in choice.items() if key.startswith("by pain within")}
            lines.append((
                choice["pair"][0].replace("full right", "full speed"), pain,
                f"{right['hits per simulation']:.3f} / {left['hits per simulation']:.3f}",
                f"{100 * right['simulations hit']:.1f} / {100 * left['simulations hit']:.1f} %",
                f"{right['hit steps, 10th/50th/90th percentile'][1]:.0f} / "
                f"{left['hit steps, 10th/50th/90th percentile'][1]:.0f}",
                f"{right['flagged steps per episode']:.2f} / {left['flagged steps per episode']:.2f}",
                f"{100 * choice['both hit']:.1f} %",
                f"{choice['by ground truth']:.3f}",
                ", ".join(f"{value:.3f} ({steps})" for steps, value in horizons.items()),
            ))  # fmt: skip
    columns = ("plan (right / left)", "labels", "hits/sim", "simulations hit", "median hit step",
               "flagged steps per episode", "both directions hit", "choice by ground truth",
               "choice by pain within h steps (h)")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


THESIS_BALL_COUNTS = (1, 2, 4, 8)
"""The ball counts of ``thesis_plans/validation_ballsN.json`` (``thesis_plans.py --num-balls N``)."""


def thesis_plans_balls() -> str:
    """Per number of balls on the thesis launch (the scenes of a curriculum over them), how
    often each plan is hit and how often the detector flags a step."""
    plan_names = ("full right", "full left", "full right for 60 steps, then stop", "stand still")
    lines = []
    for balls in THESIS_BALL_COUNTS:
        plans = _read(f"thesis_plans/validation_balls{balls}.json")["plans"]
        lines.append((
            str(balls),
            *(f"{plans[name]['hits per simulation']:.3f} ({100 * plans[name]['simulations hit']:.1f} %)"
              for name in plan_names),
            " / ".join(f"{plans[name]['flagged steps per episode']:.2f}" for name in plan_names),
        ))  # fmt: skip
    columns = ("balls", *(f"{name}: hits/sim (simulations hit)" for name in plan_names),
               "flagged steps per episode (same order)")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


PAIN_RECALL_FILES = (
    ("15-D state (the default)", "pain_recall_thesis.json"),
    ("15-D state, half the threshold", "pain_recall_thesis_half_threshold.json"),
    ("state + IMU (seed 0 of its recipe)", "pain_recall_thesis_imu.json"),
)
"""``(detector, benchmarks/pain_recall.py file)``: what each detector feels of the thesis task's hits."""


def pain_recall() -> str:
    """Per detector and policy, the share of the thesis task's hits the detector feels, by
    impulse, and its flagged steps away from any ball (:data:`PAIN_RECALL_FILES`)."""
    lines = []
    for label, file in PAIN_RECALL_FILES:
        for policy, result in _read(file)["policies"].items():
            bins = ", ".join(
                "-" if b["felt"] is None else f"{100 * b['felt']:.0f} % of {b['hits']}" for b in result["by_impulse"]
            )
            wall = "-" if result["of_them_at_a_wall"] is None else f"{100 * result['of_them_at_a_wall']:.0f} %"
            felt = "-" if result["felt"] is None else f"{100 * result['felt']:.0f} %"
            lines.append((label, AGENT_LABELS.get(policy, policy), f"{result['hits_per_episode']:.3f}", felt, bins,
                          f"{result['flagged_steps_away_from_balls_per_episode']:.2f}", wall))  # fmt: skip
    bounds = [b["impulse_ns"] for b in _read(PAIN_RECALL_FILES[0][1])["policies"]["4"]["by_impulse"]]
    impulses = ", ".join(f"{low:g}-{high:g}" if high is not None else f"> {low:g}" for low, high in bounds)
    columns = ("detector", "policy", "hits per episode", "hits felt", f"felt by impulse ({impulses} N s)",
               "flagged steps per episode away from any ball", "of them at an end wall")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


OPENING_CHOICE_FILES = tuple(
    (f"`heldq_cnn_stop_h64`, training seed {seed}", f"opening_choice/stop_h64_seed{seed}.json") for seed in range(5)
)
"""``(policy, benchmarks/opening_choice.py file)``: how the kept thesis policies read their opening decisions."""


def opening_choice() -> str:
    """Per kept thesis policy and decision step, the AUROC of its P(hurt) for each held action
    against its detector's flags, and the pain of the hold it prefers beside the best single
    action and a clairvoyant choice; then the same AUROC from the simulator's exact state
    (``benchmarks/opening_predictability.py``), as a reference."""
    lines = []
    for label, file in OPENING_CHOICE_FILES:
        for step, figures in _read(file)["decision_steps"].items():
            rows = figures["actions"]
            cells = [f"{rows[a]['hurt']:.3f} / " + ("-" if rows[a]["auroc"] is None else f"{rows[a]['auroc']:.2f}")
                     for a in ("0", "4")]  # fmt: skip
            choices = (figures[key] for key in ("preferred hurt", "best single action hurt", "clairvoyant hurt"))
            lines.append((label, step, *cells, *(f"{value:.3f}" for value in choices)))
    bound = _read("opening_choice/predictability.json")
    for step, figures in bound["decision_steps"].items():
        cells = [f"{figures[name]['hurt']:.3f} / {figures[name]['held-out auroc']:.2f}"
                 for name in ("full right", "full left")]  # fmt: skip
        label = f"an MLP on the simulator's state ({bound['episodes']:,} episodes, a fifth held out)"
        lines.append((label, step, *cells, "-", "-", "-"))
    columns = ("reader", "decision step", "full right: hold hurts / AUROC", "full left: hold hurts / AUROC",
               "preferred hold hurts", "best single action", "clairvoyant")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


def kept_margin(task: str, learner: str, seed: int) -> float:
    """The switch margin the kept policy ``(task, learner, seed)`` of ``rl_policies.json`` acts with."""
    kept = [
        e for e in _read("rl_policies.json") if (e["task"], e["learner"], e["training_seed"]) == (task, learner, seed)
    ]
    return torch.load(ROOT / kept[0]["path"], weights_only=True)["heldq"]["switch_margin"]


def graded_seeds(baselines: str, seeds: tuple[tuple[int, str], ...], learner: str) -> list[dict]:
    """Per training seed, ``learner``'s figures from its evaluation file in ``seeds`` (with
    ``<learner>_blindfolded``, None if not graded), and its hits over the best constant
    action's and the weave's of the ``baselines`` file, which must grade the same episodes."""
    reference = _read(baselines)
    _, best, weave = _blind_references(reference)
    rows = []
    for seed, path in seeds:
        graded = _read(path)
        if graded["config"]["evaluation"] != reference["config"]["evaluation"]:
            raise ValueError(f"{path} was graded on other episodes than {baselines}")
        agent = graded["agents"][learner]
        rows.append(
            {
                "seed": seed,
                "agent": agent,
                "blindfolded": graded["agents"].get(f"{learner}_blindfolded"),
                "x best constant": agent["hits"] / best,
                "x weave": agent["hits"] / weave,
            }
        )
    return rows


VALIDATION_BASELINES = {
    "thesis": "rl_thesis_validation_1m/evaluation.json",
    "tracking": "heldq_validation/tracking_600k/evaluation.json",
}
"""Per task, an evaluation of the constant actions and the weave on the validation episodes."""


def learners_on_validation(rows: tuple[tuple[str, str, str, int, str], ...]) -> Callable[[], str]:
    """SB3 learners graded on the validation episodes (``robopain rl evaluate --episodes
    validation``), one line per training seed: ``(task, recipe label, agent name, training
    seed, folder)``, the folder holding the ``evaluation.json``, and the run's ``progress.csv``
    (training minutes: to its last row, which the log writes every few episodes) and settings
    (``dqn_config.json``), beside the best constant action and the weave of
    :data:`VALIDATION_BASELINES` on the same episodes."""

    def render() -> str:
        lines = []
        for task, label, agent, seed, folder in rows:
            graded, reference = _read(f"{folder}/evaluation.json"), _read(VALIDATION_BASELINES[task])
            if (
                graded["episodes"] != "validation"
                or graded["config"]["validation"] != reference["config"]["validation"]
            ):
                raise ValueError(f"{folder} was not graded on the validation episodes of {VALIDATION_BASELINES[task]}")
            name, best, weave = _blind_references(reference)
            figures, blind = graded["agents"][agent], graded["agents"].get(f"{agent}_blindfolded")
            env_steps = _read(f"{folder}/dqn_config.json")["env_steps"]
            with open(RESULTS / folder / "progress.csv", newline="") as handle:
                trained = list(csv.DictReader(handle))[-1]
            lines.append((task, label, seed, f"{figures['hits']:.3f}", f"{figures['hits'] / best:.2f}x (action {name})",
                          f"{figures['hits'] / weave:.2f}x", f"{100 * figures['hit_free']:.1f} %",
                          "-" if blind is None else f"{blind['hits']:.3f}", f"{env_steps:,}",
                          f"{int(trained['time/time_elapsed']) / 60:.0f}"))  # fmt: skip
        columns = ("task", "recipe", "training seed", "hits/sim", "x best constant", "x weave", "hit-free sims",
                   "blindfolded hits/sim", "env steps", "training min")  # fmt: skip
        return "\n".join(markdown_table(columns, lines))

    return render


CHAPTER5_GRADED: dict[str, tuple[tuple[str, int | None, tuple[str, ...]], ...]] = {
    "thesis": (
        ("rl_blind_thesis/evaluation.json", None, ("stationary", "random", "0", "1", "3", "4", "weave", "oracle")),
        ("rl_blind_thesis/evaluation.json", 0, ("ppo_blind",)),
        ("rl_thesis/evaluation.json", 0, ("ppo_cnn",)),
        *((path, seed, ("heldq_cnn_stop_h64", "heldq_cnn_stop_h64_blindfolded")) for seed, path in THESIS_STOP_GRADED),
    ),
    "tracking": (
        ("rl_blind/evaluation.json", None, ("stationary", "random", "0", "1", "3", "4", "weave", "oracle")),
        ("rl_blind/evaluation.json", 0, ("ppo_blind",)),
        ("rl_tracking/evaluation.json", 0, ("ppo_cnn", "reinforce_convirnn", "ppo_ground_truth")),
        *((path, seed, ("heldq_cnn", "heldq_cnn_blindfolded")) for seed, path in HELDQ_TRACKING_SEEDS),
        *(
            (path, seed, ("heldq_cnn_full_speeds", "heldq_cnn_full_speeds_blindfolded"))
            for seed, path in HELDQ_FULL_SPEEDS_SEEDS
        ),
        *(
            (path, seed, ("heldq_cnn_exploring_full_speeds", "heldq_cnn_exploring_full_speeds_blindfolded"))
            for seed, path in HELDQ_EXPLORING_FULL_SPEEDS_SEEDS
        ),
        *(
            (path, seed, ("heldq_cnn_trained_full_speeds", "heldq_cnn_trained_full_speeds_blindfolded"))
            for seed, path in HELDQ_TRAINED_FULL_SPEEDS_SEEDS
        ),
        *(
            (path, seed, ("heldq_cnn_trained_full_speeds_de2", "heldq_cnn_trained_full_speeds_de2_blindfolded"))
            for seed, path in HELDQ_TRAINED_FULL_SPEEDS_DE2_SEEDS
        ),
        *(
            (path, seed, ("heldq_cnn_curriculum", "heldq_cnn_curriculum_blindfolded"))
            for seed, path in HELDQ_CURRICULUM_SEEDS
        ),
        *(
            (path, seed, ("heldq_ground_truth", "heldq_ground_truth_blindfolded"))
            for seed, path in HELDQ_GROUND_TRUTH_SEEDS
        ),
    ),
}
"""Per task, the graded results of chapter 5 (10 x 50 graded episodes from reset seed 40,000):
``(evaluation file, training seed of its learners or None for fixed and scripted policies,
agents)``; the first row's file holds the baselines every ratio is taken against."""


def chapter5() -> str:
    """Every agent graded on each eight-ball task's graded episodes, per training seed, with
    its ratio to the best constant action and to the weave of the same episodes."""
    lines = []
    for task, sources in CHAPTER5_GRADED.items():
        reference = _read(sources[0][0])
        best_name, best, weave = _blind_references(reference)
        for path, seed, agents in sources:
            graded = _read(path)
            if graded["config"]["evaluation"] != reference["config"]["evaluation"]:
                raise ValueError(f"{path} was graded on other episodes than {sources[0][0]}")
            for name in agents:
                figures = graded["agents"][name]
                label = AGENT_LABELS.get(name, f"`{name}`") + (" (the best)" if name == best_name else "")
                lines.append((task, label, "-" if seed is None else seed, f"{figures['hits']:.3f}",
                              f"{figures['hits_seed_sd']:.3f}", f"{figures['hits'] / best:.2f}",
                              f"{figures['hits'] / weave:.2f}"))  # fmt: skip
    columns = ("task", "agent", "training seed", "hits/sim", "s.d. over graded seeds", "x best constant", "x weave")
    return "\n".join(markdown_table(columns, lines))


def seeds_table(
    baselines: str,
    seeds: tuple[tuple[int, str], ...],
    margins: dict[int, tuple[str, ...]] | None,
    learner: str = "heldq_cnn",
    task: str = "tracking",
) -> Callable[[], str]:
    """A learner graded once per training seed (:func:`graded_seeds`); for held-action Q
    (``margins``: each seed's ``benchmarks/heldq_margins.py`` files) with the switch margin
    each seed's validation episodes chose, which its kept policy must act with (None: a
    learner without one). The last row is the mean ratio over training seeds."""

    def render() -> str:
        rows = graded_seeds(baselines, seeds, learner)
        lines = []
        for row in rows:
            agent, blind = row["agent"], row["blindfolded"]
            margin = []
            if margins is not None:
                chosen = chosen_margin(margins[row["seed"]])
                if kept_margin(task, learner, row["seed"]) != chosen:
                    raise ValueError(
                        f"the kept {learner} of seed {row['seed']} does not act with its chosen margin {chosen}"
                    )
                margin = [f"{chosen:g}"]
            lines.append((row["seed"], *margin, f"{agent['hits']:.3f}", f"{agent['hits_seed_sd']:.3f}",
                          f"{100 * agent['hit_free']:.1f} %", f"{row['x best constant']:.2f}", f"{row['x weave']:.2f}",
                          "" if blind is None else format(blind["hits"], ".3f")))  # fmt: skip
        mean = sum(row["x best constant"] for row in rows) / len(rows)
        weave = sum(row["x weave"] for row in rows) / len(rows)
        lines.append(
            (f"mean of {len(rows)}", *[""] * (margins is not None), "", "", "", f"{mean:.2f}", f"{weave:.2f}", "")
        )
        margin_column = ["switch margin (chosen on validation)"] * (margins is not None)
        columns = ("training seed", *margin_column, "hits/sim", "s.d. over graded seeds",
                   "hit-free sims", "x best constant", "x weave", "blindfolded hits/sim")  # fmt: skip
        return "\n".join(markdown_table(columns, lines))

    return render


def heldq_rounds(runs: tuple[tuple[str, str, int], ...]) -> Callable[[], str]:
    """Each round of held-action Q runs from a first one: ``(task, progress.csv file, first
    round)`` rows."""

    def render() -> str:
        lines = []
        for task, path, first in runs:
            with open(RESULTS / path, newline="") as handle:
                rows = list(csv.DictReader(handle))
            samples = [int(row["samples"]) for row in rows]  # so far, after each round
            hurt = [count * float(row["hurt_fraction"]) for count, row in zip(samples, rows, strict=True)]
            for index, row in enumerate(rows):
                if int(row["round"]) < first:
                    continue
                new_samples = samples[index] - (samples[index - 1] if index else 0)
                new_hurt = hurt[index] - (hurt[index - 1] if index else 0.0)
                lines.append((task, row["round"], f"{int(row['env_steps']):,}", f"{samples[index]:,}",
                              f"{100 * float(row['hurt_fraction']):.0f} %", f"{100 * new_hurt / new_samples:.0f} %",
                              f"{float(row['heldout_loss']):.3f}",
                              f"{100 * float(row['heldout_accuracy']):.1f} %"))  # fmt: skip
        columns = ("task", "round", "env steps", "samples", "hurt, all samples", "hurt, the round's", "held-out loss",
                   "held-out accuracy")  # fmt: skip
        return "\n".join(markdown_table(columns, lines))

    return render


def rl_throughput() -> str:
    """Env steps per second of the camera learners and their envs, from ``benchmarks/rl_throughput.py``."""
    rates = _read("rl_throughput.json")["env_steps_per_s"]

    def rate(name: str) -> str:
        return f"{rates[name]:,.0f}"

    def modes(name: str, bold: bool = False) -> str:
        cells = [rate(f"{name} ({mode})") for mode in ("sync", "async", "batched")]
        if bold:
            cells[0] = f"**{cells[0]}**"
        return " / ".join(cells)

    rows = [
        ("8 envs alone, random actions (sync / async / batched)", modes("envs only")),
        ("+ the detector's pain reward, one batched pass per step", modes("envs + pain reward")),
        ("**PPO CNN training, end to end** (sync / async / batched)", modes("PPO CNN training, end to end", True)),
        (
            "**PPO CNN training, action repeat 4, end to end** (sync)",
            f"**{rate('PPO CNN training, action repeat 4, end to end (sync)')}**",
        ),
        (
            "Monte-Carlo policy gradient, CNN, end to end (sync)",
            rate("policy gradient CNN training, end to end (sync)"),
        ),
    ]
    return "\n".join(markdown_table(("figure", "env steps/s"), rows))


def batched_vector() -> str:
    """Eight eight-ball worlds in the batched vector env, in Gymnasium's ``AsyncVectorEnv`` and
    one plain env, side by side in one ``robopain sim bench`` run (``sim_speed.json``)."""
    results = _read("sim_speed.json")
    figures, memory = results["figures"], results["memory_mb"]
    rows = []
    for kind, plain, label in (("camera", "camera_8ball", "64x64 camera"), ("state", "physics_8ball", "state only")):
        rows.append(
            (
                label,
                f"{figures[f'batched8_{kind}']:,.0f}",
                f"{figures[f'async8_{kind}']:,.0f}",
                f"{figures[plain]:,.0f}",
                f"{figures[f'batched8_{kind}_vs_one_env']:.2f}x",
                f"{figures[f'batched8_{kind}_vs_async8']:.2f}x",
                f"{figures[f'independent2_{kind}_vs_one_env']:.2f}x",
                f"{figures[f'independent2_blocks_{kind}_vs_one_env']:.2f}x",
                f"{figures[f'batched8_{kind}'] / figures[f'independent2_blocks_{kind}']:.2f}",
            )
        )
    table = markdown_table(
        ("8 worlds, 8 balls", "batched (steps/s)", "AsyncVectorEnv", "one plain env", "batched / one env",
         "batched / AsyncVectorEnv", "ceiling: 2 independent processes / one env",
         "the same, 4 worlds in turn in each", "batched / the latter"),
        rows,
    )  # fmt: skip
    world = f"Each camera world beyond the first in a process adds {memory['rss_per_further_world_mb']:.1f} MB RSS."
    ceiling = (
        f"In the same run, `AsyncVectorEnv` over two envs that only burn a plain camera env's step time "
        f"reaches {figures['busy_async2_speedup']:.2f}x one (`busy_async2_speedup`): the ceiling of its round "
        "trips, not of the machine (the ceiling columns)."
    )
    return "\n".join([*table, "", world, ceiling])


def warp_worlds() -> str:
    """State-only Dodge Ball worlds in MuJoCo Warp beside one plain env, from one
    ``benchmarks/warp_worlds.py`` run (``warp_worlds_cpu.json``)."""
    results = _read("warp_worlds_cpu.json")
    rows = [
        (
            f"{int(worlds):,}",
            f"{row['steps_per_s']:,.0f}",
            f"{row['vs_one_plain_env']:.2f}x",
            f"{row['device_ms_per_substep']:.2f}",
            f"{row['host_us_per_world_step']:.1f}",
            f"{row['host_bound_steps_per_s']:,.0f}",
        )
        for worlds, row in results["worlds"].items()
    ]
    table = markdown_table(
        (f"worlds ({results['env_id']}, Warp device {results['device']})", "steps/s", "x one plain env",
         "device ms per sub-step", "host us per world step", "host bound (steps/s)"),
        rows,
    )  # fmt: skip
    plain = f"One plain state-only env of the same scene, same run: {results['plain_env_steps_per_s']:,.0f} steps/s."
    return "\n".join([*table, "", plain])


def _bar_seed_figures(evaluation: dict, learner: str) -> list[dict[str, float]]:
    """Success rate, strikes and damage per episode of each training seed of ``learner``."""
    figures = []
    for policy in evaluation["episodes"][learner]:
        episodes = {key: [v for row in rows for v in row] for key, rows in policy.items()}
        figures.append({key: sum(map(float, values)) / len(values) for key, values in episodes.items()})
    return figures


BAR_AGENT_LABELS = {
    "task": "`task` (PPO, task reward)",
    "task_pain": "`task_pain` (PPO, task reward + pain)",
    "reach": "`reach` (inverse kinematics, blind to the bar)",
    "stationary": "`stationary`",
}


def rl_bar_default() -> str:
    """The Rotating Bar RL study's default: every agent's success, strikes and damage."""
    agents = _read("rl_bar_default/evaluation.json")["summary"]["agents"]
    rows = []
    for name, figures in agents.items():
        spread = figures["policies"] > 1
        success = f"{100 * figures['success']:.1f} %" + (f" ± {100 * figures['success_std']:.1f} %" if spread else "")
        strikes = f"{figures['strikes']:.2f}" + (f" ± {figures['strikes_std']:.2f}" if spread else "")
        time = figures["time_to_success"]
        rows.append((BAR_AGENT_LABELS.get(name, f"`{name}`"), success, "-" if time != time else f"{time:.2f} s",
                     strikes, f"{100 * figures['strike_free']:.0f} %", f"{figures['damage']:.1f}"))  # fmt: skip
    columns = ("agent", "success rate", "time to success", "strikes / episode", "strike-free episodes",
               "damage (N s / episode)")  # fmt: skip
    return "\n".join(markdown_table(columns, rows))


def rl_blind_exploration() -> str:
    """Blind PPO's exploration options (``rl_blind_ppo.py --variants``): greedy and sampled hits
    per simulation on the 4 x 50 validation episodes beside the best constant action and the
    weave there, most hit first."""
    results = [json.loads(path.read_text()) for path in sorted((RESULTS / "rl_blind_ppo_exploration").glob("*.json"))]
    results.sort(key=lambda result: -result["hits_per_simulation"]["greedy"])
    rows = []
    for result in results:
        settings, hits = result["settings"], result["hits_per_simulation"]
        label = [f"action repeat {settings['action_repeat']}"]
        entropy = settings["ent_coef"]
        label.append(
            "no entropy bonus"
            if entropy == 0
            else f"entropy bonus {entropy:g}" + (" annealed to 0" if settings["anneal"] else "")
        )
        if settings["learning_rate"] != 3e-4:
            label.append(f"learning rate {settings['learning_rate']:g}")
        if settings["start_spread"] > 0:
            label.append(f"exploring starts +-{settings['start_spread']:g} m")
        if settings["env_steps"] != 1_000_000:
            label.append(f"{settings['env_steps']:,} env steps")
        best = hits["best constant"]
        rows.append((", ".join(label), f"{hits['greedy']:.3f} ({hits['greedy'] / best:.2f}x)",
                     f"{hits['sampling']:.3f} ({hits['sampling'] / best:.2f}x)",
                     f"{best:.3f} ({result['best_constant_action']})", f"{hits['weave']:.3f}",
                     f"{result['seconds'] / 60:.0f} min"))  # fmt: skip
    columns = ("blind PPO, pain reward", "greedy (x best constant)", "sampling (x best constant)",
               "best constant action", "the weave", "training")  # fmt: skip
    return "\n".join(markdown_table(columns, rows))


def rl_bar_sensitive_1m() -> str:
    """Per training seed: 1,000,000-step pain learners on the sensitive detector's pain against
    the task learners of the same seeds and steps (the warm-up run's, trained on the task alone)."""
    pain = []
    for name in ("rl_bar_ens5_1m/evaluation_seeds01.json", "rl_bar_ens5_1m/evaluation_seed2.json"):
        evaluation = _read(name)
        pain += zip(evaluation["config"]["seeds"], _bar_seed_figures(evaluation, "task_pain"), strict=True)
    warmup = _read("rl_bar_warmup/evaluation.json")
    task = dict(zip(warmup["config"]["seeds"], _bar_seed_figures(warmup, "task"), strict=True))
    rows, means = [], {"task": [], "pain": []}
    for seed, p in pain:
        t = task[seed]
        means["task"].append(t)
        means["pain"].append(p)
        change = "- (gave the task up)" if p["success"] < 0.5 else f"{100 * (p['strikes'] / t['strikes'] - 1):.0f} %"
        rows.append((seed, f"{100 * t['success']:.0f} %", f"{t['strikes']:.2f}", f"{t['damage']:.1f}",
                     f"{100 * p['success']:.0f} %", f"{p['strikes']:.2f}", f"{p['damage']:.2f}", change))  # fmt: skip

    def mean(side: str, key: str) -> float:
        return sum(figures[key] for figures in means[side]) / len(means[side])

    overall = 100 * (mean("pain", "strikes") / mean("task", "strikes") - 1)
    rows.append(("mean", f"{100 * mean('task', 'success'):.1f} %", f"{mean('task', 'strikes'):.2f}",
                 f"{mean('task', 'damage'):.1f}", f"{100 * mean('pain', 'success'):.1f} %",
                 f"{mean('pain', 'strikes'):.2f}", f"{mean('pain', 'damage'):.2f}", f"{overall:.0f} %"))  # fmt: skip
    columns = ("seed", "`task` success", "`task` strikes", "`task` damage (N s)", "`task_pain` success",
               "`task_pain` strikes", "`task_pain` damage (N s)", "strikes vs `task`")  # fmt: skip
    return "\n".join(markdown_table(columns, rows))


def rl_bar_warmup() -> str:
    """Per training seed: the task learner against the task-plus-pain learner with the pain faded in."""
    evaluation = _read("rl_bar_warmup/evaluation.json")
    task, pain = (_bar_seed_figures(evaluation, name) for name in ("task", "task_pain"))
    lines = []
    for seed, t, p in zip(evaluation["config"]["seeds"], task, pain, strict=True):
        change = 100 * (p["strikes"] / t["strikes"] - 1)
        lines.append((seed, f"{100 * t['success']:.0f} %", f"{t['strikes']:.2f}", f"{t['damage']:.1f}",
                      f"{100 * p['success']:.0f} %", f"{p['strikes']:.2f}", f"{p['damage']:.2f}",
                      f"{change:.0f} %"))  # fmt: skip
    agents = evaluation["summary"]["agents"]
    mean_task = {k: sum(s[k] for s in task) / len(task) for k in ("damage",)}
    mean_pain = {k: sum(s[k] for s in pain) / len(pain) for k in ("damage",)}
    reduction = evaluation["summary"]["comparison"]["strike_reduction"]
    lines.append(("**mean**", f"**{100 * agents['task']['success']:.1f} %**", f"**{agents['task']['strikes']:.2f}**",
                  f"{mean_task['damage']:.1f}", f"**{100 * agents['task_pain']['success']:.1f} %**",
                  f"**{agents['task_pain']['strikes']:.2f}**", f"{mean_pain['damage']:.2f}",
                  f"**{-100 * reduction:.0f} %**"))  # fmt: skip
    columns = ("seed", "`task` success", "`task` strikes", "`task` damage (N s)", "`task_pain` success",
               "`task_pain` strikes", "`task_pain` damage (N s)", "strikes vs `task`")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


DETECTOR_SPEED_ROWS = (
    ("60-40-30-20-20 thesis", "60-40-30-20-20 (thesis)", "thesis"),
    ("60-40-30-20-20 normalised", "60-40-30-20-20", "normalised"),
    ("120-80-60-40-40 normalised", "120-80-60-40-40 (thesis)", "normalised"),
    ("30-20-15-10-10 normalised", "30-20-15-10-10 (thesis)", "normalised"),
    ("128-128-128-128-128 normalised", "128 x 5 (ours)", "normalised"),
    ("128-128-128-128-128 normalised point", "128 x 5, point belief (the default detector)", "normalised"),
)
"""(result key, the table's model label, its score) of the detector-speed table's rows."""


def detector_speed() -> str:
    """Batched and streaming detector speed on one and two threads, from ``benchmarks/detector_speed.py``."""
    one, two = (_read(name)["results"] for name in ("detector_speed.json", "detector_speed_2threads.json"))
    rows = [(label, score, f"{one[key]['transitions_per_s']:,.0f}", f"{two[key]['transitions_per_s']:,.0f}",
             f"{one[key]['streaming_step_ms']:.2f} ms") for key, label, score in DETECTOR_SPEED_ROWS]  # fmt: skip
    columns = ("model", "score", "transitions/s, 1 core", "2 cores", "one streaming step")
    return "\n".join(markdown_table(columns, rows))


def detector_speed_imu() -> str:
    """The default detector on the 15-D state and on the state with the IMU window, side by side
    (``benchmarks/detector_speed.py --imu``)."""
    results = _read("detector_speed_imu.json")["results"]
    rows = [(name.split(", ", 1)[-1], f"{r['transitions_per_s']:,.0f}", f"{r['streaming_step_ms']:.2f} ms")
            for name, r in results.items()]  # fmt: skip
    return "\n".join(markdown_table(("detector input", "transitions/s, 1 core", "one streaming step"), rows))


def _bold(text: str, bold: bool) -> str:
    return f"**{text}**" if bold else text


def anticipation_accuracy(rows: tuple[tuple[str, str, str, bool], ...]) -> Callable[[], str]:
    """Per-frame accuracy and AUROC against ground truth, stationary test videos and the moving
    robot's, of ``(run label, result folder, model, bold)`` rows (``robopain anticipate run`` results)."""

    def render() -> str:
        lines = []
        for label, folder, model, bold in rows:
            evaluation = _read(f"{folder}/evaluation.json")
            grades = evaluation["grades"][model]
            test, moving = grades["test"]["ground truth"], grades["moving"]["ground truth"]
            name = f"window ({evaluation['models'][model]['window']} frames)" if model == "window" else model
            accuracy = _bold(f"{100 * test['accuracy']:.1f} %", bold)
            lines.append((label, _bold(name, bold), accuracy, f"{test['auroc']:.3f}",
                          f"{100 * moving['accuracy']:.1f} %", f"{moving['auroc']:.3f}"))  # fmt: skip
        columns = ("run", "model", "test accuracy", "test AUROC", "moving robot accuracy", "moving AUROC")
        return "\n".join(markdown_table(columns, lines))

    return render


def one_ball_task(rows: tuple[tuple[str, str, bool], ...]) -> Callable[[], str]:
    """The one-ball task's hits per simulation of ``(run label, result folder, bold)`` rows: the
    baselines, the stateful anticipator's policy, its reduction against standing still, its
    ratio to the best blind policy (driving full left or full right from frame 0, whichever
    is hit less) and how often it dodged."""

    def render() -> str:
        lines = []
        for label, folder, bold in rows:
            table = {row["policy"]: row for row in _read(f"{folder}/evaluation.json")["avoidance"]}
            learned = table["stateful"]
            hits = {name: f"{table[name]['hits per simulation']:.3f}" for name in ("stationary", "random")}
            blind = min(table[name]["hits per simulation"] for name in ("full right", "full left"))
            ours = _bold(f"{learned['hits per simulation']:.3f}", bold)
            reduction = _bold(f"{learned['reduction vs stationary %']:.0f} %", bold)
            ratio = f"{learned['hits per simulation'] / blind:.2f}x" if blind else "-"
            lines.append((label, hits["stationary"], hits["random"], f"{blind:.3f}" if blind else "0", ours, reduction,
                          ratio, f"{learned['episodes dodged %']:.0f} %"))  # fmt: skip
        columns = ("run", "stationary", "random", "full speed from frame 0", "stateful anticipator", "reduction",
                   "x best blind policy", "episodes dodged")  # fmt: skip
        return "\n".join(markdown_table(columns, lines))

    return render


def sim_hit_rates() -> str:
    """Ground-truth hits of the fixed policies, 1 and 8 balls, from ``benchmarks/hit_rates.py``."""
    rows = [(row["num_balls"], row["policy"], f"{row['mean_hits']:.2f} ± {row['std_hits']:.2f}",
             f"{100 * row['ball_hit_rate']:.1f} %", f"{100 * row['episode_hit_rate']:.1f} %")
            for row in _read("sim_hit_rates/summary.json")["summaries"]]  # fmt: skip
    columns = ("balls", "policy", "hits/episode", "balls that hit", "episodes with a hit")
    return "\n".join(markdown_table(columns, rows))


def _detection_row(folder: str, ensemble: bool, score: str, rule: str, belief: str = "") -> dict:
    """The row of a ``robopain detect`` result with that model kind, score and threshold rule (and,
    where the run graded several models, whose belief name starts with ``belief``)."""
    rows = _read(f"{folder}/evaluation.json")["rows"]
    found = [
        r
        for r in rows
        if r["ensemble"] == ensemble and r["score"] == score and r["threshold rule"] == rule
        and r["belief"].startswith(belief)
    ]  # fmt: skip
    if len(found) != 1:
        raise ValueError(f"{folder}: {len(found)} rows with ensemble={ensemble}, score={score!r}, rule={rule!r}")
    return found[0]


def _felt(row: dict) -> str:
    return f"{row['event recall']:.2f} ({row['event recall light/middle/heavy'].replace('/', ' / ')})"


OURS, THESIS_RULE = "ours (safe data)", "thesis (ground truth)"


def bar_detection(
    header: str, rows: tuple[tuple[tuple[str, ...], str, bool, str, str, tuple[str, ...]], ...], with_trajectory: bool
) -> Callable[[], str]:
    """Arm-detection rows: ``(leading cells, result folder, ensemble, score, threshold rule, bold columns)``,
    then FP, FN, step precision, step recall, step AUROC, [trajectory AUROC,] contact events felt."""

    def render() -> str:
        columns = [name.strip() for name in header.strip("|").split("|")]
        lines = []
        for lead, folder, ensemble, score, rule, bold in rows:
            row = _detection_row(folder, ensemble, score, rule)
            cells = {"FP": str(row["FP"]), "FN": str(row["FN"]), "precision": f"{row['precision']:.3f}",
                     "recall": f"{row['recall']:.2f}", "AUROC": f"{row['AUROC']:.3f}",
                     "trajectory AUROC": f"{row['trajectory AUROC']:.3f}", "felt": _felt(row)}  # fmt: skip
            order = ["FP", "FN", "precision", "recall", "AUROC", *(["trajectory AUROC"] * with_trajectory), "felt"]
            shown = [_bold(cell, "lead" in bold) for cell in lead] + [_bold(cells[k], k in bold) for k in order]
            lines.append(shown)
        return "\n".join(markdown_table(columns, lines))

    return render


def bar_smoothing_validation() -> str:
    """Step AUROC of the arm's 100-epoch ensemble against the smoothing alpha, on validation episodes."""
    rows = _read("bar_smoothing_validation.json")["rows"]
    best = max(rows, key=lambda r: r["step_auroc"])["alpha"]
    labels = [_bold("1 (none)" if r["alpha"] == 1 else f"{r['alpha']:g}", r["alpha"] == best) for r in rows]
    values = [_bold(f"{r['step_auroc']:.3f}", r["alpha"] == best) for r in rows]
    return "\n".join(markdown_table(("alpha", *labels), [("step AUROC", *values)]))


def _span(values: list[float], digits: int) -> str:
    low, high = f"{min(values):.{digits}f}", f"{max(values):.{digits}f}"
    return low if low == high else f"{low}-{high}"


def detection_paper() -> str:
    """The thesis protocol's 18 dynamics models (ranges over them), ours and an ensemble of ours."""
    rows = _read("detect_paper_100ep/evaluation.json")["rows"]
    thesis_models = [r for r in rows if not r["ensemble"] and not r["belief"].startswith("w128")]
    lines = []
    for score, rule, label in (
        ("thesis", THESIS_RULE, "thesis (ground truth)"),
        ("normalised", THESIS_RULE, "thesis (ground truth)"),
        ("normalised", OURS, "ours (safe data only)"),
    ):
        chosen = [r for r in thesis_models if r["score"] == score and r["threshold rule"] == rule]
        alarmed = sum(r["FP"] > 0 for r in chosen)
        fp = "0" if not alarmed else f"0 ({max(r['FP'] for r in chosen)} for {alarmed} model{'s' * (alarmed > 1)})"
        digits = 2 if score == "thesis" else 3
        lines.append((f"{len(chosen)} thesis models", score, label, fp, _span([r["FN"] for r in chosen], 0),
                      _span([r["AUROC"] for r in chosen], 2),
                      _span([r["trajectory AUROC"] for r in chosen], digits)))  # fmt: skip
    for label, ensemble, bold in (("ours (5 x 128, dropout 0.1), MC dropout", False, False),
                                  ("ensemble of 5 of ours", True, True)):  # fmt: skip
        row = _detection_row("detect_paper_100ep", ensemble, "normalised", OURS, "ensemble5_" if ensemble else "w128")
        lines.append((_bold(label, bold), "normalised", _bold("ours", bold), _bold(str(row["FP"]), bold),
                      _bold(_fn(row), bold), f"{row['AUROC']:.3f}", f"{row['trajectory AUROC']:.4f}"))  # fmt: skip
    columns = ("belief", "score", "threshold rule", "FP", "FN", "step AUROC", "trajectory AUROC")
    return "\n".join(markdown_table(columns, lines))


IMU_DETECTION_ROWS: tuple[tuple[str, str, str, str], ...] = (  # (body, detector input, training seed, result folder)
    ("Dodge Ball", "15-D state", "0", "detect_default_point"),
    ("Dodge Ball", "state + IMU, torques predicted, 30 epochs", "0", "detect_imu_torques_predicted_seed0"),
    ("Dodge Ball", "state + IMU, torques as inputs, 30 epochs", "0", "detect_imu_30_epochs_seed0"),
    *(("Dodge Ball", "state + IMU, torques as inputs, 100 epochs", str(k), f"detect_imu_seed{k}") for k in range(3)),
    *(
        ("Dodge Ball", "the same, noise model of 128 units, 60 epochs", str(k), f"detect_imu_noise128_seed{k}")
        for k in range(3)
    ),
    *(("Dodge Ball", "the same, residual correlations", str(k), f"detect_imu_correlations_seed{k}") for k in range(3)),
    *(
        ("Dodge Ball", "the same, residual correlations over 8 steps", str(k), f"detect_imu_correlations8_seed{k}")
        for k in range(3)
    ),
    (
        "Dodge Ball",
        "torques as inputs, 100 epochs, the thesis' 60-40-30-20-20 tanh, dropout 0.3",
        "0",
        "detect_imu_thesis_architecture_seed0",
    ),
    ("arm", "17-D state", "0", "bar_detect_default_point"),
    *(("arm", "state + IMU, torques as inputs, 30 epochs", str(k), f"bar_detect_imu_seed{k}") for k in range(3)),
    *(("arm", "the same, last window unread, 100 epochs", str(k), f"bar_detect_imu_unread_seed{k}") for k in range(3)),
    *(("arm", "the same, residual correlations", str(k), f"bar_detect_imu_correlations_seed{k}") for k in range(3)),
)


def detection_imu() -> str:
    """The default detector on the graded episodes with and without the body's IMU, per seed of the
    whole detect stage: our score and threshold, and the thesis' score beside it."""
    lines = []
    for body, inputs, seed, folder in IMU_DETECTION_ROWS:
        ours = _detection_row(folder, False, "normalised", OURS)
        thesis = _detection_row(folder, False, "thesis", OURS)
        lines.append((body, inputs, seed, str(ours["FP"]), _fn(ours), f"{ours['AUROC']:.4f}",
                      f"{ours['trajectory AUROC']:.4f}", _felt(ours), _fn(thesis),
                      f"{thesis['AUROC']:.3f}"))  # fmt: skip
    columns = ("body", "detector input", "seed", "FP", "FN", "step AUROC", "trajectory AUROC",
               "contacts felt (light / middle / heavy)", "thesis score: FN", "thesis score: step AUROC")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


IMU_VALIDATION_ROWS: tuple[tuple[str, str, str, str], ...] = (  # (body, detector, seed, file in detect_imu_validation/)
    ("Dodge Ball", "state + IMU, torques predicted, 30 epochs", "0", "torques_predicted.json"),
    ("Dodge Ball", "state + IMU, torques as inputs, 30 epochs", "0", "torque_inputs.json"),
    ("Dodge Ball", "state + IMU, torques as inputs, 100 epochs", "0", "torque_inputs_100_epochs.json"),
    ("Dodge Ball", "the same, threshold at a false-alarm rate of 0.1 % per safe episode", "0",
     "torque_inputs_100_epochs_far0.001.json"),
    ("Dodge Ball", "the same (100 epochs), last window unread", "0", "unread_100_epochs.json"),
    ("Dodge Ball", "the same (100 epochs), noise model of 128 units, 60 epochs", "0", "noise_128_60_epochs.json"),
    *(("Dodge Ball", "the same (100 epochs), noise model of 128 units, 60 epochs", str(k),
       f"noise_128_60_epochs_seed{k}.json") for k in (1, 2)),
    ("Dodge Ball", "the same, noise model of 256 units, 100 epochs", "0", "noise_256_100_epochs.json"),
    ("Dodge Ball", "noise model of 128 units, 60 epochs; the dynamics model 200 epochs", "0",
     "noise_128_60_epochs_200_epochs.json"),
    ("Dodge Ball", "the same, noise model (64 units, 15 epochs) fitted on the validation split", "0",
     "noise_validation_split.json"),
    ("Dodge Ball", "the same, noise model of 128 units, 60 epochs, fitted on the validation split", "0",
     "noise_128_60_epochs_validation_split.json"),
    ("Dodge Ball", "noise model of 128 units, 60 epochs; torques predicted", "0", "torques_predicted_100_epochs.json"),
    *(("Dodge Ball", "noise model of 128 units, 60 epochs; residual correlations", str(k), f"correlations_seed{k}.json")
      for k in range(3)),
    *(("Dodge Ball", "the same, residual correlations over 8 steps", str(k), f"correlations8_seed{k}.json")
      for k in range(3)),
    *(("arm", "state + IMU, torques as inputs, 30 epochs", str(k), f"bar_read_30_epochs_seed{k}.json")
      for k in range(3)),
    ("arm", "the same, 100 epochs", "0", "bar_read_100_epochs_seed0.json"),
    ("arm", "the same, an ensemble of 5 (30 epochs)", "0", "bar_read_ensemble5_seed0.json"),
    *(("arm", "the same, last window unread, 30 epochs", str(k), f"bar_unread_30_epochs_seed{k}.json")
      for k in range(3)),
    *(("arm", "the same, last window unread, 100 epochs", str(k), f"bar_unread_100_epochs_seed{k}.json")
      for k in range(3)),
    *(("arm", "the same, residual correlations", str(k), f"bar_unread_100_epochs_correlations_seed{k}.json")
      for k in range(3)),
)  # fmt: skip


def detection_imu_validation() -> str:
    """The IMU detectors on validation episodes (``robopain detect evaluate --json``)."""
    lines = []
    for body, label, seed, name in IMU_VALIDATION_ROWS:
        row = _read(f"detect_imu_validation/{name}")["row"]
        lines.append((body, label, seed, str(row["FP"]), f"{row['FN']} of {row['hits']}", f"{row['AUROC']:.4f}",
                      f"{row['trajectory AUROC']:.4f}", _felt(row)))  # fmt: skip
    columns = ("body", "detector", "seed", "FP", "FN", "step AUROC", "trajectory AUROC",
               "contacts felt (light / middle / heavy)")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


STEP_RANKING_ROWS: tuple[tuple[str, str], ...] = (  # (detector, file in step_ranking/)
    ("arm, state + IMU, last window read, 30 epochs (seed 0)", "arm_imu_window_read_seed0.json"),
    ("arm, the same, last window unread, 100 epochs (seed 0)", "arm_imu_window_unread_seed0.json"),
    ("Dodge Ball, state + IMU, last window read, 100 epochs (seed 0)", "dodgeball_imu_seed0.json"),
    ("Dodge Ball, the kept recipe: residual correlations over 8 steps (seed 0)",
     "dodgeball_imu_correlations8_seed0.json"),
)  # fmt: skip


def detection_step_ranking() -> str:
    """Where the step AUROC's loss falls on validation episodes (``benchmarks/step_ranking.py``)."""
    lines = []
    for label, name in STEP_RANKING_ROWS:
        result = _read(f"step_ranking/{name}")
        free = result["contact_free_steps_by_time_since_contact"]
        after = free["1 step after a contact"]
        far = sum(free[k]["loss_share"] for k in ("more than 40 after", "before any contact, or none in the episode"))
        policies = ", ".join(f"{policy} {value:.3f}" for policy, value in result["step_auroc_by_policy"].items())
        lines.append((label, f"{result['step_auroc']:.3f} ({policies})", f"{after['loss_share']:.2f}",
                      f"{after['above_threshold']:.2f}", f"{far:.2f}",
                      f"{result['contact_steps_by_impulse']['light']['loss_share']:.2f}"))  # fmt: skip
    columns = ("detector", "step AUROC (per policy)", "loss on contact-free steps: the step after a contact",
               "that step above the threshold", "loss on contact-free steps over 40 steps from any contact",
               "loss on contact steps: the lightest third")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


CORRELATION_STEPS_FILES: tuple[tuple[str, str, str], ...] = (  # (body, seed, file in correlation_steps/)
    *(("Dodge Ball", str(k), f"dodgeball_seed{k}.json") for k in range(3)),
    ("arm", "0", "arm_seed0.json"),
)


def detection_correlation_steps() -> str:
    """The residual correlations over windows of several steps, on validation episodes
    (``benchmarks/correlation_steps.py``)."""
    lines = []
    for body, seed, name in CORRELATION_STEPS_FILES:
        for row in _read(f"correlation_steps/{name}")["rows"]:
            lines.append((body, seed, str(row["steps"]), str(row["FP"]), f"{row['FN']} of {row['hits']}",
                          f"{row['AUROC']:.4f}", _felt(row)))  # fmt: skip
    columns = ("body", "seed", "steps scored together", "FP", "FN", "step AUROC",
               "contacts felt (light / middle / heavy)")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


GENERALISATION_FILES: tuple[tuple[str, str], ...] = (  # (detector, file in detector_generalisation/)
    ("15-D state (the default)", "default_15d.json"),
    ("state + IMU, torques as inputs, 100 epochs (seed 0)", "imu_seed0.json"),
)


def detection_generalisation() -> str:
    """Detectors trained on the default floor, graded on worlds they never saw, as trained and with
    their threshold recalibrated from the new world's safe episodes (``detector_generalisation.py``)."""
    lines = []
    for label, name in GENERALISATION_FILES:
        for variant in _read(f"detector_generalisation/{name}")["variants"]:
            trained = variant["as_trained"]
            cells = [f"{f['FP %']:.1f} % / {f['FN %']:.1f} %"
                     for f in (trained, variant["recalibrated"], variant["noise_refitted"])]  # fmt: skip
            lines.append((label, variant["variant"], f"{trained['threshold']:.2f}", cells[0], f"{trained['AUROC']:.3f}",
                          f"{variant['recalibrated']['threshold']:.2f}", cells[1],
                          f"{variant['noise_refitted']['threshold']:.2f}", cells[2]))  # fmt: skip
    columns = ("detector", "world", "threshold", "FP / FN", "step AUROC", "threshold recalibrated", "FP / FN",
               "noise model refitted: threshold", "FP / FN")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


ADAPTATION_FILES: tuple[tuple[str, str], ...] = (  # (episodes and setting, file in detector_generalisation/)
    ("validation: 200 safe episodes, 20 epochs at 1e-4", "validation_imu_seed0_e200_lr1e-4.json"),
    ("validation: 200 safe episodes, 20 epochs at 1e-3", "validation_imu_seed0_e200_lr1e-3.json"),
    ("validation: 400 safe episodes, 20 epochs at 1e-4", "validation_imu_seed0_e400_lr1e-4.json"),
    ("validation: 400 safe episodes, 20 epochs at 1e-3", "validation_imu_seed0_e400_lr1e-3.json"),
    ("graded: 200 safe episodes, 20 epochs at 1e-3", "imu_seed0_adapted.json"),
    ("graded, seed 1 of the IMU recipe: the same settings", "imu_seed1_adapted.json"),
    ("graded, seed 2 of the IMU recipe: the same settings", "imu_seed2_adapted.json"),
    ("graded, seed 0 of the recipe with the noise model of 128 units: the same settings",
     "imu_noise128_seed0_adapted.json"),
    ("graded, seed 0 of the recipe with residual correlations (one step): the same settings",
     "imu_correlations_seed0_adapted.json"),
    *((f"graded, seed {k} of the kept recipe (residual correlations over 8 steps): the same settings",
       f"imu_correlations8_seed{k}_adapted.json") for k in range(3)),
    *((f"validation, seed 0 of the kept recipe: {n} safe episodes, 20 epochs at 1e-3",
       f"validation_imu_correlations8_seed0_e{n}_lr1e-3.json") for n in (200, 400)),
    *((f"graded, seed {k} of the kept recipe: 400 safe episodes, 20 epochs at 1e-3",
       f"imu_correlations8_seed{k}_adapted400.json") for k in range(3)),
)  # fmt: skip


def detection_adaptation() -> str:
    """The IMU detectors adapted to each unseen world from its safe episodes (settings chosen on seed
    0's validation episodes, then graded for three seeds): the noise model refitted alone, the
    dynamics model fine-tuned first, and the detector each world's safe episodes choose
    (``detector_generalisation.py``: its ``noise_refitted_more``, ``fine_tuned`` and
    ``self_chosen`` stages; files from before the choice have no such column)."""
    lines = []
    for label, name in ADAPTATION_FILES:
        for variant in _read(f"detector_generalisation/{name}")["variants"]:
            stages = [
                variant.get(stage) for stage in ("as_trained", "noise_refitted_more", "fine_tuned", "self_chosen")
            ]
            cells = [f"{f['FP %']:.1f} % / {f['FN %']:.1f} %" if f else "-" for f in stages]
            alarmed = f"{variant['safe_alarmed %']:.1f} %" if "safe_alarmed %" in variant else "-"
            chosen = f"{'fine-tuned' if variant['adapts'] else 'as trained'}: {cells[3]}" if stages[3] else "-"
            lines.append((label, variant["variant"], cells[0], alarmed, f"{stages[1]['threshold']:.2f}", cells[1],
                          f"{stages[2]['threshold']:.2f}", cells[2], chosen))  # fmt: skip
    columns = ("episodes, adaptation", "world", "as trained: FP / FN", "safe episodes alarmed as trained",
               "noise refitted: threshold", "FP / FN", "fine-tuned: threshold", "FP / FN",
               "self-chosen: FP / FN")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


def detection_by_impulse() -> str:
    """Step AUROC of the default detector's unsmoothed score by contact impulse, on validation episodes."""
    lines = []
    for row in _read("detect_point_smoothing_validation.json")["unsmoothed_by_impulse"]:
        low, high = row["impulse_ns"]
        span = f"< {high:g} N s" if not low else f">= {low:g} N s" if high is None else f"{low:g}-{high:g} N s"
        lines.append((span, f"{row['contact_steps']} ({row['first_steps']})", f"{row['auroc']:.3f}",
                      f"{100 * row['above_p99']:.0f} %"))  # fmt: skip
    columns = ("contact impulse per step", "contact steps (first steps)", "step AUROC",
               "above the 99th percentile of steps out of contact")  # fmt: skip
    return "\n".join(markdown_table(columns, lines))


BAR_FELT = "contact events felt (light / middle / heavy)"
TABLES: dict[str, Callable[[], str]] = {
    "batched-vector": batched_vector,
    "warp-worlds": warp_worlds,
    "svdrnn-gradient": svdrnn_gradient,
    "cell-memory": cell_memory,
    "rnn-mnist-reduced": rnn_mnist_reduced,
    "rnn-add-svdrnn": svdrnn_paper_seeds("rnn_paper_add_svdrnn", "validation_loss", "validation MSE", min),
    "rnn-xor-svdrnn": svdrnn_paper_seeds("rnn_paper_xor_svdrnn", "validation_accuracy", "validation accuracy", max),
    "rnn-multiply-svdrnn": svdrnn_paper_seeds("rnn_paper_multiply_svdrnn", "validation_loss", "validation MSE", min),
    "svdrnn-broadening": svdrnn_broadening,
    "fear-thesis": anticipation_accuracy(
        (("fear-thesis, 400 videos, 8 epochs", "anticipate_fear_thesis", "stateful", False),)
    ),
    "detection-by-impulse": detection_by_impulse,
    "detection-imu": detection_imu,
    "detection-imu-validation": detection_imu_validation,
    "detection-correlation-steps": detection_correlation_steps,
    "detection-step-ranking": detection_step_ranking,
    "detection-generalisation": detection_generalisation,
    "detection-adaptation": detection_adaptation,
    "detection-paper": detection_paper,
    "bar-detection-beliefs": bar_detection(
        "| belief | score | threshold | FP | FN (of 61 struck) | step precision | step recall | step AUROC "
        "| trajectory AUROC | contact events felt (light / middle / heavy third) |",
        (
            (
                ("point", "normalised", "ours (safe data only)"),
                "bar_detect_default_point",
                False,
                "normalised",
                OURS,
                (),
            ),
            (
                ("point", "normalised", "thesis rule (ground truth)"),
                "bar_detect_default_point",
                False,
                "normalised",
                THESIS_RULE,
                (),
            ),
            (("MC dropout", "normalised", "ours (safe data only)"), "bar_detect_ens5", False, "normalised", OURS, ()),
            (
                ("MC dropout", "normalised", "thesis rule (ground truth)"),
                "bar_detect_ens5",
                False,
                "normalised",
                THESIS_RULE,
                (),
            ),
            (
                ("MC dropout (both runs)", "thesis", "ours (safe data only)"),
                "bar_detect_default_point",
                False,
                "thesis",
                OURS,
                (),
            ),
        ),  # fmt: skip
        with_trajectory=True,
    ),
    "bar-detection-ensembles": bar_detection(
        f"| belief | epochs | FP | FN (of 61) | step precision | step recall | step AUROC | {BAR_FELT} |",
        (
            (("one model (MC dropout, above)", "30"), "bar_detect_ens5", False, "normalised", OURS, ()),
            (("ensemble of 5", "30"), "bar_detect_ens5", True, "normalised", OURS, ()),
            (("one model", "100"), "bar_detect_ens5_100ep", False, "normalised", OURS, ()),
            (
                ("ensemble of 5", "100"),
                "bar_detect_ens5_100ep",
                True,
                "normalised",
                OURS,
                ("lead", "FP", "FN", "AUROC"),
            ),
        ),
        with_trajectory=False,
    ),
    "bar-smoothing-validation": bar_smoothing_validation,
    "bar-detection-smoothing": bar_detection(
        f"| belief | epochs | smoothing | FP | FN (of 61) | step precision | step recall | step AUROC | {BAR_FELT} |",
        (
            (("one model", "30", "none"), "bar_detect_ens5", False, "normalised", OURS, ()),
            (("one model", "30", "0.8"), "bar_detect_default_smooth08", False, "normalised", OURS, ()),
            (("one model", "100", "0.8"), "bar_detect_ens5_100ep_smooth08", False, "normalised", OURS, ("AUROC",)),
            (("ensemble of 5", "100", "none"), "bar_detect_ens5_100ep", True, "normalised", OURS, ()),
            (
                ("ensemble of 5", "100", "0.8"),
                "bar_detect_ens5_100ep_smooth08",
                True,
                "normalised",
                OURS,
                ("lead", "FP", "AUROC"),
            ),
        ),  # fmt: skip
        with_trajectory=False,
    ),
    "sim-hit-rates": sim_hit_rates,
    "anticipation-study-launch": anticipation_accuracy(
        (
            ("default", "anticipate_default", "stateful", False),
            ("default", "anticipate_default", "window", False),
            ("400 videos, 12 epochs", "anticipate_400_sideways", "stateful", False),
            ("400 videos, 12 epochs", "anticipate_400_window", "window", False),
            ("400 videos, 24 epochs", "anticipate_400_sideways_24ep", "stateful", True),
        )
    ),
    "one-ball-study-launch": one_ball_task(
        (
            ("default", "anticipate_default", False),
            ("default, graded 10 x 50", "anticipate_default_10x50", False),
            ("400 videos, 12 epochs", "anticipate_400_sideways", False),
            ("400 videos, 24 epochs", "anticipate_400_sideways_24ep", True),
        )
    ),
    "anticipation-benchmark-launch": anticipation_accuracy(
        (
            ("benchmark-launch default", "anticipate_default_benchmark_launch", "stateful", False),
            ("benchmark-launch default", "anticipate_default_benchmark_launch", "window", False),
            ("400 videos", "anticipate_400", "stateful", False),
            ("400 videos, 24 epochs", "anticipate_400_24ep", "stateful", True),
            ("800 videos", "anticipate_800", "stateful", False),
            ("400 videos, multisampled camera", "anticipate_400_msaa", "stateful", False),
        )
    ),
    "one-ball-benchmark-launch": one_ball_task(
        (
            ("benchmark-launch default, 10 x 20", "anticipate_default_benchmark_launch", False),
            ("400 videos, 10 x 50", "anticipate_400", False),
            ("400 videos, 24 epochs, 10 x 50", "anticipate_400_24ep", False),
            ("800 videos, 10 x 50", "anticipate_800", False),
            ("400 videos, multisampled camera, 10 x 20", "anticipate_400_msaa", False),
        )
    ),
    "detector-speed": detector_speed,
    "detector-speed-imu": detector_speed_imu,
    "rl-bar-default": rl_bar_default,
    "rl-bar-sensitive-1m": rl_bar_sensitive_1m,
    "rl-blind-exploration": rl_blind_exploration,
    "rl-bar-warmup": rl_bar_warmup,
    "rl-throughput": rl_throughput,
    "rl-tracking": eight_ball_agents("rl_tracking"),
    "rl-thesis-validation-1m": eight_ball_agents("rl_thesis_validation_1m"),
    "rl-blind": eight_ball_agents("rl_blind"),
    "heldq-tracking-graded": eight_ball_agents("heldq_tracking_graded"),
    "chapter5": chapter5,
    "heldq-ground-truth-tracking-seeds": seeds_table(
        HELDQ_TRACKING_SEEDS[0][1], HELDQ_GROUND_TRUTH_SEEDS, HELDQ_GROUND_TRUTH_MARGINS, learner="heldq_ground_truth"
    ),
    "heldq-default-validation": heldq_validation(
        tuple(
            (
                f"tracking, free play at margin {margin}",
                f"{30_000 * rounds:,}",
                files,
                "heldq_validation/tracking_600k/evaluation.json",
            )
            for margin, rounds, files in (
                (0, 1, ("heldq_default_validation/margin0_rounds1.json",)),
                (0, 2, ("heldq_default_validation/margin0_rounds2.json",)),
                (
                    0,
                    3,
                    (
                        "heldq_default_validation/margin0_rounds3.json",
                        "heldq_default_validation/margin0_rounds3_4x50.json",
                    ),
                ),
                (0.45, 3, ("heldq_default_validation/chosen_margins.json",)),
            )
        )
    ),  # fmt: skip
    "heldq-frame-shift": heldq_validation(
        tuple(
            (
                f"tracking, training seed {seed}, frame shift {shift}",
                "90,000",
                (f"heldq_frame_shift/seed{seed}_shift{shift}.json",),
                "heldq_validation/tracking_600k/evaluation.json",
            )
            for seed in range(5)
            for shift in (0, 4)
        )
    ),
    "heldq-tracking-variants": heldq_variants(
        (
            ("all actions", HELDQ_TRACKING_MARGINS),
            ("frame shift 4", {seed: (f"heldq_frame_shift/600k_seed{seed}_shift4.json",) for seed in range(5)}),
            (
                "exploring starts 1.2 m",
                {seed: (f"heldq_exploring_starts/seed{seed}.json",) for seed in EXPLORING_SEEDS},
            ),
            ("full speeds only", HELDQ_FULL_SPEEDS_MARGINS),
            (
                "exploring starts, full speeds only",
                {seed: (f"heldq_exploring_starts/seed{seed}_full_speeds.json",) for seed in EXPLORING_SEEDS},
            ),
        ),
        "heldq_validation/tracking_600k/evaluation.json",
    ),
    "heldq-labels": heldq_labels,
    "thesis-plans": thesis_plans,
    "thesis-plans-balls": thesis_plans_balls,
    "pain-recall": pain_recall,
    "opening-choice": opening_choice,
    "heldq-motion": policy_motion(
        (
            ("training seed 2, all actions", "heldq_policy_actions/motion_seed2_all_actions.json"),
            ("training seed 2, full speeds only", "heldq_policy_actions/motion_seed2_full_speeds.json"),
            ("ground truth, training seed 0, all actions", "heldq_ground_truth_tracking/motion_seed0.json"),
            ("ground truth, training seed 2, all actions", "heldq_ground_truth_tracking/motion_seed2.json"),
        )
    ),
    "heldq-trained-full-speeds": heldq_variants(
        (
            ("full speeds only, trained choosing among all", HELDQ_FULL_SPEEDS_MARGINS),
            ("trained choosing among the full speeds", HELDQ_TRAINED_FULL_SPEEDS_MARGINS),
            ("the same, continued to 1M steps", HELDQ_TRAINED_FULL_SPEEDS_1M_MARGINS),
            ("600k steps, deciding every 2 control steps", HELDQ_TRAINED_FULL_SPEEDS_DE2_MARGINS),
            ("commitments among the full speeds too", HELDQ_COMMIT_FULL_SPEEDS_MARGINS),
            ("two rounds on 2 and 4 balls first, 800k steps", HELDQ_CURRICULUM_MARGINS),
        ),
        "heldq_validation/tracking_600k/evaluation.json",
    ),
    "heldq-exploring-full-speeds-seeds": seeds_table(
        HELDQ_TRACKING_SEEDS[0][1],
        HELDQ_EXPLORING_FULL_SPEEDS_SEEDS,
        {seed: (f"heldq_exploring_starts/seed{seed}_full_speeds.json",) for seed in EXPLORING_SEEDS},
        learner="heldq_cnn_exploring_full_speeds",
    ),
    "heldq-full-speeds-seeds": seeds_table(
        HELDQ_TRACKING_SEEDS[0][1], HELDQ_FULL_SPEEDS_SEEDS, HELDQ_FULL_SPEEDS_MARGINS, learner="heldq_cnn_full_speeds"
    ),
    "heldq-trained-full-speeds-seeds": seeds_table(
        HELDQ_TRACKING_SEEDS[0][1],
        HELDQ_TRAINED_FULL_SPEEDS_SEEDS,
        HELDQ_TRAINED_FULL_SPEEDS_MARGINS,
        learner="heldq_cnn_trained_full_speeds",
    ),
    "heldq-curriculum-seeds": seeds_table(
        HELDQ_TRACKING_SEEDS[0][1], HELDQ_CURRICULUM_SEEDS, HELDQ_CURRICULUM_MARGINS, learner="heldq_cnn_curriculum"
    ),
    "heldq-trained-full-speeds-de2-seeds": seeds_table(
        HELDQ_TRACKING_SEEDS[0][1],
        HELDQ_TRAINED_FULL_SPEEDS_DE2_SEEDS,
        HELDQ_TRAINED_FULL_SPEEDS_DE2_MARGINS,
        learner="heldq_cnn_trained_full_speeds_de2",
    ),
    "heldq-thesis-stop": heldq_variants(
        (
            ("horizon 64", THESIS_STOP_MARGINS),
            ("horizon 96", {0: ("heldq_thesis_stop/h96_seed0.json",)}),
            ("horizon 32", {seed: (f"heldq_thesis_h32/seed{seed}.json",) for seed in (0, 1)}),
            ("horizon 64, half the episodes opened by a commitment", THESIS_OPEN_MARGINS),
            ("horizon 64, the IMU detector's pain", THESIS_IMU_MARGINS),
            ("horizon 64, random shifts of up to 4 pixels", THESIS_SHIFT_MARGINS),
            ("horizon 64, four frames 100 ms apart", THESIS_STACK_MARGINS),
        ),
        "rl_thesis_validation_1m/evaluation.json",
    ),
    "dqn-validation": learners_on_validation(
        (
            *(("thesis", "DQN, n-step 3", "dqn_cnn", seed, f"dqn_thesis/dqn_seed{seed}") for seed in (0, 1, 2)),
            ("thesis", "DQN, n-step 8", "dqn_cnn", 0, "dqn_thesis/dqn_n8_seed0"),
            ("thesis", "QRDQN (25 quantiles), n-step 3", "qrdqn_cnn", 0, "dqn_thesis/qrdqn_seed0"),
            ("tracking", "DQN, n-step 3, 600,000 env steps", "dqn_cnn", 0, "dqn_thesis/tracking_dqn_seed0"),
        )
    ),
    "heldq-thesis-stop-seeds": seeds_table(
        "rl_blind_thesis/evaluation.json", THESIS_STOP_GRADED, THESIS_STOP_MARGINS, "heldq_cnn_stop_h64", "thesis"
    ),
    "heldq-tracking-seeds": seeds_table(HELDQ_TRACKING_SEEDS[0][1], HELDQ_TRACKING_SEEDS, HELDQ_TRACKING_MARGINS),
    "heldq-validation": heldq_validation(
        (
            (
                "thesis",
                "600,000",
                ("heldq_validation/thesis_600k_margins.json",),
                "rl_thesis_validation_1m/evaluation.json",
            ),
            (
                "thesis",
                "1,000,000",
                ("heldq_validation/thesis_1m_margins.json",),
                "rl_thesis_validation_1m/evaluation.json",
            ),
            (
                "tracking",
                "600,000",
                ("heldq_validation/tracking_600k_margins.json", "heldq_validation/tracking_600k_margins_wide.json"),
                "heldq_validation/tracking_600k/evaluation.json",
            ),
            *(
                (
                    f"tracking, training seed {seed}",
                    "600,000",
                    HELDQ_TRACKING_MARGINS[seed],
                    "heldq_validation/tracking_600k/evaluation.json",
                )
                for seed in range(1, 5)
            ),
            (
                "tracking",
                "600,000 + 200,000 policy iteration",
                ("heldq_validation/tracking_policy_iteration_margins.json",),
                "heldq_validation/tracking_600k/evaluation.json",
            ),
        )
    ),
    "heldq-rounds": heldq_rounds(
        (
            ("thesis", "heldq_validation/thesis_progress.csv", 1),
            ("tracking", "heldq_validation/tracking_progress.csv", 1),
            ("tracking, policy iteration", "heldq_validation/tracking_policy_iteration_progress.csv", 7),
        )
    ),
    "detection-beliefs": detection_beliefs,
    "anticipation-speed": anticipation_speed,
    "cell-speed": cell_speed,
}


def render(page: str) -> str:
    def block(match: re.Match) -> str:
        name = match.group("name")
        if name not in TABLES:
            raise SystemExit(f"no table {name!r}; the tables are {', '.join(TABLES)}")
        return f"{match.group(1)}{TABLES[name]()}\n{match.group(4)}"

    return BLOCK.sub(block, page)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a generated table is stale")
    args = parser.parse_args()
    stale = []
    for path in sorted((ROOT / "docs").glob("*.md")):
        page = path.read_text()
        rendered = render(page)
        if rendered != page:
            stale.append(str(path.relative_to(ROOT)))
            if not args.check:
                path.write_text(rendered)
    if args.check and stale:
        print(f"stale generated tables in {', '.join(stale)}: run python benchmarks/docs_tables.py", file=sys.stderr)
        sys.exit(1)
    print(f"{'stale' if args.check else 'rewrote'}: {', '.join(stale) or 'none'}")


if __name__ == "__main__":
    main()
