"""How the exponential smoothing of the normalised score changes the per-step AUROC.

    python benchmarks/score_smoothing.py --detector runs/bar-detect-ens5-100ep/detector.pt \
        [--seed 20000] [--simulations 50] [--alphas 1 0.9 0.8 0.7 0.5 0.3] [--json FILE]

Simulates ``simulations`` ground-truth episodes per evaluation policy of the detector's
body (Rotating Bar: random, reach; Dodge Ball: stationary, random) from ``seed`` on,
scores them once (raw normalised scores) and prints, for every smoothing ``alpha``
(``e_t = alpha d_t + (1 - alpha) e_{t-1}``; 1 = none), the step AUROC against the
contacts; beside it the AUROC with only the first step of each contact as positives
(the impact) and with only the later ones (the robot pushed, dragged or leant on).
Then, for the unsmoothed score, the AUROC of the contact steps by their contact
impulse (N s) against every step out of contact, and how many of them score above
the 99th percentile of those steps: how weak a touch the body still feels.
The default seed, 20,000, keeps these *validation* episodes apart from the ones
``robopain detect run`` grades (from 10,000 on): a smoothing chosen here is
chosen with ground truth, but not on the episodes that report it. The threshold is
not involved (AUROC ranks every step).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from robopain.anticipate.anticipator import flag_onsets
from robopain.detect.detector import PerturbationDetector
from robopain.detect.evaluation import EvalConfig, auroc, simulate_evaluation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--detector", type=Path, required=True, help="a saved detector (normalised score)")
    parser.add_argument("--seed", type=int, default=20_000, help="seed of the first episode (default 20000)")
    parser.add_argument("--simulations", type=int, default=50, help="episodes per policy (default 50)")
    parser.add_argument("--alphas", type=float, nargs="+", default=[1, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3])
    parser.add_argument(
        "--impulse-edges",
        type=float,
        nargs="+",
        default=[0.03, 0.1, 0.3],
        help="contact-impulse bin edges in N s (default 0.03 0.1 0.3)",
    )
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)  # Monte-Carlo dropout draws
    detector = PerturbationDetector.load(args.detector)
    if detector.settings.score != "normalised":
        raise SystemExit(f"{args.detector} uses the {detector.settings.score} score; smoothing applies to 'normalised'")
    body = detector.env_config()
    policies = body.evaluation_policies
    trajectories = simulate_evaluation(EvalConfig(args.simulations, policies, args.seed), body)
    raw = [detector.raw_scores(t.states[:-1], t.actions, t.states[1:]) for t in trajectories]
    contact = np.concatenate([t.contact for t in trajectories])
    first = np.concatenate([flag_onsets(t.contact) for t in trajectories])  # each contact's first step
    later = contact & ~first
    impulse = np.concatenate([t.contact_impulse for t in trajectories])
    hit = sum(t.hit for t in trajectories)
    print(
        f"{len(trajectories)} episodes ({', '.join(policies)}; seeds from {args.seed}), "
        f"{hit} hit, {int(contact.sum())} of {contact.size} steps in contact, "
        f"{int(first.sum())} of them a contact's first step; median impulse of the first steps "
        f"{np.median(impulse[first]):.3g} N s, of the later ones {np.median(impulse[later]):.3g} N s"
    )
    rows = []
    for alpha in args.alphas:
        smoothed = replace(detector.settings, smoothing=alpha)
        scorer = PerturbationDetector(detector.belief, smoothed)
        scores = np.concatenate([scorer.smooth(r) for r in raw])
        row = {
            "alpha": alpha,
            "step_auroc": auroc(scores, contact),
            "first_steps_auroc": auroc(scores[~later], contact[~later]),
            "later_steps_auroc": auroc(scores[~first], contact[~first]),
        }
        rows.append(row)
        print(
            f"alpha {alpha:<4}  step AUROC {row['step_auroc']:.4f}  first steps {row['first_steps_auroc']:.4f}  "
            f"later steps {row['later_steps_auroc']:.4f}"
        )
    impulse_rows = auroc_by_impulse(np.concatenate(raw), contact, first, impulse, args.impulse_edges)
    print("unsmoothed score by contact impulse (positives: a bin's contact steps; negatives: all steps out of contact)")
    for row in impulse_rows:
        print(
            f"impulse {row['impulse_ns'][0]:g}-{row['impulse_ns'][1] or 'inf'} N s  {row['contact_steps']:4d} steps "
            f"({row['first_steps']} first)  AUROC {row['auroc']:.4f}  above the 99th percentile {row['above_p99']:.0%}"
        )
    if args.json:
        record = {
            "detector": str(args.detector),
            "policies": list(policies),
            "seed": args.seed,
            "simulations": args.simulations,
            "hit_episodes": hit,
            "contact_steps": int(contact.sum()),
            "steps": int(contact.size),
            "rows": rows,
            "unsmoothed_by_impulse": impulse_rows,
        }
        args.json.write_text(json.dumps(record, indent=2) + "\n")


def auroc_by_impulse(
    scores: np.ndarray, contact: np.ndarray, first: np.ndarray, impulse: np.ndarray, edges: list[float]
) -> list[dict]:
    """Per impulse bin ``[lo, hi)`` (N s, bins from ``edges`` plus 0 and infinity, written None): the
    bin's contact steps against every step out of contact. All arrays ``(N,)``; ``first``
    marks each contact's first step."""
    out_of_contact = scores[~contact]
    p99 = np.quantile(out_of_contact, 0.99)
    bounds = [0.0, *sorted(edges), float("inf")]
    rows = []
    for low, high in zip(bounds[:-1], bounds[1:], strict=True):
        in_bin = contact & (impulse >= low) & (impulse < high)
        if not in_bin.any():
            continue
        selected = in_bin | ~contact
        rows.append({
            "impulse_ns": [low, high if np.isfinite(high) else None],  # None: no upper bound (strict JSON)
            "contact_steps": int(in_bin.sum()),
            "first_steps": int((in_bin & first).sum()),
            "auroc": auroc(scores[selected], in_bin[selected]),
            "above_p99": float(np.mean(scores[in_bin] > p99)),
        })  # fmt: skip
    return rows


if __name__ == "__main__":
    main()
