"""Ground-truth hit rates of the fixed policies on Dodge Ball, 1 and 8 balls: the ``simulate`` stage alone.

    python benchmarks/hit_rates.py [--episodes 200] [--out benchmarks/results/sim_hit_rates]

Runs :func:`robopain.study.simulate.run_simulate` with ``episodes`` per ball count and
policy and no video, writing its ``summary.json`` and ``summary.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from robopain.study.simulate import SimulateConfig, run_simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=200, help="episodes per ball count and policy")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/sim_hit_rates"))
    args = parser.parse_args()
    run_simulate(SimulateConfig(episodes=args.episodes, video_episodes=0), args.out)
    print((args.out / "summary.md").read_text())


if __name__ == "__main__":
    main()
