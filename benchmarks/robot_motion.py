"""How noisily the Dodge Ball robot drives: distance, lateral drift, heading and slip.

    python benchmarks/robot_motion.py [--seeds 20] [--seconds 2]

For each constant action, drives an empty scene for ``--seconds`` from rest and
prints the mean and standard deviation over seeds of the distance along the lane,
the drift off it, the heading change, and the mean and largest wheel slip (rim
speed minus body speed). The README's drift figures come from this script.
"""

from __future__ import annotations

import argparse

import numpy as np

from robopain.sim import DodgeBallEnv
from robopain.sim.dodgeball import ACTION_NAMES, WHEEL_RADIUS


def heading_degrees(state: np.ndarray) -> float:
    w, x, y, z = state[3:7]
    return float(np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=2.0)
    args = parser.parse_args()
    env = DodgeBallEnv(0, camera_observation=False)
    steps = round(args.seconds / env.control_period)
    wheel = env.model.joint("wheel_left").dofadr[0]
    print(
        f"{'action':<12} {'along lane (m)':>16} {'off axis (m)':>15} {'heading (deg)':>15} {'slip mean/max (m/s)':>20}"
    )
    for action in (0, 1, 3, 4):
        finals, slips = [], []
        for seed in range(args.seeds):
            observation, _ = env.reset(seed=seed)
            for _ in range(steps):
                observation, *_ = env.step(action)
                slips.append(abs(env.data.qvel[wheel] * WHEEL_RADIUS - observation["state"][7]))
            finals.append(observation["state"])
        finals = np.array(finals)
        headings = np.array([heading_degrees(s) for s in finals])
        print(
            f"{ACTION_NAMES[action]:<12} {finals[:, 0].mean():>8.2f} ± {finals[:, 0].std():.2f}"
            f" {finals[:, 1].mean():>8.3f} ± {finals[:, 1].std():.3f} {headings.mean():>7.1f} ± {headings.std():.1f}"
            f" {np.mean(slips):>10.3f} / {np.max(slips):.3f}"
        )


if __name__ == "__main__":
    main()
