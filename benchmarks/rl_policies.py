"""Keep graded eight-ball policies in the repository, with a manifest anyone can grade them from.

    python benchmarks/rl_policies.py add --task thesis --learner ppo_cnn_fear --training-seed 0 \\
        --from runs/rl-fear-thesis-s0/learners/ppo_cnn
    python benchmarks/rl_policies.py set-margin --task tracking --learner heldq_cnn --training-seed 4 \\
        --switch-margin 0.45
    python benchmarks/rl_policies.py act-as --task tracking --learner heldq_cnn --training-seed 2 \\
        --as heldq_cnn_full_speeds --switch-margin 0.45 --policy-actions 0 4 [--decide-every 2]
    python benchmarks/rl_policies.py check

``add`` copies a trained learner's policy into the repository, the optimiser's state (needed only
to resume training) left out: a PPO or DQN learner's ``model.zip`` and ``ppo_config.json`` or
``dqn_config.json``, or a
held-action Q learner's ``checkpoint.pt`` as ``policy.pt``; and its ``learner.json`` (the
settings it was trained with: task, body, reward). They go into
``benchmarks/results/rl_policies/<task>/<learner>/seed<k>/`` and records it in
``benchmarks/results/rl_policies.json``, a list of ``{"task", "learner", "training_seed",
"path"}``. Each path is gradable with ``robopain rl evaluate --set task.task=TASK --set
"learners=[]" --policy NAME=PATH``. ``check`` loads every listed policy as that command would
and fails on one that is missing, over 5 MB or does not load. ``set-margin`` changes the switch
margin a kept held-action Q policy acts with (to the one chosen on its own validation episodes),
its network untouched. ``act-as`` keeps a kept held-action Q policy a second time under another
learner name, acting with another margin and choosing among fewer actions
(``heldq.policy_actions``), its network the same.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import zipfile
from dataclasses import replace
from pathlib import Path

import torch

from robopain.config import as_json_data, build
from robopain.rl.held_q import HeldQConfig, heldq_finished, read_heldq_checkpoint
from robopain.rl.sb3_runs import OPTIMIZER_ENTRY
from robopain.study.rl import SB3_LEARNERS

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = ROOT / "benchmarks" / "results" / "rl_policies.json"
FOLDER = ROOT / "benchmarks" / "results" / "rl_policies"
MAX_BYTES = 5 * 1024 * 1024
SB3_FILES = tuple(("model.zip", settings) for settings in SB3_LEARNERS)
"""A PPO or a DQN learner's files: its model and the settings it was graded with."""
HELDQ_FILES = ("checkpoint.pt",)


def read_manifest() -> list[dict]:
    return json.loads(MANIFEST.read_text()) if MANIFEST.is_file() else []


def add(task: str, learner: str, training_seed: int, source: Path, switch_margin: float | None = None) -> Path:
    """Copy the learner in ``source`` into the kept policies and list it in the manifest;
    ``switch_margin`` (held-action Q only) is the margin it acts with, chosen on validation
    episodes (``benchmarks/heldq_margins.py``; None: the one it trained with)."""
    kinds = [files for files in (*SB3_FILES, HELDQ_FILES) if all((source / name).is_file() for name in files)]
    if len(kinds) != 1 or not (source / "learner.json").is_file():
        raise FileNotFoundError(
            f"{source} holds no finished learner: it needs learner.json and one of model.zip with "
            f"{' or '.join(SB3_LEARNERS)} (PPO, DQN) or {HELDQ_FILES[0]} (held-action Q)"
        )
    recorded = json.loads((source / "learner.json").read_text())["task"]["task"]
    if recorded != task:
        raise ValueError(f"{source} was trained on the {recorded!r} task, not {task!r}")
    target = FOLDER / task / learner / f"seed{training_seed}"
    target.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source / "learner.json", target / "learner.json")
    if switch_margin is not None and kinds[0] != HELDQ_FILES:
        raise ValueError("--switch-margin applies to held-action Q learners only")
    if kinds[0] == HELDQ_FILES:
        policy = _keep_heldq(source, target, switch_margin)
    else:
        policy = _keep_sb3(source, target, kinds[0][1])
    if policy.stat().st_size > MAX_BYTES:
        raise ValueError(f"{policy} is over 5 MB: too large to keep in the repository")
    _list(task, learner, training_seed, policy)
    return target


def _list(task: str, learner: str, training_seed: int, policy: Path) -> None:
    """Record the kept ``policy`` in the manifest (replacing an entry of the same key)."""
    entry = {"task": task, "learner": learner, "training_seed": training_seed,
             "path": str(policy.relative_to(ROOT))}  # fmt: skip
    entries = [
        e for e in read_manifest() if (e["task"], e["learner"], e["training_seed"]) != (task, learner, training_seed)
    ]
    entries.append(entry)
    entries.sort(key=lambda e: (e["task"], e["learner"], e["training_seed"]))
    MANIFEST.write_text(json.dumps(entries, indent=2) + "\n")


def _keep_sb3(source: Path, target: Path, settings: str) -> Path:
    shutil.copyfile(source / settings, target / settings)
    with zipfile.ZipFile(source / "model.zip") as full, zipfile.ZipFile(target / "model.zip", "w") as kept:
        for member in full.infolist():  # the policy only: the optimiser's state is for resuming training
            if member.filename != OPTIMIZER_ENTRY:
                kept.writestr(member.filename, full.read(member), zipfile.ZIP_DEFLATED)
    return target / "model.zip"


def _keep_heldq(source: Path, target: Path, switch_margin: float | None) -> Path:
    saved = read_heldq_checkpoint(source / "checkpoint.pt")
    trained = build(HeldQConfig, saved["heldq"])
    if not heldq_finished(trained, source):
        raise ValueError(f"{source / 'checkpoint.pt'} has not finished its rounds: finish training first")
    acting = trained if switch_margin is None else replace(trained, switch_margin=switch_margin)
    policy = {"heldq": as_json_data(acting), "network": saved["network"], "counters": saved["counters"]}
    torch.save(policy, target / "policy.pt")
    return target / "policy.pt"


def _kept_heldq(task: str, learner: str, training_seed: int) -> Path:
    listed = [
        e for e in read_manifest() if (e["task"], e["learner"], e["training_seed"]) == (task, learner, training_seed)
    ]
    if not listed or not listed[0]["path"].endswith("policy.pt"):
        raise ValueError(f"no kept held-action Q policy for task {task!r}, learner {learner!r}, seed {training_seed}")
    return ROOT / listed[0]["path"]


def act_as(
    task: str,
    learner: str,
    training_seed: int,
    name: str,
    switch_margin: float,
    policy_actions: tuple[int, ...],
    decide_every: int | None = None,
) -> Path:
    """Keep the kept held-action Q policy ``(task, learner, training_seed)`` a second time, as
    learner ``name``, acting with ``switch_margin``, choosing among ``policy_actions`` and, where
    given, deciding every ``decide_every`` control steps (``heldq.action_repeat``; all chosen on
    validation episodes); the network is the same."""
    source = _kept_heldq(task, learner, training_seed)
    if name == learner:
        raise ValueError("act-as keeps a second policy: give it another learner name")
    saved = read_heldq_checkpoint(source)
    acting = replace(build(HeldQConfig, saved["heldq"]), switch_margin=switch_margin, policy_actions=policy_actions)
    if decide_every is not None:
        acting = replace(acting, action_repeat=decide_every)
    target = FOLDER / task / name / f"seed{training_seed}"
    target.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source.parent / "learner.json", target / "learner.json")
    torch.save({**saved, "heldq": as_json_data(acting)}, target / "policy.pt")
    _list(task, name, training_seed, target / "policy.pt")
    return target / "policy.pt"


def set_margin(task: str, learner: str, training_seed: int, switch_margin: float) -> Path:
    """Make the kept held-action Q policy ``(task, learner, training_seed)`` act with ``switch_margin``."""
    path = _kept_heldq(task, learner, training_seed)
    saved = read_heldq_checkpoint(path)
    acting = replace(build(HeldQConfig, saved["heldq"]), switch_margin=switch_margin)
    torch.save({**saved, "heldq": as_json_data(acting)}, path)
    return path


def check() -> list[str]:
    """Problems with the kept policies (empty: every one loads as ``robopain rl evaluate`` loads it)."""
    from robopain.bodies import DodgeBallBody
    from robopain.rl.tasks import TaskConfig
    from robopain.study.rl import RLConfig, load_agent

    problems = []
    for entry in read_manifest():
        path = ROOT / entry["path"]
        if not path.is_file():
            problems.append(f"{entry['path']}: missing")
            continue
        if path.stat().st_size > MAX_BYTES:
            problems.append(f"{entry['path']}: over 5 MB")
        body = DodgeBallBody(**json.loads((path.parent / "learner.json").read_text())["body"])
        try:
            load_agent(entry["learner"], path, RLConfig(task=TaskConfig(task=entry["task"])), body)
        except (ValueError, OSError) as error:
            problems.append(f"{entry['path']}: {error}")
    return problems


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    adding = commands.add_parser("add", help="keep a trained learner and list it in the manifest")
    adding.add_argument("--task", required=True, choices=("thesis", "tracking"))
    adding.add_argument("--learner", required=True, help="the name it is graded under, e.g. ppo_cnn_fear")
    adding.add_argument("--training-seed", type=int, required=True)
    adding.add_argument("--from", dest="source", type=Path, required=True, help="the learner's folder")
    adding.add_argument("--switch-margin", type=float, help="held-action Q: the margin chosen on validation episodes")
    margin = commands.add_parser("set-margin", help="change the switch margin a kept held-action Q policy acts with")
    margin.add_argument("--task", required=True, choices=("thesis", "tracking"))
    margin.add_argument("--learner", required=True)
    margin.add_argument("--training-seed", type=int, required=True)
    margin.add_argument("--switch-margin", type=float, required=True, help="the margin chosen on validation episodes")
    acting = commands.add_parser("act-as", help="keep a kept held-action Q policy again, acting otherwise")
    acting.add_argument("--task", required=True, choices=("thesis", "tracking"))
    acting.add_argument("--learner", required=True, help="the kept policy's learner name")
    acting.add_argument("--training-seed", type=int, required=True)
    acting.add_argument("--as", dest="name", required=True, help="the new learner name, e.g. heldq_cnn_full_speeds")
    acting.add_argument("--switch-margin", type=float, required=True, help="the margin chosen on validation episodes")
    acting.add_argument("--policy-actions", type=int, nargs="+", required=True, help="the actions it chooses among")
    acting.add_argument("--decide-every", type=int, help="control steps per decision (default: as trained)")
    commands.add_parser("check", help="load every kept policy")
    args = parser.parse_args()
    if args.command == "add":
        print(f"kept {add(args.task, args.learner, args.training_seed, args.source, args.switch_margin)}")
        return
    if args.command == "set-margin":
        path = set_margin(args.task, args.learner, args.training_seed, args.switch_margin)
        print(f"{path} acts with switch margin {args.switch_margin:g}")
        return
    if args.command == "act-as":
        path = act_as(
            args.task, args.learner, args.training_seed, args.name, args.switch_margin, tuple(args.policy_actions),
            args.decide_every,
        )  # fmt: skip
        print(f"kept {path}: margin {args.switch_margin:g}, actions {args.policy_actions}")
        return
    problems = check()
    print("\n".join(problems) or f"{len(read_manifest())} policies load")
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
