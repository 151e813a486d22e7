"""The lower layers stay light: the package root, the recurrent cells and their sweeps load no simulator.

The import contracts themselves (layers, no cycles, pure-PyTorch cells) are checked by
``lint-imports`` in ``make lint``; these tests check what a user sees at run time, in a
fresh interpreter, where imports made inside functions count too.
"""

from __future__ import annotations

import pytest

LOADED = """
import os, sys
import {modules}
loaded = {{name.split(".")[0] for name in sys.modules}}
heavy = sorted(loaded & {{"mujoco", "OpenGL", "gymnasium", "stable_baselines3"}})
print(heavy, os.environ.get("MUJOCO_GL"), os.environ.get("LP_NUM_THREADS"))
"""


@pytest.mark.parametrize(
    "modules",
    [
        "robopain",
        "robopain.cells",
        "robopain.cells.benchmark.harness, robopain.cells.benchmark.report, robopain.cells.benchmark.mnist",
        "robopain.study.sweep, robopain.study.sweep_bench",  # what a Ray worker of a benchmark sweep loads
    ],
)
def test_the_root_and_the_cells_load_neither_mujoco_nor_opengl_nor_touch_the_gl_settings(python, modules):
    result = python(LOADED.format(modules=modules), {"MUJOCO_GL": None, "LP_NUM_THREADS": None})
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split() == ["[]", "None", "None"]


def test_the_simulator_package_sets_headless_gl_and_loads_mujoco(python):
    result = python(LOADED.format(modules="robopain.sim"), {"MUJOCO_GL": None, "LP_NUM_THREADS": None})
    assert result.returncode == 0, result.stderr[-2000:]
    assert "'mujoco'" in result.stdout and result.stdout.split()[-2:] == ["egl", "0"]
