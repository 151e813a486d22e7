"""Shared test helpers."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

#: Fixtures shared across test folders (safe data, a trained detector, detector-labelled videos).
pytest_plugins = ["tests.fixtures"]

# The environment as the user had it, before importing robopain.sim (and through it
# MuJoCo) set MUJOCO_GL, LP_NUM_THREADS and PYOPENGL_PLATFORM in this process.
USER_ENVIRONMENT = dict(os.environ)

import robopain.sim  # noqa: E402,F401  (registers the environments, sets up headless GL)

if os.environ.get("PYTEST_XDIST_WORKER"):  # pytest -n: one torch thread per worker, so workers share the cores
    import torch

    torch.set_num_threads(1)


def run_python(code: str, env_overrides: dict[str, str | None] | None = None, timeout: float = 120):
    """Run ``code`` in a fresh interpreter (for import-time and GL behaviour)."""
    env = dict(USER_ENVIRONMENT)
    for key, value in (env_overrides or {}).items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=timeout)


@pytest.fixture
def python():
    return run_python
