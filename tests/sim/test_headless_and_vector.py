"""Headless GL set-up, its errors, and vector envs (run in fresh interpreters)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

STEP_ASYNC_AFTER_PARENT_RENDERED = """
import gymnasium as gym, numpy as np, robopain.sim
env = gym.make("robopain/DodgeBall-v0")
observation, _ = env.reset(seed=0)          # the parent has made an EGL context
assert observation["image"].std() > 0
envs = gym.make_vec("robopain/DodgeBall-v0", num_envs=2, vectorization_mode="async")  # default start method
observations, _ = envs.reset(seed=0)
for _ in range(30):
    observations, rewards, terminated, truncated, infos = envs.step(np.array([0, 4]))
assert observations["image"].shape == (2, 64, 64, 3) and observations["image"].std() > 0
assert not np.array_equal(observations["state"][0], observations["state"][1])
envs.close()
print("ok")
"""


def test_async_make_vec_works_after_the_parent_has_rendered(python):
    result = python(STEP_ASYNC_AFTER_PARENT_RENDERED, timeout=180)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip().endswith("ok")


def test_sync_make_vec_steps_both_envs():
    envs = gym.make_vec("robopain/DodgeBall8-v0", num_envs=2, vectorization_mode="sync")
    observations, _ = envs.reset(seed=3)
    for _ in range(10):
        observations, rewards, terminated, truncated, infos = envs.step(np.array([1, 3]))
    assert observations["image"].shape == (2, 64, 64, 3)
    assert infos["hit_balls"].shape == (2, 8)
    envs.close()


@pytest.mark.parametrize("preset, expected", [(None, "egl"), ("osmesa", "osmesa"), ("disable", "disable")])
def test_mujoco_gl_defaults_to_egl_and_a_user_value_is_kept(python, preset, expected):
    result = python(
        "import os, robopain.sim; print(os.environ['MUJOCO_GL'], os.environ['LP_NUM_THREADS'])", {"MUJOCO_GL": preset}
    )
    if preset == "osmesa" and result.returncode != 0:
        assert "libOSMesa" in result.stderr  # not installed here: the clear error instead
        return
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split() == [expected, "0"]


def test_importing_mujoco_first_still_renders_headless(python):
    code = (
        "import mujoco, robopain.sim, gymnasium as gym\n"
        "o, _ = gym.make('robopain/DodgeBall-v0').reset(seed=0)\n"
        "print(o['image'].std() > 0)"
    )
    result = python(code, {"MUJOCO_GL": None, "DISPLAY": None})
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "True"


def test_missing_gl_library_gives_a_clear_error_naming_it(python):
    # libOSMesa is not part of the project's set-up: asking for it must fail clearly.
    result = python("import robopain.sim", {"MUJOCO_GL": "osmesa"})
    if result.returncode == 0:
        pytest.skip("OSMesa is installed on this machine")
    assert "RenderingUnavailableError" in result.stderr
    assert "libOSMesa" in result.stderr and "apt-get install" in result.stderr


def test_without_any_gl_physics_still_runs_and_rendering_explains(python):
    code = """
from robopain.sim import DodgeBallEnv
from robopain.sim.render import RenderingUnavailableError
env = DodgeBallEnv(1, camera_observation=False); env.reset(seed=0); env.step(0)
try:
    DodgeBallEnv(1).reset(seed=0)
except RenderingUnavailableError as error:
    print("clear:", "MUJOCO_GL='disable'" in str(error))
"""
    result = python(code, {"MUJOCO_GL": "disable"})
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "clear: True"
