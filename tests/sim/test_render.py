"""Camera renderers of one scene share one OpenGL context and still draw each world's own image."""

from __future__ import annotations

import gc

import mujoco
import numpy as np
import pytest

from robopain.sim import DodgeBallEnv, RotatingBarEnv
from robopain.sim.render import CameraRenderer, model_fingerprint, shared_renderer_count


def own_image(env, camera: str = "robot_camera", size: tuple[int, int] = (64, 64)) -> np.ndarray:
    """``env``'s camera image drawn by a ``mujoco.Renderer`` of its own."""
    with mujoco.Renderer(env.model, *size) as renderer:
        renderer.update_scene(env.data, camera=camera)
        return renderer.render()


@pytest.fixture(autouse=True)
def no_contexts_left_behind():
    gc.collect()
    before = shared_renderer_count()
    yield
    gc.collect()
    assert shared_renderer_count() == before


def test_worlds_of_one_scene_share_a_context_and_each_gets_its_own_image():
    envs = [DodgeBallEnv(8) for _ in range(3)]
    try:
        before = shared_renderer_count()
        images = [env.reset(seed=k)[0]["image"] for k, env in enumerate(envs)]
        assert shared_renderer_count() == before + 1
        for step in range(40):
            images = [env.step((step + k) % 5)[0]["image"] for k, env in enumerate(envs)]
        for env, image in zip(envs, images, strict=True):
            np.testing.assert_array_equal(image, own_image(env))
        assert not np.array_equal(images[0], images[1])  # different worlds, different pictures
    finally:
        for env in envs:
            env.close()


def test_scenes_that_differ_get_contexts_of_their_own():
    envs = [DodgeBallEnv(1), DodgeBallEnv(8), DodgeBallEnv(1, camera_samples=4), DodgeBallEnv(1, image_size=32)]
    bar = RotatingBarEnv()
    try:
        before = shared_renderer_count()
        for k, env in enumerate(envs):
            observation, _ = env.reset(seed=k)
            np.testing.assert_array_equal(observation["image"], own_image(env, size=env.image_size))
        observation, _ = bar.reset(seed=0)
        np.testing.assert_array_equal(observation["image"], own_image(bar, bar.camera_name, bar.image_size))
        assert shared_renderer_count() == before + 5
    finally:
        for env in [*envs, bar]:
            env.close()


def test_a_change_to_one_worlds_colours_is_drawn_in_that_world_only():
    a, b = DodgeBallEnv(1), DodgeBallEnv(1)
    try:
        a.reset(seed=0)
        b.reset(seed=0)
        a.model.geom_rgba[:, :3] = 1.0  # everything white in world a
        image_a, image_b = a.render_camera(), b.render_camera()
        np.testing.assert_array_equal(image_a, own_image(a))
        np.testing.assert_array_equal(image_b, own_image(b))
        assert not np.array_equal(image_a, image_b)
    finally:
        a.close()
        b.close()


def test_the_last_user_frees_the_context_and_a_collected_env_gives_it_back():
    before = shared_renderer_count()
    a, b = DodgeBallEnv(1), DodgeBallEnv(1)
    a.reset(seed=0)
    b.reset(seed=0)
    assert shared_renderer_count() == before + 1
    a.close()
    a.close()  # twice is harmless
    assert shared_renderer_count() == before + 1  # b still draws with it
    np.testing.assert_array_equal(b.render_camera(), own_image(b))
    del b  # never closed
    gc.collect()
    assert shared_renderer_count() == before


def test_equal_scenes_have_equal_fingerprints_and_a_changed_model_another():
    a, b = DodgeBallEnv(8, camera_observation=False), DodgeBallEnv(8, camera_observation=False)
    assert model_fingerprint(a.model) == model_fingerprint(b.model)
    b.model.geom_rgba[0, 0] = 0.123 if b.model.geom_rgba[0, 0] != 0.123 else 0.321
    assert model_fingerprint(a.model) != model_fingerprint(b.model)


def test_a_missing_camera_is_named():
    env = DodgeBallEnv(1, camera_observation=False)
    with pytest.raises(ValueError, match="no camera 'nope'"):
        CameraRenderer(env.model, 64, 64, "nope")


DRAW_IN_A_FORKED_CHILD = """
import multiprocessing, numpy as np
from robopain.sim import DodgeBallEnv
from robopain.sim.render import shared_renderer_count
env = DodgeBallEnv(8)
parent_image = env.reset(seed=0)[0]["image"]  # the parent has a context
def child(queue):
    queue.put((env.render_camera(), shared_renderer_count()))
    env.close()
context = multiprocessing.get_context("fork")
queue = context.Queue()
process = context.Process(target=child, args=(queue,))
process.start()
child_image, child_contexts = queue.get(timeout=120)
process.join(timeout=60)
assert process.exitcode == 0 and child_contexts == 1
assert np.array_equal(child_image, parent_image) and np.array_equal(env.render_camera(), parent_image)
env.close()
assert shared_renderer_count() == 0
print("ok")
"""


def test_a_forked_child_draws_with_a_context_of_its_own(python):
    result = python(DRAW_IN_A_FORKED_CHILD, timeout=180)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip().endswith("ok")
