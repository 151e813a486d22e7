"""Held-action Q's collection and grading, every camera frame rendered against only the frames it reads.

    python benchmarks/heldq_speed.py [--detector runs/default/detect/detector.pt] [--task tracking]
                                     [--steps 8000] [--rounds 3] [--json FILE]

Side by side, in interleaved rounds on one core: env steps per second of (1) a collection
round of held-action Q (:mod:`robopain.rl.held_q`, the ``heldq-tracking`` profile's settings,
8 envs, the greedy policy of an untrained network in free play) with every camera frame
rendered and with only the frames a decision reads
(:meth:`robopain.sim.camera_env.CameraEnv.want_camera_frame`), and (2) grading that policy
(:func:`robopain.rl.evaluation.evaluate_agent`, 5 envs) both ways. The rewarding signal is
the detector's pain when ``--detector`` is given, else the simulator's hits (the same cost
in both arms). The samples and the graded episodes are the same both ways (tests prove it).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from unittest import mock

import numpy as np
import torch

from robopain.atomic import write_json_atomic
from robopain.bodies import DodgeBallBody
from robopain.detect.detector import PerturbationDetector
from robopain.provenance import machine
from robopain.rl import evaluation
from robopain.rl.evaluation import EvaluationConfig, evaluate_agent
from robopain.rl.held_q import HeldQAgent, HeldQConfig, _Collector, greedy_actions, make_heldq_network
from robopain.rl.rewards import VecIntrinsicReward
from robopain.rl.tasks import TaskConfig, make_policy_env, make_policy_vec_env

ENVS = 8


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--detector", type=Path, help="reward by this detector's pain (default: ground-truth hits)")
    parser.add_argument("--task", default="tracking", choices=("thesis", "tracking"))
    parser.add_argument("--steps", type=int, default=8000, help="env steps per collection measurement")
    parser.add_argument("--episodes", type=int, default=10, help="graded episodes per grading measurement")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    task = TaskConfig(task=args.task)
    detector = PerturbationDetector.load(args.detector) if args.detector else None
    body = detector.env_config() if detector else DodgeBallBody()
    config = HeldQConfig(num_envs=ENVS, horizon=64, samples_per_hold=8, explore_decisions=8, switch_margin=0.3)
    reward = {} if detector else {"reward": "ground_truth_hits"}
    venv = make_policy_vec_env(task, body, ENVS, 0, "sync", True, **reward)
    venv = VecIntrinsicReward(venv, detector) if detector else venv
    space = venv.observation_space
    torch.manual_seed(0)
    network = make_heldq_network(config, space["frames"].shape, space["state"].shape[0], 5).eval()
    observations = venv.reset()
    protocol = EvaluationConfig(seeds=1, simulations=args.episodes, num_envs=5, seed=70_000)
    figures: dict[str, list[float]] = {}
    for round_index in range(args.rounds):
        for only_read in (False, True):
            arm = "only_read" if only_read else "every_frame"
            greedy = lambda batch: greedy_actions(network, batch, config.switch_margin)  # noqa: E731
            collector = _Collector(venv, config, np.random.default_rng(round_index), greedy, round_number=2)
            collector.skips_frames &= only_read
            started = time.perf_counter()
            observations = collector.run(observations, args.steps)
            figures.setdefault(f"collect_{arm}", []).append(args.steps / (time.perf_counter() - started))
            agent = HeldQAgent(network, "heldq", config)
            reads = evaluation.frames_read_next if only_read else (lambda agent: True)
            with mock.patch.object(evaluation, "frames_read_next", reads):
                started = time.perf_counter()
                graded = evaluate_agent(agent, lambda camera: make_policy_env(task, body, camera), protocol)
            figures.setdefault(f"grade_{arm}", []).append(graded.steps.sum() / (time.perf_counter() - started))
            print(f"round {round_index}: {arm}", {k: round(v[-1]) for k, v in figures.items() if arm in k}, flush=True)
    venv.close()
    medians = {key: float(np.median(values)) for key, values in figures.items()}
    for kind in ("collect", "grade"):
        medians[f"{kind}_speedup"] = medians[f"{kind}_only_read"] / medians[f"{kind}_every_frame"]
    for key, value in medians.items():
        print(f"{key}: {value:.2f}" if key.endswith("speedup") else f"{key}: {value:.0f} env steps/s")
    if args.json:
        settings = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items() if k != "json"}
        payload = {"settings": settings, "machine": machine(), "figures": medians, "per_round": figures}
        write_json_atomic(args.json, payload)


if __name__ == "__main__":
    main()
