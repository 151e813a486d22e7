"""Inference speed and peak memory of the collision anticipator: stateful against the sliding window.

    python benchmarks/anticipation_speed.py [--anticipator FILE] [--steps 1000] [--threads 1] [--rounds 3] [--json FILE]

Both modes of one architecture (the default, or a trained anticipator's), one stream
of 64x64 frames on the CPU, in the same run; each round times both modes, and the
round with the fastest stateful stream is reported (memory does not vary between
rounds). Targets: stateful >= 1,000 steps/s, >= 5x the window, peak
inference memory <= 20 % of the window's. The same figures as
``robopain anticipate benchmark``; see :mod:`robopain.anticipate.speed`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from robopain.anticipate.anticipator import load_anticipator
from robopain.anticipate.speed import compare_modes, format_comparison
from robopain.atomic import write_json_atomic
from robopain.provenance import machine


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--anticipator", type=Path, help="a trained anticipator (default: fresh default weights)")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/anticipation_speed.json"))
    args = parser.parse_args()
    model = load_anticipator(args.anticipator)[0] if args.anticipator else None
    window = model.window if model else 5
    rounds = [
        compare_modes(model=model, window=window, steps=args.steps, threads=args.threads) for _ in range(args.rounds)
    ]
    best = max(rounds, key=lambda r: r["results"]["stateful"]["steps_per_s"])
    best["rounds"] = [{m: r["results"][m]["steps_per_s"] for m in r["results"]} for r in rounds]
    best["machine"] = machine()
    best["anticipator"] = str(args.anticipator) if args.anticipator else "fresh default weights"
    print(format_comparison(best))
    write_json_atomic(args.json, best)
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
