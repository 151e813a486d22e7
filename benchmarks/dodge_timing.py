"""How late a dodge can start in the one-ball task: the physical limit an anticipator works against.

    python benchmarks/dodge_timing.py [--episodes 100] [--frames 10 20 30 40] [--seed 50000]

The robot stands still until frame ``k``, then drives at full speed to one side for
the rest of the episode; hits (ground truth) over the same seeded one-ball episodes
for each ``k``, each side, and a robot that never moves.
"""

from __future__ import annotations

import argparse

from robopain.bodies import DodgeBallBody
from robopain.sim.dodgeball import ACTION_NAMES
from robopain.sim.episodes import run_episode
from robopain.sim.policies import STOP_ACTION


def dodge_from(frame: int | None, action: int):
    """A policy: stop until ``frame`` (None: forever), then ``action``."""
    seen = [0]

    def policy(observation, rng) -> int:
        seen[0] += 1
        return STOP_ACTION if frame is None or seen[0] <= frame else action

    return policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--frames", type=int, nargs="+", default=[10, 20, 30, 40])
    parser.add_argument("--seed", type=int, default=50_000)
    args = parser.parse_args()
    env = DodgeBallBody().make_env(num_balls=1)
    print("| dodge starts at frame | side | episodes hit |\n|---|---|---|")
    plans = [(None, "never moves")] + [(f, side) for f in args.frames for side in ("full left", "full right")]
    for frame, side in plans:
        action = ACTION_NAMES.index(side) if frame is not None else STOP_ACTION
        hit = sum(run_episode(env, dodge_from(frame, action), args.seed + k).hits > 0 for k in range(args.episodes))
        print(f"| {'-' if frame is None else frame} | {side} | {hit} of {args.episodes} |")
    env.close()


if __name__ == "__main__":
    main()
