"""``robopain sweep``: grids of a study's settings, one trial per point, on Ray Tune or in-process.

A sweep takes a base config of one study - ``run`` (the stage ``until`` of the whole
study, and every stage it depends on) or ``bench-rnn`` (the recurrent-cell sequence
benchmark) - and makes one trial per point of

- ``split``: list-valued keys of the base, one trial per element (e.g. the paper's
  three widths x two activations x three dropouts: its 18 dynamics models), times
- ``grid``: keys and the values each takes (e.g. ``rl.ppo.seed = [0, 1, 2]``).

Each trial runs in ``trials/<id>/`` (``id``: a digest of the trial's settings) and
ends by writing ``result.json``; a trial with one is never run again, and an
interrupted one resumes (its stages are cached like any run's). ``run`` trials
share the work no trial changes: the stages they need whose settings (and those of
the stages they depend on) no trial changes run once in ``base/``, and each trial
starts as a hard-linked copy of it. The rows of every
trial are gathered in ``sweep.csv`` / ``sweep.md`` (``sweep.json``).

Trials run as Ray Tune trials (``executor = "ray"``: a local Ray instance, or the
cluster at ``address``; the sweep directory must then be on storage every node
sees) or one after another in this process (``"sequential"``); ``"auto"`` takes
Ray when it is installed (``pip install 'robopain[ray]'``).

This module knows no study: what a sweep needs of one (its config, how a trial runs,
what it shares) is a :class:`SweptStudy`, one per sweepable study in its own module
(:mod:`robopain.study.sweep_run`, :mod:`robopain.study.sweep_bench`), so that a Ray
worker running a trial imports that study alone.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import torch

from robopain.atomic import write_json_atomic, write_text_atomic
from robopain.config import ConfigError, Profiles, as_json_data, build, set_dotted
from robopain.devices import check_gpu_share
from robopain.parallel import init_ray
from robopain.tables import csv_records, format_cell, markdown_table

SweepExecutor = Literal["auto", "ray", "sequential"]
RETRIES = 2
"""Times Ray Tune reruns a trial that failed (its node died, it ran out of memory) before it
counts as failed; a trial's stages resume from what they had written."""


@dataclass(frozen=True)
class SweepConfig:
    """A sweep: a base config of one study and the settings its trials vary."""

    study: Literal["run", "bench-rnn"] = "run"
    """``run``: the whole study (:class:`robopain.study.run.RunConfig`); ``bench-rnn``: the
    sequence benchmark (:class:`robopain.cells.benchmark.config.RNNBenchConfig`)."""
    profile: str | None = None
    """The base: a profile of the study (run: small, paper; bench-rnn: smoke, paper); None: its defaults."""
    base: tuple[str, ...] = ()
    """``KEY=VALUE`` overrides of the base."""
    split: tuple[str, ...] = ()
    """List-valued keys of the base: one trial per element of each (their product)."""
    grid: Any = None
    """A table ``KEY = [values]``: one trial per value of each (their product, times ``split``'s)."""
    until: str = "report"
    """``run``: the stage each trial is for; it runs that stage and those it depends on."""
    cpus_per_trial: int = 1
    """CPUs Ray gives each trial (torch uses as many threads)."""
    gpus_per_trial: float = 0
    """GPUs Ray gives each trial (a share, 0.25, lets four trials use one GPU; 0: none, and Ray
    hides the GPUs from the trial, whose ``device = "auto"`` trainers then use the CPU)."""
    executor: SweepExecutor = "auto"
    """``auto`` (Ray if installed), ``ray`` or ``sequential``."""
    address: str | None = None
    """Ray cluster address; None starts a local instance."""

    def __post_init__(self) -> None:
        grid = self.grid or {}
        if not isinstance(grid, dict) or any(not isinstance(v, list) or not v for v in grid.values()):
            raise ValueError("grid must be a table of KEY = [value, ...] with at least one value each")
        overlap = set(grid) & set(self.split)
        if overlap:
            raise ValueError(f"{sorted(overlap)} are both in split and in grid; keep each key in one")
        if not grid and not self.split:
            raise ValueError("a sweep needs split keys or a grid (or both)")
        if self.cpus_per_trial < 1:
            raise ValueError(f"cpus_per_trial must be >= 1, got {self.cpus_per_trial}")
        if self.gpus_per_trial:
            check_gpu_share(self.gpus_per_trial, "gpus_per_trial")

    @property
    def trial_resources(self) -> dict[str, float]:
        """What Ray Tune gives each trial."""
        return {"cpu": self.cpus_per_trial, **({"gpu": self.gpus_per_trial} if self.gpus_per_trial else {})}


@dataclass(frozen=True)
class Trial:
    """One point of a sweep: the settings it sets on the base config."""

    settings: dict[str, Any]
    id: str = field(init=False)

    def __post_init__(self) -> None:
        digest = hashlib.sha256(json.dumps(self.settings, sort_keys=True).encode()).hexdigest()
        object.__setattr__(self, "id", digest[:12])

    @property
    def label(self) -> str:
        return " ".join(f"{key}={json.dumps(value)}" for key, value in self.settings.items())


class SweepError(RuntimeError):
    """Trials failed; the finished ones are kept."""


SWEEP_PROFILES = Profiles(
    SweepConfig,
    {"dynamics18": "sweep-dynamics18.toml", "rnn-paper": "sweep-rnn-paper.toml", "rl-ppo": "sweep-rl-ppo.toml"},
)
"""Built-in sweeps (``study/profiles/sweep-*.toml``)."""


def load_sweep_config(profile: str | None, path: str | Path | None, overrides: list[str]) -> SweepConfig:
    """A built-in sweep or a TOML file (not both: a sweep has no defaults), then ``key=value`` overrides."""
    if not profile and not path:
        raise ConfigError(f"give a sweep: --profile {'|'.join(SWEEP_PROFILES.names)} or --config FILE.toml")
    return SWEEP_PROFILES.load(profile, path, overrides)


@dataclass(frozen=True)
class SweptStudy:
    """What a sweep needs of a study: its config, how one trial runs, and what trials share.

    The functions are module-level functions of the study's sweep module, so that Ray
    sends them to its workers by reference.
    """

    name: str
    """The study's name in :attr:`SweepConfig.study`."""
    profiles: Profiles
    """The study's config class and profiles (a sweep's base is one of them, or the defaults)."""
    run_trial: Callable[[SweepConfig, Any, Any, Path, Path], list[dict[str, Any]]]
    """``(sweep, base, config, trial_dir, out_dir) -> rows``: run (or resume) one trial in
    ``trial_dir``; its table rows."""
    prepare: Callable[[SweepConfig, Any, list[Any], Path], None] | None = None
    """``(sweep, base, trial configs, out_dir)``: work the trials share, run once before them."""
    check: Callable[[SweepConfig], None] | None = None
    """Refuses a sweep the study cannot run (raises :class:`ConfigError`), before anything is written."""

    def base_config(self, sweep: SweepConfig) -> Any:
        return self.profiles.load(sweep.profile, None, list(sweep.base))


def _dotted(values: dict[str, Any], key: str) -> Any:
    node: Any = values
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(f"sweep key {key!r} is not a setting of the study")
        node = node[part]
    return node


def trials(sweep: SweepConfig, base: Any) -> list[Trial]:
    """Every trial of the sweep, in grid order."""
    values = as_json_data(base)
    axes: list[list[tuple[str, Any]]] = []
    for key in sweep.split:
        elements = _dotted(values, key)
        if not isinstance(elements, list) or not elements:
            raise ConfigError(f"split key {key!r} must be a non-empty list in the base config, got {elements!r}")
        axes.append([(key, [element]) for element in elements])
    for key, options in (sweep.grid or {}).items():
        _dotted(values, key)
        axes.append([(key, option) for option in options])
    return [Trial(dict(point)) for point in itertools.product(*axes)]


def trial_config(trial: Trial, base: Any) -> Any:
    """The base config with the trial's settings (validated like any config)."""
    values = as_json_data(base)
    for key, value in trial.settings.items():
        set_dotted(values, key, value)
    try:
        return build(type(base), values)
    except ConfigError as error:
        raise ConfigError(f"trial {trial.label}: {error}") from error


# --- running one trial ----------------------------------------------------------------------------


def run_trial(
    sweep: SweepConfig, study: SweptStudy, trial: Trial, out_dir: str | Path, threads: int | None = None
) -> dict[str, Any]:
    """Run (or resume) one trial into ``out_dir/trials/<id>``; its ``result.json`` record."""
    if threads:
        torch.set_num_threads(threads)
    out_dir = Path(out_dir)
    trial_dir = out_dir / "trials" / trial.id
    base = study.base_config(sweep)
    start = time.perf_counter()
    rows = study.run_trial(sweep, base, trial_config(trial, base), trial_dir, out_dir)
    record = {"id": trial.id, "settings": trial.settings, "rows": rows, "seconds": time.perf_counter() - start}
    write_json_atomic(trial_dir / "result.json", record)
    return record


def read_json_file(path: Path) -> Any | None:
    """The JSON document at ``path``, or None when there is no such file."""
    return json.loads(path.read_text()) if path.is_file() else None


def finished_trial(out_dir: Path, trial: Trial) -> dict[str, Any] | None:
    record = read_json_file(out_dir / "trials" / trial.id / "result.json")
    return record if record and record.get("settings") == trial.settings else None


# --- the sweep ------------------------------------------------------------------------------------


def resolve_executor(sweep: SweepConfig) -> str:
    if sweep.executor != "auto":
        return sweep.executor
    if sweep.address:
        return "ray"
    try:
        import ray.tune  # noqa: F401
    except ImportError:
        return "sequential"
    return "ray"


def run_sweep(
    sweep: SweepConfig,
    study: SweptStudy,
    out_dir: str | Path,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every unfinished trial of ``sweep`` (a sweep of ``study``), then gather every
    trial's rows; the trial records in grid order."""
    if study.name != sweep.study:
        raise ConfigError(f"this sweep is of the {sweep.study!r} study, not of {study.name!r}")
    out_dir = Path(out_dir)
    base = study.base_config(sweep)
    all_trials = trials(sweep, base)
    if study.check:
        study.check(sweep)
    for trial in all_trials:
        trial_config(trial, base)  # every point valid before anything runs
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out_dir / "sweep_config.json", as_json_data(sweep))
    records = {trial.id: finished_trial(out_dir, trial) for trial in all_trials}
    todo = [trial for trial in all_trials if records[trial.id] is None]
    done = len(all_trials) - len(todo)
    if progress:
        progress(done, len(all_trials), f"{done} finished trials reused")
    if todo and study.prepare:
        study.prepare(sweep, base, [trial_config(trial, base) for trial in todo], out_dir)
    executor = resolve_executor(sweep)
    failures: list[str] = []
    if executor == "sequential":
        for trial in todo:
            try:
                records[trial.id] = run_trial(sweep, study, trial, out_dir)
            except (ValueError, RuntimeError, OSError) as error:  # the next trials still run, as on Ray
                failures.append(f"  {trial.label}: {error}")
            done += 1
            if progress:
                progress(done, len(all_trials), trial.label)
    elif todo:
        failures = _run_on_tune(sweep, study, todo, out_dir)
        records |= {trial.id: finished_trial(out_dir, trial) for trial in todo}
        if progress:
            progress(sum(r is not None for r in records.values()), len(all_trials), "Ray Tune trials done")
    finished = [records[trial.id] for trial in all_trials if records[trial.id] is not None]
    write_tables(finished, list(sweep.split) + list(sweep.grid or {}), out_dir)
    if failures:
        raise SweepError(
            f"{len(failures)} of {len(all_trials)} trials failed (the others are in {out_dir / 'sweep.md'}):\n"
            + "\n".join(failures)
        )
    return finished


def _tune_trial(config: dict[str, Any], study: SweptStudy) -> dict[str, Any]:
    """A Ray Tune trial: ``config["trial"]`` holds the sweep, the trial's settings and the sweep directory."""
    point = config["trial"]
    sweep = build(SweepConfig, point["sweep"])
    record = run_trial(sweep, study, Trial(point["settings"]), point["out_dir"], threads=sweep.cpus_per_trial)
    return {"rows": len(record["rows"]), "seconds": record["seconds"]}


def _run_on_tune(sweep: SweepConfig, study: SweptStudy, todo: list[Trial], out_dir: Path) -> list[str]:
    """The trials as Ray Tune trials; a line per failed trial. ``study`` travels to the
    workers through Ray's object store (its functions by reference: a worker imports that
    study's module and nothing else of robopain's studies)."""
    hint = "pip install 'robopain[ray]' (or --executor sequential)"
    init_ray(sweep.address, hint)
    try:
        from ray import tune
    except ImportError:
        raise RuntimeError(f"sweeps on Ray need Ray Tune: {hint}") from None
    points = [{"settings": t.settings, "sweep": as_json_data(sweep), "out_dir": str(out_dir.resolve())} for t in todo]
    tuner = tune.Tuner(
        tune.with_resources(tune.with_parameters(_tune_trial, study=study), sweep.trial_resources),
        param_space={"trial": tune.grid_search(points)},
        run_config=tune.RunConfig(
            name="tune",
            storage_path=str((out_dir / "ray").resolve()),
            verbose=0,
            failure_config=tune.FailureConfig(max_failures=RETRIES),  # e.g. a node lost mid-trial
        ),
    )
    results = tuner.fit()
    return [f"  {Trial(r.config['trial']['settings']).label}: {r.error}" for r in results if r.error]


def write_tables(records: list[dict[str, Any]], keys: list[str], out_dir: Path) -> None:
    """``sweep.json``, ``sweep.csv`` and ``sweep.md``: a row per trial row, its settings first."""
    rows = [{**{k: json.dumps(record["settings"][k]) for k in keys}, **row} for record in records
            for row in record["rows"]]  # fmt: skip
    columns = list(dict.fromkeys(column for row in rows for column in row))
    write_json_atomic(out_dir / "sweep.json", {"trials": records})
    write_text_atomic(out_dir / "sweep.csv", csv_records(columns, rows))
    cells = ([format_cell(row.get(column, "")) for column in columns] for row in rows)
    lines = [f"# Sweep: {len(records)} trials", "", *markdown_table(columns, cells)]
    write_text_atomic(out_dir / "sweep.md", "\n".join(lines) + "\n")
