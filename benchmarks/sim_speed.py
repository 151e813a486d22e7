"""Dodge Ball speed and memory figures (the README's table comes from this script).

    python benchmarks/sim_speed.py [--seconds 2] [--rounds 3] [--json benchmarks/results/sim_speed.json]

Same measurements as ``robopain sim bench``; see :mod:`robopain.sim.bench`.
"""

from __future__ import annotations

import sys

from robopain.cli import main

if __name__ == "__main__":
    args = sys.argv[1:] or ["--json", "benchmarks/results/sim_speed.json"]
    sys.exit(main(["sim", "bench", *args]))
