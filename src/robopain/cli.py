"""The ``robopain`` command.

robopain run [--profile small|paper] [--config FILE] [--out DIR] [--set KEY=VALUE ...] [--force STAGE ...]
robopain report DIR
robopain sweep (--profile dynamics18|rnn-paper|rl-ppo | --config FILE) [--set ...] [--base KEY=VALUE ...]
               [--executor auto|ray|sequential] [--address A] [--out DIR]
robopain sim record [--balls N] [--policy NAME] [--episodes K] [--seed S] [--out FILE]
robopain sim bench [--seconds T] [--rounds R] [--no-peer] [--json FILE]
robopain bench rnn [--profile smoke|paper] [--config FILE] [--set KEY=VALUE ...] [--ray] [--address ADDR]
robopain detect run [--profile default|paper] [--config FILE] [--set KEY=VALUE ...] [--ray] [--address A] [--out DIR]
robopain detect evaluate [--detector FILE] [--simulations N] [--seed S] [--policies P ...]
robopain anticipate run [--profile default|paper|benchmark-launch] [--config FILE] [--set KEY=VALUE ...]
                        [--detector FILE] [--out DIR]
robopain anticipate benchmark [--anticipator FILE] [--steps N] [--threads N] [--json FILE]
robopain rl run [--profile default|paper|blind] [--config FILE] [--set KEY=VALUE ...] [--detector FILE] [--out DIR]
robopain rl evaluate [--profile default|paper|blind] [--config FILE] [--set ...] [--detector FILE] [--out DIR]
                     [--policy NAME=FILE ...]
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from dataclasses import replace
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from robopain.anticipate.anticipator import load_anticipator
from robopain.anticipate.speed import compare_modes, format_comparison
from robopain.atomic import write_json_atomic, write_text_atomic
from robopain.cells.benchmark.config import BENCH_PROFILES
from robopain.cells.benchmark.harness import grid
from robopain.detect.detector import PerturbationDetector
from robopain.sim.arm_policies import make_arm_policy
from robopain.sim.bench import FIGURE_LABELS, format_results, results_json, run_benchmark
from robopain.sim.dodgeball import DodgeBallEnv
from robopain.sim.episodes import summarise
from robopain.sim.policies import make_policy
from robopain.sim.rotating_bar import RotatingBarEnv
from robopain.sim.video import record_video
from robopain.study import detect_report, rl_report
from robopain.study.anticipate import ANTICIPATE_PROFILES, run_anticipate
from robopain.study.anticipate_report import AVOIDANCE_COLUMNS
from robopain.study.bar_detect import BAR_DETECT_PROFILES
from robopain.study.bar_rl import BAR_RL_PROFILES, run_bar_rl
from robopain.study.bench_rnn import run_bench_rnn
from robopain.study.detect import DETECT_PROFILES, grade_saved_detector, run_detect
from robopain.study.report import headline_rows, write_study_report
from robopain.study.rl import RL_PROFILES, run_rl
from robopain.study.run import RUN_PROFILES, STAGE_NAMES, run_study
from robopain.study.stages import standalone_output
from robopain.study.sweep import SWEEP_PROFILES, load_sweep_config, resolve_executor, run_sweep
from robopain.study.sweep_bench import BENCH_SWEEP
from robopain.study.sweep_run import RUN_SWEEP
from robopain.tables import format_cell

console = Console(width=None if sys.stdout.isatty() else 120, markup=False)  # paths and keys print as they are
SWEPT_STUDIES = {study.name: study for study in (RUN_SWEEP, BENCH_SWEEP)}
"""The studies ``robopain sweep`` runs, by :attr:`SweepConfig.study`."""


def _progress() -> Progress:
    return Progress(
        TextColumn("{task.description}", style="bold", markup=False),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )


class _TaskProgress:
    """Adapts ``(task, done, total)`` callbacks to one rich progress bar per task."""

    def __init__(self, progress: Progress) -> None:
        self._progress = progress
        self._tasks: dict[str, int] = {}

    def __call__(self, task: str, done: int, total: int) -> None:
        if task not in self._tasks:
            self._tasks[task] = self._progress.add_task(task, total=total)
        self._progress.update(self._tasks[task], completed=done)


def _table(title: str, columns: tuple[str, ...], rows: list[tuple[str, ...]]) -> Table:
    table = Table(title=title)
    for column in columns:
        table.add_column(column)
    for row in rows:
        table.add_row(*row)
    return table


class _StageProgress:
    """One progress line per stage: its current task's bar and time left, then done or cached."""

    def __init__(self, progress: Progress) -> None:
        self._progress = progress
        self._line: int | None = None
        self._label = ""
        self._task = ""
        self._started = 0.0

    def announce(self, index: int, count: int, stage, event: str) -> None:
        label = f"[{index}/{count}] {stage.name}"
        if event == "cached":
            self._progress.add_task(f"{label}: cached", total=1, completed=1)
        elif event == "start":
            self._label, self._task, self._started = label, "", time.perf_counter()
            self._line = self._progress.add_task(f"{label}: {stage.description}", total=None)
        else:
            seconds = time.perf_counter() - self._started
            self._progress.update(self._line, description=f"{label}: done in {seconds:.0f} s", total=1, completed=1)

    def __call__(self, task: str, done: int, total: int) -> None:
        if self._line is None:
            return
        if task != self._task:
            self._task = task
            self._progress.reset(self._line, total=total, description=f"{self._label}: {task}")
        self._progress.update(self._line, completed=done, total=total)


def run_directory(args: argparse.Namespace) -> Path:
    """``--out``, else runs/default (small), runs/paper, or runs/<config file's stem>."""
    if args.out:
        return args.out
    if args.config:
        return Path("runs") / args.config.stem
    return Path("runs") / ("default" if args.profile == "small" else args.profile)


def cmd_run(args: argparse.Namespace) -> int:
    config = RUN_PROFILES.load(None if args.config else args.profile, args.config, args.set)
    out = run_directory(args)
    start = time.perf_counter()
    with _progress() as progress:
        stages = _StageProgress(progress)
        outcomes = run_study(config, out, stages, tuple(args.force), stages.announce)
    console.print(_table("This run beside the thesis", ("result", "thesis", "this run"), headline_rows(out)))
    ran = sum(outcome.status == "ran" for outcome in outcomes)
    console.print(f"{ran} of {len(outcomes)} stages ran, {len(outcomes) - ran} cached")
    console.print(f"report: {out / 'report.html'} and {out / 'report.md'}")
    console.print(f"run directory: {out}  ({time.perf_counter() - start:.0f} s)")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    sweep = load_sweep_config(None if args.config else args.profile, args.config, args.set)
    sweep = replace(sweep, base=(*sweep.base, *args.base))
    if args.executor or args.address:
        sweep = replace(sweep, executor=args.executor or "ray", address=args.address)
    out = args.out or Path("runs") / f"sweep-{args.profile or args.config.stem}"
    start = time.perf_counter()
    with standalone_output(out), _progress() as progress:
        task = progress.add_task(f"trials ({resolve_executor(sweep)})", total=None)

        def advance(done: int, total: int, _what: str) -> None:
            progress.update(task, completed=done, total=total)

        records = run_sweep(sweep, SWEPT_STUDIES[sweep.study], out, advance)
    console.print((out / "sweep.md").read_text())
    console.print(f"{len(records)} trials: {out / 'sweep.csv'} ({time.perf_counter() - start:.0f} s)")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    markdown, page = write_study_report(args.run_dir, STAGE_NAMES)
    console.print(f"wrote {page} and {markdown}")
    return 0


def _print_detect(result) -> None:
    episodes = result.body.evaluation_episodes
    title = f"Perturbation detection: {episodes} graded against ground truth (FP/FN: trajectories)"
    console.print(_table(title, detect_report.TABLE_COLUMNS, detect_report.table_rows(result.rows)))
    console.print(f"detector handed on: {result.out_dir / 'detector.pt'} ({' '.join(result.selected)})")
    console.print(f"report: {result.out_dir / 'evaluation.md'}, figures in {result.out_dir / 'figures'}")


def detect_overrides(args: argparse.Namespace) -> list[str]:
    """The ``--set`` overrides of ``detect run``, then what ``--ray`` and ``--address`` imply."""
    ray = ["models.executor=ray"] if (args.ray or args.address) else []
    return [*args.set, *ray, *([f"models.address={args.address}"] if args.address else [])]


def cmd_detect_run(args: argparse.Namespace) -> int:
    profile = None if args.config else args.profile
    arm = args.body == "rotating-bar"
    load = BAR_DETECT_PROFILES.load if arm else DETECT_PROFILES.load
    config = load(profile, args.config, detect_overrides(args))
    out = args.out or Path("runs") / f"{'bar-' if arm else ''}detect-{profile or args.config.stem}"
    start = time.perf_counter()
    with standalone_output(out), _progress() as progress:
        result = run_detect(config, out, _TaskProgress(progress))
    _print_detect(result)
    console.print(f"({time.perf_counter() - start:.0f} s)")
    return 0


def cmd_detect_evaluate(args: argparse.Namespace) -> int:
    with _progress() as progress:
        detector, metrics = grade_saved_detector(
            args.detector, args.simulations, args.seed, tuple(args.policies or ()), _TaskProgress(progress)
        )
    row = metrics.as_row()
    console.print(
        _table(
            f"{args.detector}: threshold {detector.threshold:.4g} ({detector.threshold_info.get('method', '?')})",
            tuple(row),
            [tuple(f"{v:.4g}" if isinstance(v, float) else str(v) for v in row.values())],
        )
    )
    for policy, counts in metrics.per_policy.items():
        episodes, hits = counts["trajectories"], counts["hits"]
        console.print(f"{policy}: {episodes} episodes, {hits} hit, FP {counts['FP']}, FN {counts['FN']}")
    if args.json:
        episodes = {"first_seed": args.seed, "simulations": args.simulations, "policies": list(metrics.per_policy)}
        report = {"detector": str(args.detector), "threshold": detector.threshold, "episodes": episodes,
                  "row": row, "per_policy": metrics.per_policy}  # fmt: skip
        write_json_atomic(args.json, report)
        console.print(f"wrote {args.json}")
    return 0


def _print_anticipate(result) -> None:
    summary = result.summary
    rows = []
    for mode, graded in summary["grades"].items():
        test, moving = graded["test"]["ground truth"], graded["moving"]["ground truth"]
        rows.append(
            (mode, f"{100 * test['accuracy']:.2f} %", f"{test['auroc']:.4f}", f"{100 * moving['accuracy']:.2f} %")
        )
    columns = ("anticipator", "test accuracy", "test AUROC", "moving-robot accuracy")
    console.print(_table("Collision anticipation: per-frame, against ground truth", columns, rows))
    avoidance = [tuple(format_cell(r[c]) for c in AVOIDANCE_COLUMNS) for r in summary["avoidance"]]
    console.print(_table("One-ball task: hits", AVOIDANCE_COLUMNS, avoidance))
    benchmark = summary["benchmark"]
    console.print(
        f"inference, one stream: stateful {benchmark['results']['stateful']['steps_per_s']:,.0f} steps/s, "
        f"{benchmark['speed_ratio']:.2f}x the window; peak memory {100 * benchmark['memory_ratio']:.1f} % of it"
    )
    console.print(f"report: {result.out_dir / 'evaluation.md'}, figures in {result.out_dir / 'figures'}")


def cmd_anticipate_run(args: argparse.Namespace) -> int:
    profile = None if args.config else args.profile
    config = ANTICIPATE_PROFILES.load(profile, args.config, args.set)
    out = args.out or Path("runs") / f"anticipate-{profile or args.config.stem}"
    start = time.perf_counter()
    with standalone_output(out), _progress() as progress:
        result = run_anticipate(config, args.detector, out, _TaskProgress(progress))
    _print_anticipate(result)
    console.print(f"({time.perf_counter() - start:.0f} s)")
    return 0


def _print_rl(result) -> None:
    task = result.summary["config"]["task"]["task"]
    title = f"Eight balls ({task} task): hits per simulation"
    console.print(_table(title, rl_report.COLUMNS, rl_report.table_rows(result.summary)))
    console.print(f"report: {result.out_dir / 'evaluation.md'}, figures in {result.out_dir / 'figures'}")


def _rl(args: argparse.Namespace, train: bool) -> int:
    profile = None if args.config else args.profile
    episodes = getattr(args, "episodes", "graded")
    grading = [] if train or episodes == "validation" else ["evaluation.seeds=10", "evaluation.simulations=50"]
    config = RL_PROFILES.load(profile, args.config, [*grading, *args.set])
    out = args.out or Path("runs") / f"rl-{profile or args.config.stem}"
    start = time.perf_counter()
    saved = dict(_name_and_path(item) for item in getattr(args, "policy", []))
    with standalone_output(out), _progress() as progress:
        result = run_rl(
            config, args.detector, out, _TaskProgress(progress), train=train, saved_policies=saved, episodes=episodes
        )
    _print_rl(result)
    console.print(f"({time.perf_counter() - start:.0f} s)")
    return 0


def _name_and_path(item: str) -> tuple[str, Path]:
    name, sep, path = item.partition("=")
    if not sep or not name or not path:
        raise ValueError(f"--policy takes NAME=FILE (an SB3 .zip or a checkpoint.pt), got {item!r}")
    if not re.fullmatch(r"[A-Za-z0-9_.+-]{1,64}", name):
        raise ValueError(
            f"--policy name {name!r} must be 1-64 letters, digits or _ . + - (it names the policy in tables and files)"
        )
    return name, Path(path)


def cmd_rl_run(args: argparse.Namespace) -> int:
    return _rl(args, train=True)


def cmd_rl_evaluate(args: argparse.Namespace) -> int:
    return _rl(args, train=False)


def cmd_rl_bar(args: argparse.Namespace) -> int:
    config = BAR_RL_PROFILES.load(None if args.config else args.profile, args.config, args.set)
    if not args.detector.is_file():
        raise FileNotFoundError(
            f"detector {args.detector} not found; calibrate one on the arm first "
            "(robopain detect run --body rotating-bar)"
        )
    detector = PerturbationDetector.load(args.detector)
    out = args.out or Path("runs") / "rl-bar"
    start = time.perf_counter()
    with standalone_output(out), _progress() as progress:
        result = run_bar_rl(config, detector, out, _TaskProgress(progress))
    console.print((out / "evaluation.md").read_text())
    console.print(f"report: {result.out_dir / 'evaluation.md'} ({time.perf_counter() - start:.0f} s)")
    return 0


def cmd_anticipate_benchmark(args: argparse.Namespace) -> int:
    model = load_anticipator(args.anticipator)[0] if args.anticipator else None
    report = compare_modes(model=model, window=model.window if model else 5, steps=args.steps, threads=args.threads)
    console.print(format_comparison(report))
    if args.json:
        write_json_atomic(args.json, report)
        console.print(f"wrote {args.json}")
    return 0


def cmd_sim_record(args: argparse.Namespace) -> int:
    view = {"image_size": args.image_size, "render_mode": "rgb_array", "render_size": (256, 384)}
    if args.env == "rotating-bar":
        env = RotatingBarEnv(args.arms, task=args.task, **view)
        policy, strikers, noun = make_arm_policy(args.policy, env), args.arms, "strikes"
    else:
        policy = make_policy(args.policy)
        env, strikers, noun = DodgeBallEnv(args.balls, **view), args.balls, "hits"
    seeds = list(range(args.seed, args.seed + args.episodes))
    with _progress() as progress:
        task = progress.add_task(f"recording {args.out}", total=len(seeds))
        results = record_video(
            env, policy, seeds, args.out, args.policy, lambda done: progress.update(task, completed=done)
        )
    env.close()
    summary = summarise(results, strikers)
    struck = "of arms struck" if args.env == "rotating-bar" else "of balls hit the robot"
    console.print(
        f"wrote {args.out}: {len(results)} episodes, {summary.mean_hits:.2f} {noun}/episode, "
        f"{summary.ball_hit_rate:.0%} {struck}"
    )
    return 0


def cmd_sim_bench(args: argparse.Namespace) -> int:
    console.print(f"measuring ({args.rounds} rounds of ~{args.seconds:g} s per figure) ...")

    def measured(name: str, value: float) -> None:
        console.print(f"  {FIGURE_LABELS.get(name, name)}: {value:,.0f}")

    results = run_benchmark(args.seconds, args.rounds, args.seed, peer=not args.no_peer, progress=measured)
    console.print(_table("robopain sim bench (medians over rounds)", ("figure", "value"), format_results(results)))
    if args.json:
        write_text_atomic(args.json, results_json(results))
        console.print(f"wrote {args.json}")
    return 0


def cmd_bench_rnn(args: argparse.Namespace) -> int:
    profile = None if args.config else args.profile
    config = BENCH_PROFILES.load(profile, args.config, args.set)
    out = args.out or Path("runs") / f"bench-rnn-{profile or args.config.stem}"
    executor = "ray" if (args.ray or args.address) else "sequential"
    start = time.perf_counter()
    with standalone_output(out), _progress() as progress:
        task = progress.add_task(f"cells x tasks x seeds ({executor})", total=len(grid(config)))
        result = run_bench_rnn(
            config, out, executor, args.address, lambda done, _total, _what: progress.update(task, completed=done)
        )
    columns = tuple(dict.fromkeys(key for row in result.rows for key in row))
    rows = [tuple(row.get(c, "") for c in columns) for row in result.rows]
    console.print(_table("final epoch, mean ± s.d. over seeds", columns, rows))
    console.print(
        f"{out}: results.md, results.csv, {len(result.figures)} figures ({time.perf_counter() - start:.0f} s)"
    )
    return 0


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _add_profile_arguments(
    parser,
    default_profile: str,
    example: str,
    out_prefix: str,
    ray_help: str | None = None,
    others: str = "paper (the thesis protocol)",
) -> None:
    """--profile/--config/--set/--out (and --ray, given its help) of a configured command;
    ``others`` describes the profiles besides the default."""
    parser.add_argument("--profile", default=default_profile, help=f"{default_profile} (minutes) or {others}")
    parser.add_argument("--config", type=Path, help="a TOML config instead of a profile")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=f"override, e.g. {example}")
    parser.add_argument("--out", type=Path, help=f"output directory (default runs/{out_prefix}-PROFILE)")
    if ray_help:
        parser.add_argument("--ray", action="store_true", help=ray_help)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="robopain", description="Learned robotic pain: benchmarks and experiments.")
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="run the whole study, stage by stage (small embedded default)")
    run.add_argument(
        "--profile", choices=RUN_PROFILES.names, default="small", help="small (minutes, default) or paper (CPU-days)"
    )
    run.add_argument("--config", type=Path, help="TOML file with the run configuration (instead of a profile)")
    run.add_argument(
        "--out", type=Path, help="run directory (default runs/default, runs/paper or runs/<config file's name>)"
    )
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value, e.g. simulate.episodes=5",
    )
    run.add_argument(
        "--force",
        action="append",
        default=[],
        metavar="STAGE",
        help=f"redo this stage and the stages that depend on it ({', '.join(STAGE_NAMES)})",
    )
    run.set_defaults(handler=cmd_run)

    sweep = commands.add_parser("sweep", help="a grid of a study's settings, one trial per point, on Ray Tune")
    sweep.add_argument("--profile", choices=SWEEP_PROFILES.names, help="a built-in sweep")
    sweep.add_argument("--config", type=Path, help="a sweep TOML file (study, profile, base, split, grid, until)")
    sweep.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override, e.g. until=dynamics")
    sweep.add_argument(
        "--base", action="append", default=[], metavar="KEY=VALUE", help="override the base config of every trial"
    )
    sweep.add_argument(
        "--executor", choices=("auto", "ray", "sequential"), help="auto (default): Ray Tune if installed"
    )
    sweep.add_argument("--address", help="run the trials on this Ray cluster (implies --executor ray)")
    sweep.add_argument("--out", type=Path, help="sweep directory (default runs/sweep-NAME)")
    sweep.set_defaults(handler=cmd_sweep)

    report = commands.add_parser("report", help="rebuild report.html and report.md of a run directory")
    report.add_argument("run_dir", type=Path, metavar="DIR", help="a run directory of robopain run")
    report.set_defaults(handler=cmd_report)

    sim = commands.add_parser("sim", help="the MuJoCo benchmarks")
    sim_commands = sim.add_subparsers(dest="sim_command", required=True)

    record = sim_commands.add_parser("record", help="write a video of episodes of either benchmark (MP4 or GIF)")
    record.add_argument("--env", choices=("dodgeball", "rotating-bar"), default="dodgeball")
    record.add_argument("--balls", type=_non_negative_int, default=8, help="Dodge Ball: number of balls (default 8)")
    record.add_argument("--arms", type=int, choices=(1, 2), default=1, help="Rotating Bar: number of arms")
    record.add_argument("--task", choices=("fixed", "sequence", "moving"), default="fixed", help="Rotating Bar task")
    record.add_argument(
        "--policy",
        default="random",
        help="Dodge Ball: stationary, random or an action 0-4; Rotating Bar: stationary, random or reach",
    )
    record.add_argument("--episodes", type=_positive_int, default=3)
    record.add_argument("--seed", type=int, default=0)
    record.add_argument("--image-size", type=_positive_int, default=64, help="camera resolution (pixels)")
    record.add_argument("--out", type=Path, default=Path("episodes.mp4"), help="output .mp4 or .gif")
    record.set_defaults(handler=cmd_sim_record)

    bench = sim_commands.add_parser("bench", help="print simulation speed and memory figures")
    bench.add_argument("--seconds", type=float, default=2.0, help="time per figure per round (default 2)")
    bench.add_argument("--rounds", type=_positive_int, default=3)
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--no-peer", action="store_true", help="skip Gymnasium's Hopper-v5 peer")
    bench.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    bench.set_defaults(handler=cmd_sim_bench)

    bench_group = commands.add_parser("bench", help="the recurrent-cell sequence benchmark (thesis chapter 2)")
    bench_commands = bench_group.add_subparsers(dest="bench_command", required=True)
    rnn = bench_commands.add_parser("rnn", help="train the grid of cells x tasks x seeds; table and figures")
    _add_profile_arguments(rnn, "smoke", "seeds=3", "bench-rnn", "run the grid on a local Ray instance")
    rnn.add_argument("--address", help="run the grid on this Ray cluster (implies --ray)")
    rnn.set_defaults(handler=cmd_bench_rnn)

    detect = commands.add_parser("detect", help="self-supervised perturbation detection (thesis chapter 3)")
    detect_commands = detect.add_subparsers(dest="detect_command", required=True)
    detect_run = detect_commands.add_parser("run", help="collect safe data, train, calibrate and evaluate detectors")
    _add_profile_arguments(
        detect_run, "default", "models.ensemble=5", "detect", "train the models on Ray (models.executor=ray)"
    )
    detect_run.add_argument("--address", help="train the models on this Ray cluster (implies --ray)")
    detect_run.add_argument(
        "--body",
        choices=("dodgeball", "rotating-bar"),
        default="dodgeball",
        help="the robot: Dodge Ball's wheeled robot (one ball) or the Rotating Bar's arm (the bar turning)",
    )
    detect_run.set_defaults(handler=cmd_detect_run)
    evaluate = detect_commands.add_parser(
        "evaluate", help="grade a saved detector on fresh episodes of its body (one ball, or the bar turning)"
    )
    evaluate.add_argument("--detector", type=Path, default=Path("runs/default/detect/detector.pt"))
    evaluate.add_argument("--simulations", type=_positive_int, default=150, help="episodes per policy (default 150)")
    evaluate.add_argument("--seed", type=int, default=20_000, help="seed of the first episode (default 20000)")
    evaluate.add_argument(
        "--policies",
        nargs="+",
        help="Dodge Ball: stationary random (default) or 0-4; the arm: random reach (default) or stationary",
    )
    evaluate.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    evaluate.set_defaults(handler=cmd_detect_evaluate)

    anticipate = commands.add_parser("anticipate", help="stateful collision anticipation (thesis chapter 4)")
    anticipate_commands = anticipate.add_subparsers(dest="anticipate_command", required=True)
    anticipate_run = anticipate_commands.add_parser(
        "run", help="record detector-labelled videos, train the anticipators, evaluate them and the one-ball task"
    )
    _add_profile_arguments(
        anticipate_run,
        "default",
        "train.epochs=20",
        "anticipate",
        others=(
            "paper (the thesis protocol) or benchmark-launch (the Dodge Ball benchmark's own ball launch) "
            "or fear-thesis / fear-tracking (an eight-ball task's fear signal: moving robot, hit within 0.5 s)"
        ),
    )
    anticipate_run.add_argument(
        "--detector", type=Path, default=Path("runs/default/detect/detector.pt"), help="the labelling detector"
    )
    anticipate_run.set_defaults(handler=cmd_anticipate_run)
    benchmark = anticipate_commands.add_parser(
        "benchmark", help="inference speed and peak memory, stateful against the sliding window"
    )
    benchmark.add_argument("--anticipator", type=Path, help="a trained anticipator (default: fresh weights)")
    benchmark.add_argument("--steps", type=_positive_int, default=1000, help="frames per mode (default 1000)")
    benchmark.add_argument("--threads", type=_positive_int, default=1, help="torch threads (default 1)")
    benchmark.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    benchmark.set_defaults(handler=cmd_anticipate_benchmark)

    rl = commands.add_parser("rl", help="intrinsic-reward reinforcement learning on eight balls (thesis chapter 5)")
    rl_commands = rl.add_subparsers(dest="rl_command", required=True)
    rl_run = rl_commands.add_parser("run", help="train the learners on the pain reward and grade them")
    rl_evaluate = rl_commands.add_parser(
        "evaluate",
        help="grade learners trained before (same settings and --out) with the baselines and the oracle, "
        "10 seeds x 50 simulations unless --set says otherwise",
    )
    for command, handler in ((rl_run, cmd_rl_run), (rl_evaluate, cmd_rl_evaluate)):
        others = (
            "paper (the thesis protocol), blind (the blind recipe of the refined task), fear-thesis "
            "(the camera learner on the thesis task with the anticipator's fear) or heldq-thesis / "
            "heldq-tracking (held-action Q on that task) or dqn-thesis (DQN with n-step returns on the thesis task; "
            "see the docs)"
        )
        _add_profile_arguments(command, "default", "ppo.env_steps=200000", "rl", others=others)
        command.add_argument(
            "--detector", type=Path, default=Path("runs/default/detect/detector.pt"), help="the rewarding detector"
        )
        command.set_defaults(handler=handler)
    rl_evaluate.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="NAME=FILE",
        help="also grade a saved policy (SB3 .zip or policy-gradient checkpoint.pt); with --set learners=[] alone",
    )
    rl_evaluate.add_argument(
        "--episodes",
        choices=("graded", "validation"),
        default="graded",
        help="graded (evaluation.*, 10 x 50 from seed 40000 unless --set says otherwise) or validation "
        "(validation.*, 4 x 50 from seed 60000: where recipes, checkpoints and settings are chosen)",
    )
    rl_bar = rl_commands.add_parser(
        "bar", help="Rotating Bar: PPO on the task reward against task reward + pain; strikes and success"
    )
    _add_profile_arguments(rl_bar, "default", "ppo.env_steps=300000", "rl-bar")
    rl_bar.add_argument(
        "--detector",
        type=Path,
        default=Path("runs/bar-detect-default/detector.pt"),
        help="the arm's detector (robopain detect run --body rotating-bar)",
    )
    rl_bar.set_defaults(handler=cmd_rl_bar)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except (ValueError, OSError, RuntimeError) as error:  # ConfigError, StageError, data and checkpoint errors
        console.print("error:", str(error) or type(error).__name__, style="bold red")
        return 2
    except KeyboardInterrupt:
        console.print(
            "interrupted: finished files are kept, partial files were not renamed into place; the same command resumes",
            style="yellow",
        )
        return 130


if __name__ == "__main__":
    sys.exit(main())
