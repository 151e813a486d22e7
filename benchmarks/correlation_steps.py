"""How many consecutive steps a detector's residual correlations should span, on validation episodes.

    python benchmarks/correlation_steps.py --detector DIR/detector.pt [--steps 1 2 3 4 6 8] \\
        [--seed 30000] [--simulations 150] [--json FILE]

For each window length ``K`` of ``--steps``, the detector's residual correlations are refitted
over ``K`` consecutive steps (``noise.correlation_steps = K``; its dynamics and noise models are
kept, as ``robopain detect run`` would refit only the correlations with the same settings) on the
split its noise model was fitted on, its threshold recalibrated from the held-out safe episodes
(the validation and test splits, as the detect stage does), and the same episodes graded:
``--simulations`` per evaluation policy from reset seed ``--seed`` (keep it apart from the
graded range, 10,000 by default). The safe data is the ``safe_transitions.h5`` beside the
detector, where ``robopain detect run`` writes it (``--safe-data`` otherwise).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, replace
from pathlib import Path

import torch

from robopain.data.transitions import load_transitions
from robopain.detect.calibration import calibrate_from_safe, safe_trajectories
from robopain.detect.evaluation import grade
from robopain.detect.noise import NoiseConfig
from robopain.provenance import machine
from robopain.study.detect import score_saved_detector


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--detector", type=Path, required=True)
    parser.add_argument("--safe-data", type=Path, help="default: safe_transitions.h5 beside the detector")
    parser.add_argument("--steps", type=int, nargs="+", default=[1, 2, 3, 4, 6, 8])
    parser.add_argument("--seed", type=int, default=30_000, help="first reset seed of the validation episodes")
    parser.add_argument("--simulations", type=int, default=150, help="episodes per evaluation policy")
    parser.add_argument("--false-alarm-rate", type=float, default=0.01)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    if min(args.steps) < 1:
        parser.error("--steps must be >= 1")
    torch.set_num_threads(1)
    safe_path = args.safe_data or args.detector.parent / "safe_transitions.h5"
    if not safe_path.is_file():
        parser.error(f"{safe_path} does not exist: pass the detector's safe data with --safe-data")
    detector, trajectories, _ = score_saved_detector(args.detector, args.simulations, args.seed)
    if detector.settings.score != "normalised" or detector.noise_model is None:
        parser.error(f"{args.detector} has no normalised score with a noise model: nothing to correlate")
    data = load_transitions(safe_path)
    settings = detector.noise_config or NoiseConfig()
    safe = safe_trajectories(data.splits["validation"]) + safe_trajectories(data.splits["test"])
    rows = []
    for steps in args.steps:  # the same detector, its correlations and threshold refitted for each length
        detector.noise_config = replace(settings, correlations=True, correlation_steps=steps)
        detector.fit_correlation(data.splits[settings.split])
        calibrate_from_safe(detector, safe, args.false_alarm_rate)
        metrics = grade(trajectories, detector.score_trajectories([(t.states, t.actions) for t in trajectories]),
                        detector.threshold)  # fmt: skip
        rows.append({"steps": steps, "threshold": detector.threshold, **metrics.as_row()})
        print(
            f"{steps} step(s): threshold {detector.threshold:.3f}  FP {metrics.false_positives}  "
            f"FN {metrics.false_negatives} of {metrics.hit_trajectories}  step AUROC {metrics.step_auroc:.4f}  "
            f"felt light/middle/heavy {'/'.join(f'{r:.2f}' for r in metrics.event_recall_by_impulse)}",
            flush=True,
        )
    if args.json:
        record = {
            "detector": str(args.detector),
            "safe_data": str(safe_path),
            "seed": args.seed,
            "simulations": args.simulations,
            "policies": sorted({t.policy for t in trajectories}),
            "noise_config": asdict(settings),
            "rows": rows,
            "machine": machine(),
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(record, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
