"""How sharply held-action Q policies tell their actions apart, on the same sampled states.

    python benchmarks/heldq_estimates.py --samples .../samples.npz --policy NAME=PATH [--policy ...]
                                         [--states 3000] [--json FILE]

Draws ``--states`` training samples (their observations and labels) from one held-action Q
run's ``samples.npz`` and, for each policy, prints its mean P(hurt) per action, how often
each action is the least painful (the greedy choice without a switch margin), the median gap
between the best and the second-best action's P(hurt), and the AUROC of the held action's
P(hurt) against the samples' labels (inflated for the policy that trained on them).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from robopain.atomic import write_json_atomic
from robopain.rl.held_q import OBSERVATION_KEYS, load_heldq_network, read_samples, safety_logits
from robopain.sim.dodgeball import ACTION_NAMES


def _auroc(scores: np.ndarray, positive: np.ndarray) -> float:
    """P(score of a positive > score of a negative), ties counting half."""
    ranks = np.argsort(np.argsort(scores, kind="stable"), kind="stable") + 1.0
    for value in np.unique(scores):  # average ranks of ties
        tied = scores == value
        ranks[tied] = ranks[tied].mean()
    count_pos, count_neg = int(positive.sum()), int((~positive).sum())
    return float((ranks[positive].sum() - count_pos * (count_pos + 1) / 2) / (count_pos * count_neg))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", type=Path, required=True, help="a held-action Q run's samples.npz")
    parser.add_argument("--policy", action="append", required=True, help="NAME=PATH of a checkpoint.pt or policy.pt")
    parser.add_argument("--states", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    samples = read_samples(args.samples)
    chosen = np.random.default_rng(args.seed).choice(len(samples["action"]), args.states, replace=False)
    observations = {key: samples[key][chosen] for key in OBSERVATION_KEYS}
    actions, hurt = samples["action"][chosen], samples["hurt"][chosen]
    frame_shape, state_size = observations["frames"].shape[1:], observations["state"].shape[1]
    results = {}
    for entry in args.policy:
        name, path = entry.split("=", 1)
        network, _ = load_heldq_network(path, frame_shape, state_size, len(ACTION_NAMES))
        with torch.no_grad():
            p_hurt = torch.sigmoid(-safety_logits(network, observations)).numpy()
        ordered = np.sort(p_hurt, axis=1)
        greedy = np.bincount(p_hurt.argmin(1), minlength=len(ACTION_NAMES)) / len(p_hurt)
        results[name] = {
            "path": path,
            "mean_p_hurt": dict(zip(ACTION_NAMES, p_hurt.mean(0).round(4).tolist(), strict=True)),
            "least_painful_share": dict(zip(ACTION_NAMES, greedy.round(4).tolist(), strict=True)),
            "median_gap_best_second": float(np.median(ordered[:, 1] - ordered[:, 0])),
            "auroc_held_action": _auroc(p_hurt[np.arange(len(actions)), actions], hurt),
        }
        print(name, json.dumps(results[name]), flush=True)
    if args.json:
        settings = {"samples": str(args.samples), "states": args.states, "seed": args.seed}
        write_json_atomic(args.json, {"settings": settings, "policies": results})


if __name__ == "__main__":
    main()
