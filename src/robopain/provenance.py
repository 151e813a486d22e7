"""What code made a result: package and dependency versions, the git revision, the seeds."""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

import torch

import robopain

#: Distributions whose versions decide a run's numbers.
DEPENDENCIES = (
    "numpy", "mujoco", "gymnasium", "torch", "h5py", "matplotlib", "stable-baselines3", "sb3-contrib", "ray",
)  # fmt: skip


def versions() -> dict[str, str | None]:
    """Installed version of each dependency (None: not installed)."""
    found = {}
    for name in DEPENDENCIES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    return found


def git_revision(where: Path | None = None) -> dict[str, Any] | None:
    """``{"revision", "dirty"}`` of the git checkout holding ``where`` (default: this package's
    source), or None when it is not in one or git is missing."""
    where = where or Path(robopain.__file__).resolve().parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(where), *args], capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()

    try:
        revision = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None
    return {"revision": revision, "dirty": dirty}


#: CPU features that move the speed of torch's kernels the most.
VECTOR_FEATURES = ("avx2", "avx512f", "amx_tile")


def machine() -> dict[str, Any]:
    """What a timing ran on: the CPU model, its vector features among :data:`VECTOR_FEATURES`,
    the logical CPUs, Python and torch's thread count (benchmarks record it beside their figures)."""
    model, flags = platform.processor() or platform.machine(), set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name":
                model = value.strip()
            elif key.strip() == "flags":
                flags = set(value.split())
    except OSError:  # not Linux: the platform's processor string only
        pass
    return {
        "processor": model,
        "vector_features": [feature for feature in VECTOR_FEATURES if feature in flags],
        "logical_cpus": os.cpu_count(),
        "python": platform.python_version(),
        "torch_threads": torch.get_num_threads(),
    }


def provenance() -> dict[str, Any]:
    """robopain's version, Python, the platform, the dependencies' versions and the git revision."""
    return {
        "robopain": robopain.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "dependencies": versions(),
        "git": git_revision(),
    }


def seeds(config: Any, prefix: str = "") -> dict[str, Any]:
    """Every seed in a (nested) config dict: dotted key -> value, for keys named ``seed``/``seeds``
    or ending in ``_seed``."""
    found: dict[str, Any] = {}
    for key, value in config.items():
        if isinstance(value, dict):
            found |= seeds(value, f"{prefix}{key}.")
        elif key in ("seed", "seeds") or key.endswith("_seed"):
            found[prefix + key] = value
    return found
