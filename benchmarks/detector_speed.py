"""Speed of the perturbation detector: batched scoring and one streaming step.

    python benchmarks/detector_speed.py [--passes 64] [--batch 512] [--rounds 5] [--threads 1] [--json FILE]
    python benchmarks/detector_speed.py --imu [--threads 1] [--json FILE]

Untrained models of the thesis' three architectures and of our default one (scoring
cost does not depend on the weights). *Batched*: transitions scored per second with ``passes`` Monte-Carlo
dropout passes, ``batch`` transitions per call, for both scores; and our default model
as a point belief (``belief="point"``: one dropout-off pass, no passes to draw). *Streaming*: the
median latency of one ``detector.step(s, a, s_next)`` (one transition, all passes).
Each round times every configuration once (interleaved); the best round is reported.
``--imu``: instead, the default detector (our model, point belief) on the 15-D state beside
the same on Dodge Ball's state and IMU window (55-D, the wheel torques read as inputs, as
``robopain detect run --set collect.env.imu=true`` trains it, with the kept recipe's noise
model of 128 units), with the last step's window unread (``--set models.window_inputs=false``),
and with the residuals' correlations fitted (``--set noise.correlations=true``: the Mahalanobis
distance over the 45 entries that are not read torques), of each step alone and of the last 8
steps together (``--set noise.correlation_steps=8``; batched as 100-step episodes).
Targets: >= 20,000 transitions/s batched (64 passes) and <= 2 ms per streaming step.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from robopain.bodies import DodgeBallBody
from robopain.detect.detector import DetectorSettings, PerturbationDetector
from robopain.detect.dynamics import PAPER_WIDTHS, DynamicsModel, ModelSpec, measured_inputs, window_entries
from robopain.detect.noise import NoiseModel, ResidualCorrelation
from robopain.provenance import machine
from robopain.study.detect import DEFAULT_SPEC


def make_detector(
    widths: tuple[int, ...],
    score: str,
    passes: int,
    batch: int,
    belief: str = "sampled",
    state_labels: tuple[str, ...] = ("",) * 13,
    window_unread: bool = False,
    noise_hidden: int = 64,
    correlations: bool = False,
    correlation_steps: int = 1,
) -> PerturbationDetector:
    measured = measured_inputs(state_labels)
    unread = window_entries(state_labels) if window_unread else ()
    spec = ModelSpec(widths, "tanh", 0.3)
    model = DynamicsModel(len(state_labels), 5, spec, measured=measured, unread=unread).eval()
    settings = DetectorSettings(score, passes, belief=belief, batch_size=batch)
    detector = PerturbationDetector.from_models([model], settings)
    detector.noise_model = NoiseModel(model.state_size, model.feature_size, noise_hidden).eval()
    if correlations:  # any symmetric matrix costs the same: a random one of the right size
        entries = tuple(i for i in range(model.state_size) if i not in measured)
        factors = [torch.randn(n * len(entries), n * len(entries), dtype=torch.float64)
                   for n in range(1, correlation_steps + 1)]  # fmt: skip
        detector.correlation = ResidualCorrelation(entries, [f @ f.T / len(f) for f in factors])
    detector.set_threshold(3.0)
    return detector


def batched_rate(detector: PerturbationDetector, states, actions, next_states, episode_steps: int = 100) -> float:
    """Transitions scored per second; a detector that reads earlier steps' residuals scores them as
    episodes of ``episode_steps`` (:meth:`PerturbationDetector.score_trajectories`)."""
    if detector.remembers_residuals:
        starts = range(0, len(actions) - episode_steps, episode_steps)
        episodes = [(states[a : a + episode_steps + 1], actions[a : a + episode_steps]) for a in starts]
        start = time.perf_counter()
        detector.score_trajectories(episodes)
        return len(starts) * episode_steps / (time.perf_counter() - start)
    start = time.perf_counter()
    detector.raw_scores(states, actions, next_states)
    return len(actions) / (time.perf_counter() - start)


def streaming_latency(detector: PerturbationDetector, states, actions, next_states, steps: int = 300) -> float:
    detector.reset()
    times = []
    for t in range(steps):
        start = time.perf_counter()
        detector.step(states[t], int(actions[t]), next_states[t])
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--passes", type=int, default=64)
    parser.add_argument("--batch", type=int, default=512)
    parser.add_argument("--transitions", type=int, default=40_960, help="transitions per batched measurement")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1: one core)")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--imu", action="store_true", help="the default detector with and without the IMU window")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    if args.imu:
        ours = "-".join(map(str, DEFAULT_SPEC.widths))
        variants = {
            "": {},
            ", last window unread": {"window_unread": True},
            ", residual correlations": {"correlations": True},
            ", residual correlations over 8 steps": {"correlations": True, "correlation_steps": 8},
        }
        configs = {
            f"{ours} normalised point, {len(body.state_labels)}-D{variant}": (
                make_detector(
                    DEFAULT_SPEC.widths,
                    "normalised",
                    args.passes,
                    args.batch,
                    "point",
                    body.state_labels,
                    noise_hidden=128 if body.imu else 64,
                    **variants[variant],
                )
            )  # fmt: skip
            for body, variant in (
                (DodgeBallBody(), ""),
                (DodgeBallBody(imu=True), ""),
                (DodgeBallBody(imu=True), ", last window unread"),
                (DodgeBallBody(imu=True), ", residual correlations"),
                (DodgeBallBody(imu=True), ", residual correlations over 8 steps"),
            )  # fmt: skip
        }
    else:
        configs = {
            f"{'-'.join(map(str, widths))} {score}": make_detector(widths, score, args.passes, args.batch)
            for widths in (*PAPER_WIDTHS, DEFAULT_SPEC.widths)
            for score in ("thesis", "normalised")
        }
        point = make_detector(DEFAULT_SPEC.widths, "normalised", args.passes, args.batch, "point")
        configs[f"{'-'.join(map(str, DEFAULT_SPEC.widths))} normalised point"] = point
    width = max(d.belief.state_size for d in configs.values())
    states = rng.normal(size=(args.transitions, width)).astype(np.float32)
    next_states = states + 0.01 * rng.normal(size=states.shape).astype(np.float32)
    actions = rng.integers(0, 5, size=args.transitions)
    rates = {name: [] for name in configs}
    latencies = {name: [] for name in configs}
    for _ in range(args.rounds):
        for name, detector in configs.items():
            with torch.no_grad():
                size = detector.belief.state_size
                inputs = (states[:, :size], actions, next_states[:, :size])
                rates[name].append(batched_rate(detector, *inputs))
                latencies[name].append(streaming_latency(detector, *inputs))
    results = {
        name: {"transitions_per_s": max(rates[name]), "streaming_step_ms": 1e3 * min(latencies[name])}
        for name in configs
    }
    setting = f"{args.passes} passes, batch {args.batch}, {args.threads} torch thread(s), best of {args.rounds}"
    print(f"detector speed: {setting}")
    column = max(32, *map(len, results))
    print(f"{'model score':{column}s} {'transitions/s':>14s} {'step (ms)':>10s}")
    for name, figures in results.items():
        print(f"{name:{column}s} {figures['transitions_per_s']:14,.0f} {figures['streaming_step_ms']:10.3f}")
    if args.json:
        payload = {
            "args": {k: str(v) for k, v in vars(args).items()},
            "machine": machine(),
            "results": results,
        }
        args.json.write_text(json.dumps(payload, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
