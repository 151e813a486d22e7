"""A Dodge Ball detector graded, without retraining, on worlds it never saw.

    python benchmarks/detector_generalisation.py --detector runs/default/detect/detector.pt \\
        [--simulations 150] [--seed 10000] [--recalibrate-episodes 40] [--refit-episodes 80] \\
        [--adapt-episodes 200] [--adapt-epochs 20] [--adapt-learning-rate 1e-3] [--stages all|adapt] [--json FILE]

The detector (trained and calibrated on the default floor) is graded on the default's
evaluation episodes (``--simulations`` per policy from reset seed ``--seed``, one ball)
in each variant: the nominal world, the floor's friction x0.5 and x2, the lane tilted by
2 degrees, balls of half and of double mass. Then, per variant, its threshold alone is
recalibrated from ``--recalibrate-episodes`` safe episodes of the variant (no balls,
random actions held 1-8 steps: 6 s each, so 40 episodes are 4 minutes of the robot's own
motion; no ground truth) and the variant is graded again; and once more with the body's
noise model refitted too (on the training split of ``--refit-episodes`` safe episodes of the
variant, its threshold from their held-out episodes; the dynamics model is kept). Then
from ``--adapt-episodes`` safe episodes of the variant (20 minutes of driving for 200): the
noise model refitted alone, and the dynamics model fine-tuned first
(:func:`robopain.detect.dynamics.fine_tune_model`: ``--adapt-epochs`` of Adam at
``--adapt-learning-rate`` from the trained weights on their training split, the best epoch
on their validation split) and the noise model refitted on it; the threshold of both from
the held-out episodes. ``--stages adapt`` runs only the as-trained grade and these two.
The self-chosen detector is the fine-tuned one where the detector as trained flags more
than ``ADAPT_ABOVE`` of those safe episodes, else the detector as trained: a choice made
from the robot's own safe driving in the new world.
FP is reported as a share of the collision-free episodes, FN of the hit ones. Each
variant's evaluation episodes are simulated once and graded by every stage's detector;
the figures are printed as each variant is graded.
"""

from __future__ import annotations

import argparse
import copy
import json
import tempfile
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from robopain.data.transitions import CollectConfig, collect_transitions
from robopain.detect.calibration import calibrate_from_safe, safe_trajectories
from robopain.detect.detector import PerturbationDetector
from robopain.detect.dynamics import TrainConfig, fine_tune_model
from robopain.detect.evaluation import EvalConfig, grade, simulate_evaluation
from robopain.provenance import machine
from robopain.sim.launch import BallLaunch

VARIANTS: dict[str, dict] = {  # name: the variant's changes (friction and mass as factors, tilt in degrees)
    "nominal": {},
    "floor friction x0.5": {"friction": 0.5},
    "floor friction x2": {"friction": 2.0},
    "lane tilted 2 deg": {"lane_tilt": 2.0},
    "ball mass x0.5": {"ball_mass": 0.5},
    "ball mass x2": {"ball_mass": 2.0},
}
FALSE_ALARM_RATE = 0.01  # the detect stage's default, per 6 s safe episode
ADAPT_ABOVE = 0.05
"""The self-chosen detector adapts (is fine-tuned) where the detector as trained alarms on more
than this share of the new world's safe episodes: there it would already break a 5 % budget
of false alarms; elsewhere it is kept as trained."""


def variant_world(body, name: str):
    """The body and the perturbed env's settings of variant ``name``. Friction scales what the
    wheels grip with, ``max(wheel_friction, floor_friction)`` (MuJoCo takes the larger), and
    the floor's own coefficient by the same factor (the balls roll on it)."""
    changes, body_changes, env_kwargs = VARIANTS[name], {}, {}
    if "friction" in changes:
        grip = max(body.wheel_friction, body.floor_friction) * changes["friction"]
        body_changes = {"floor_friction": body.floor_friction * changes["friction"], "wheel_friction": grip}
    if "lane_tilt" in changes:
        body_changes["lane_tilt"] = changes["lane_tilt"]
    if "ball_mass" in changes:
        launch = BallLaunch()
        env_kwargs["launch"] = replace(launch, ball_mass=launch.ball_mass * changes["ball_mass"])
    return replace(body, **body_changes), env_kwargs


def graded(detector, trajectories) -> dict:
    scores = detector.score_trajectories([(t.states, t.actions) for t in trajectories])
    row = grade(trajectories, scores, detector.threshold).as_row()
    free = row["trajectories"] - row["hits"]
    return {**{k: row[k] for k in ("trajectories", "hits", "FP", "FN", "AUROC", "trajectory AUROC")},
            "FP %": 100 * row["FP"] / max(free, 1), "FN %": 100 * row["FN"] / max(row["hits"], 1),
            "threshold": detector.threshold}  # fmt: skip


def safe_splits(body, episodes: int, seed: int) -> dict:
    """``episodes`` safe episodes of ``body`` (no balls, random actions held 1-8 steps), split
    80/10/10 by episode as the detect stage splits its own."""
    steps = round(body.time_limit / body.control_period)
    with tempfile.TemporaryDirectory() as folder:
        config = CollectConfig(transitions=episodes * steps, seed=seed, env=body)
        return collect_transitions(config, Path(folder) / "safe.h5").splits


def recalibrated(detector, splits: dict, refit_noise: bool = False, fine_tune: TrainConfig | None = None):
    """A copy of ``detector`` whose threshold comes from the safe episodes ``splits`` (all of
    them; with ``refit_noise``, its noise model is first refitted on their training split and
    the threshold comes from the held-out ones). ``fine_tune``: its dynamics models are first
    fine-tuned on the training split (best epoch on the validation split) with these settings;
    the noise model is then refitted too."""
    copied = copy.deepcopy(detector)
    if fine_tune is not None:
        for member in copied.belief.models():
            member.load_state_dict(
                fine_tune_model(member, splits["train"], splits["validation"], fine_tune).model.state_dict()
            )
        refit_noise = True
    if refit_noise:
        copied.fit_noise(splits["train"])
    held_out = ("validation", "test") if refit_noise else tuple(splits)
    calibrate_from_safe(copied, [t for name in held_out for t in safe_trajectories(splits[name])], FALSE_ALARM_RATE)
    return copied


def alarmed_share(detector, splits: dict) -> float:
    """The share of the safe episodes ``splits`` (all of them) that ``detector`` flags somewhere:
    what the robot can tell of a new world without ground truth (nothing hits it there)."""
    safe = [t for split in splits.values() for t in safe_trajectories(split)]
    return float(np.mean([scores.max() > detector.threshold for scores in detector.score_trajectories(safe)]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--detector", type=Path, default=Path("runs/default/detect/detector.pt"))
    parser.add_argument("--simulations", type=int, default=150, help="episodes per policy (default 150)")
    parser.add_argument(
        "--seed", type=int, default=10_000, help="seed of the first episode (the default's graded ones)"
    )
    parser.add_argument("--recalibrate-episodes", type=int, default=40)
    parser.add_argument("--refit-episodes", type=int, default=80)
    parser.add_argument("--adapt-episodes", type=int, default=200, help="safe episodes of each variant to adapt on")
    parser.add_argument("--adapt-epochs", type=int, default=20)
    parser.add_argument(
        "--adapt-learning-rate", type=float, default=1e-3, help="chosen on validation episodes (docs/detection.md)"
    )
    parser.add_argument("--stages", choices=("all", "adapt"), default="all")
    parser.add_argument("--recalibrate-seed", type=int, default=50_000, help="seed of the variants' safe episodes")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    detector = PerturbationDetector.load(args.detector)
    body = detector.env_config()
    if body.name != "dodgeball":
        raise SystemExit(f"{args.detector} is a {body.name} detector; the variants are Dodge Ball's")
    config = EvalConfig(simulations=args.simulations, seed=args.seed)
    tuning = TrainConfig(epochs=args.adapt_epochs, learning_rate=args.adapt_learning_rate, seed=args.recalibrate_seed)
    results = []
    for name in VARIANTS:
        world, env_kwargs = variant_world(body, name)
        trajectories = simulate_evaluation(config, world, env_kwargs=env_kwargs)
        stages = {"as_trained": detector}
        if args.stages == "all":
            stages["recalibrated"] = recalibrated(
                detector, safe_splits(world, args.recalibrate_episodes, args.recalibrate_seed)
            )
            refit = safe_splits(world, args.refit_episodes, args.recalibrate_seed)
            stages["noise_refitted"] = recalibrated(detector, refit, refit_noise=True)
        adapt = safe_splits(world, args.adapt_episodes, args.recalibrate_seed)
        stages["noise_refitted_more"] = recalibrated(detector, adapt, refit_noise=True)
        stages["fine_tuned"] = recalibrated(detector, adapt, fine_tune=tuning)
        alarmed = alarmed_share(detector, adapt)
        row = {"variant": name, "body": asdict(world), "safe_alarmed %": 100 * alarmed}
        row.update({stage: graded(staged, trajectories) for stage, staged in stages.items()})
        row["adapts"] = alarmed > ADAPT_ABOVE
        row["self_chosen"] = row["fine_tuned" if row["adapts"] else "as_trained"]
        results.append(row)
        cells = [f"{stage} {f['threshold']:.3f} FP {f['FP %']:.1f} % FN {f['FN %']:.1f} %"
                 for stage, f in row.items() if isinstance(f, dict) and "FP %" in f]  # fmt: skip
        head = f"{name}: AUROC as trained {row['as_trained']['AUROC']:.3f}, safe episodes alarmed {100 * alarmed:.1f} %"
        print(" | ".join([head, *cells]), flush=True)
    if args.json:
        payload = {"args": {k: str(v) for k, v in vars(args).items()}, "machine": machine(), "variants": results}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(payload, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
