"""The reliability campaign: every hostile input and fault the test suite tries, tried more often,
with the outcome of each; the docs' reliability table is rendered from its result file.

    python benchmarks/reliability.py [--kill-points 5] [--examples 200] [--json benchmarks/results/reliability.json]
                                     [--update README.md]

It runs the hostile-input, fault-injection and cluster tests (``tests/hostile``, the report's
browser test) under pytest with ``ROBOPAIN_KILL_POINTS`` kill points per job and Hypothesis'
``--hypothesis-seed`` fixed, reads the JUnit XML and Hypothesis' statistics, and counts, per
row, how many inputs or kills were tried and how many ended as the row's outcome says.
``--update FILE`` replaces the table between ``<!-- reliability:start -->`` and
``<!-- reliability:end -->`` in FILE.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ElementTree
from collections import defaultdict
from pathlib import Path

from markers import replace_between
from robopain.tables import markdown_table

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- reliability:start -->", "<!-- reliability:end -->"
TESTS = ["tests/hostile", "tests/study/test_study.py::test_hostile_file_names_in_a_run_run_no_script_in_its_report"]

#: test (function name, without parameters) -> (what is tried, the outcome when it passes)
ROWS = {
    "test_dodgeball_arguments_are_accepted_or_refused_by_name":
        ("random Dodge Ball constructor arguments (NaN, inf, huge, negative, zero)", "runs, or ValueError naming it"),
    "test_rotating_bar_arguments_are_accepted_or_refused_by_name":
        ("random Rotating Bar constructor arguments", "runs, or ValueError naming it"),
    "test_an_action_steps_or_is_refused_as_an_invalid_action":
        ("random actions (ints, floats, NaN, strings, arrays of any shape)", "steps, or ValueError"),
    "test_a_set_override_is_accepted_or_refused_naming_its_key":
        ("random `--set KEY=VALUE` overrides of `robopain run`", "accepted and runs, or ConfigError naming the key"),
    "test_a_checkpoint_that_would_run_code_is_refused_and_runs_nothing":
        ("a `checkpoint.pt` / `detector.pt` holding a pickle that runs code", "refused, nothing run"),
    "test_an_sb3_model_with_a_hostile_pickle_inside_loads_its_weights_and_runs_nothing":
        ("an SB3 `model.zip` whose `data` holds pickles that run code", "weights loaded, nothing run"),
    "test_a_truncated_model_zip_is_not_finished_and_training_falls_back_to_the_newest_good_checkpoint":
        ("a truncated `model.zip` and a truncated newest checkpoint", "not finished; resumed from the last good one"),
    "test_a_detector_with_a_nan_threshold_or_missing_parts_is_refused":
        ("`detector.pt` with a NaN or zero threshold, unknown settings, no models, a missing key", "clear error"),
    "test_flipped_bytes_in_a_dataset_are_an_error_naming_the_file":
        ("4 KiB of flipped bytes in a dataset chunk of an HDF5 file", "clear error naming the file (checksum)"),
    "test_a_damaged_round_file_is_written_again_and_rounds_of_other_settings_are_refused":
        ("a truncated round file; rounds of other settings in the rounds folder",
         "rewritten, same data; refused, nothing deleted"),
    "test_values_that_used_to_fail_late_are_refused_naming_their_key":
        ("`--set` of inf, NaN, 1e300 and negative seeds where they failed late", "ConfigError naming the key"),
    "test_a_second_command_on_a_locked_output_directory_stops_at_once":
        ("a second command on an output directory in use", "stops at once, clear error"),
    "test_a_video_name_with_folders_is_refused":
        ("`simulate.video_name` with `../`, absolute paths, folders, hidden names", "ConfigError"),
    "test_force_in_a_directory_that_is_not_a_run_directory_deletes_nothing":
        ("`robopain run --force` into a folder that is not a run directory", "refused, nothing deleted"),
    "test_a_standalone_command_refuses_a_folder_of_a_run_directory":
        ("`rl evaluate --out RUN/rl` into a run directory", "refused, the run's results kept"),
    "test_markup_in_an_error_message_prints_as_text":
        ("rich markup (`[/x]`) in a config key", "clear error, printed as text"),
    "test_hostile_policy_names_are_refused":
        ("an HTML `--policy` name", "refused"),
    "test_partial_files_of_a_killed_atomic_write_do_not_change_a_folder_digest":
        ("leftover `.partial` files of a killed write in a stage's folder", "cache key unchanged"),
    "test_an_interrupted_atomic_write_keeps_the_old_file":
        ("an atomic write interrupted mid-way", "old file kept, no temporary left"),
    "test_error_hints_name_commands_that_exist":
        ("every `robopain ...` command named in an error hint", "the command exists"),
    "test_hostile_file_names_in_a_run_run_no_script_in_its_report":
        ("file names with HTML and `javascript:` in a run, a figure linking outside it; the report in Chromium",
         "no script runs, nothing outside embedded"),
    "test_a_job_killed_at_a_random_point_resumes_and_loses_nothing":
        ("SIGKILL at a random point of {job}", "resumed, finished work kept"),
    "test_a_sweep_on_a_two_node_cluster_finishes_after_its_worker_node_is_killed":
        ("the worker node of a two-node Ray cluster killed mid-sweep", "sweep finished, same table as in-process"),
    "test_no_address_means_a_local_ray_instance_even_when_ray_address_is_set":
        ("`RAY_ADDRESS` set to a dead cluster, no `--address`", "local Ray instance used"),
}  # fmt: skip
JOB_NAMES = {"safe_data": "safe-data collection", "videos": "video recording", "dynamics": "dynamics-model training",
             "ppo": "PPO training"}  # fmt: skip


def run_campaign(kill_points: int, examples: int) -> dict:
    """Run the tests; per row: what was tried, how many times, how many ended as expected."""
    with tempfile.TemporaryDirectory() as scratch:
        junit = Path(scratch) / "junit.xml"
        environment = {**os.environ, "ROBOPAIN_KILL_POINTS": str(kill_points), "ROBOPAIN_EXAMPLES": str(examples)}
        command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={junit}",
                   "--hypothesis-show-statistics", "--hypothesis-seed=0", *TESTS]  # fmt: skip
        done = subprocess.run(command, cwd=ROOT, env=environment, capture_output=True, text=True)
        cases = ElementTree.parse(junit).getroot().iter("testcase")
        outcomes = {case.get("name"): not any(child.tag in ("failure", "error") for child in case) for case in cases}
    examples_run = _hypothesis_examples(done.stdout)
    rows: dict[str, dict] = defaultdict(lambda: {"tried": 0, "as expected": 0})
    for name, passed in outcomes.items():
        function, _, parameters = name.partition("[")
        what, outcome = ROWS.get(function, (function.removeprefix("test_").replace("_", " "), "passes"))
        if "{job}" in what:
            job = parameters.rstrip("]").split("-")[0]  # test ids are job-point
            what = what.format(job=JOB_NAMES.get(job, job))
        row = rows[what]
        row["outcome"] = outcome
        tried = examples_run.get(function, 1)
        row["tried"] += tried
        row["as expected"] += tried if passed else 0
    return {"pytest_exit_code": done.returncode, "kill_points": kill_points, "examples": examples,
            "rows": [{"tried for": what, **row} for what, row in rows.items()]}  # fmt: skip


def _hypothesis_examples(printed: str) -> dict[str, int]:
    """Examples each property test ran, from Hypothesis' ``--hypothesis-show-statistics`` text."""
    counts: dict[str, int] = {}
    for block in re.split(r"\n(?=\S*::)", printed):
        header = re.match(r"\S*::(\w+)", block)
        if header:
            runs = re.findall(r"(\d+) passing, (\d+) failing,(?: and)? (\d+) invalid", block)
            if runs:
                counts[header.group(1)] = sum(int(a) + int(b) for a, b, _ in runs)
    return counts


def table(results: dict) -> str:
    lines = [
        f"Generated by `python benchmarks/reliability.py --kill-points {results['kill_points']} "
        f"--examples {results['examples']}` (pytest exit code {results['pytest_exit_code']}).",
        "",
        *markdown_table(
            ("hostile input or fault", "tried", "outcome", "as expected"),
            ((row["tried for"], row["tried"], row["outcome"], row["as expected"]) for row in results["rows"]),
        ),
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kill-points", type=int, default=5, help="SIGKILL points per job (default 5)")
    parser.add_argument("--examples", type=int, default=200, help="Hypothesis examples per property (default 200)")
    parser.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "results" / "reliability.json")
    parser.add_argument("--from-json", action="store_true", help="render the table from --json, run nothing")
    parser.add_argument("--update", type=Path, help="replace the table between the markers in this file")
    args = parser.parse_args()
    if args.from_json:
        results = json.loads(args.json.read_text())
    else:
        results = run_campaign(args.kill_points, args.examples)
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    text = table(results)
    if args.update:
        replace_between(args.update, START, END, text)
    print(text)


if __name__ == "__main__":
    main()
