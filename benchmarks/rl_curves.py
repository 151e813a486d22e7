"""Training curves (episode pain return against env steps) of learner run directories in one figure.

    python benchmarks/rl_curves.py LABEL=RUN_DIR [LABEL=RUN_DIR ...] --out FIGURE.png

A run directory is a learner's (``learners/<name>`` of ``robopain rl run``), whose
``logs/session_*/progress.csv`` hold its training log.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from robopain.study.rl_report import plot_training_curves


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", metavar="LABEL=RUN_DIR")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    runs = {}
    for item in args.runs:
        label, _, run_dir = item.partition("=")
        runs[label] = Path(run_dir)
    plot_training_curves(runs, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
