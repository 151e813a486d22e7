"""How often held-action Q's training samples hurt, by where the robot is and what it holds.

    python benchmarks/heldq_labels.py --samples NAME=runs/.../learners/heldq_cnn/samples.npz [...] [--json FILE]

Reads each run's ``samples.npz`` (only the state, action and label arrays; the frames are not
loaded) and gives the fraction of samples labelled "hurt within the horizon" among those that
hold a full-speed action into the nearer end wall from beyond ``--wall`` metres of the lane's
centre, those that hold full speed away from it there, and those in the lane's middle
(within 0.6 m) at full and at half speed. A pain learner's labels come from the detector, a
ground-truth learner's from the simulator's ball hits: where the two differ, the rewards
teach different things.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from robopain.atomic import write_json_atomic
from robopain.tables import markdown_table

FULL_RIGHT, HALF_RIGHT, HALF_LEFT, FULL_LEFT = 0, 1, 3, 4  # DodgeBallEnv's actions; + x is right
MIDDLE = 0.6  # m


def label_rates(path: Path, wall: float) -> dict[str, float | int]:
    with np.load(path) as samples:
        x, action, hurt = samples["state"][:, 0], samples["action"], samples["hurt"]
    right, left = x > wall, x < -wall
    groups = {
        "into the wall": (right & (action == FULL_RIGHT)) | (left & (action == FULL_LEFT)),
        "away from the wall": (right & (action == FULL_LEFT)) | (left & (action == FULL_RIGHT)),
        "middle, full speed": (np.abs(x) < MIDDLE) & np.isin(action, (FULL_RIGHT, FULL_LEFT)),
        "middle, half speed": (np.abs(x) < MIDDLE) & np.isin(action, (HALF_RIGHT, HALF_LEFT)),
    }
    rates: dict[str, float | int] = {"samples": len(hurt), "hurt": float(hurt.mean())}
    for name, chosen in groups.items():
        rates[name] = float(hurt[chosen].mean()) if chosen.any() else float("nan")
        rates[f"{name} samples"] = int(chosen.sum())
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", action="append", required=True, metavar="NAME=FILE",
                        help="a run's samples.npz, under a name (repeat for several runs)")  # fmt: skip
    parser.add_argument("--wall", type=float, default=1.2, help="metres from the lane's centre (the weave's turn)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    runs = {}
    for entry in args.samples:
        name, sep, file = entry.partition("=")
        if not sep or not Path(file).is_file():
            parser.error(f"--samples takes NAME=FILE with an existing samples.npz, got {entry!r}")
        runs[name] = {"samples_file": file, **label_rates(Path(file), args.wall)}
    groups = ("into the wall", "away from the wall", "middle, full speed", "middle, half speed")
    rows = [(name, f"{r['samples']:,}", f"{r['hurt']:.2f}", *(f"{r[g]:.2f} ({r[g + ' samples']:,})" for g in groups))
            for name, r in runs.items()]  # fmt: skip
    print("\n".join(markdown_table(("run", "samples", "hurt, all", *groups), rows)))
    if args.json:
        write_json_atomic(args.json, {"wall_m": args.wall, "middle_m": MIDDLE, "runs": runs})


if __name__ == "__main__":
    main()
