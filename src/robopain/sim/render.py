"""A lazy, fork-safe MuJoCo camera renderer that shares its OpenGL context (headless: see
:mod:`robopain.sim.gl`).

:class:`CameraRenderer` creates its OpenGL context on first use, not at construction, and
makes a new one when it finds itself in a forked child, so an environment built in a parent
process can still be used after a fork.

Every camera renderer of a process whose model has the same compiled content (the same
scene built with the same settings: byte-identical MuJoCo binaries when the renderer is
made) and the same image size draws with one ``mujoco.Renderer``: one OpenGL context, one
MuJoCo render context (the model's meshes, textures and fonts uploaded once) and one
scene, which each render refills from its own model and data before drawing. A process
that steps several worlds of one scene (:mod:`robopain.sim.vector`) then holds one
context instead of one per world, and switches none between them. The images are those
of a renderer of its own (tested): the scene is rebuilt from the world's own model and data
at every render, so run-time changes to geom colours or sizes are drawn as they are; only
the uploaded assets (meshes, textures, height fields) are shared, which robopain's scenes
never change after compiling.
"""

from __future__ import annotations

import hashlib
import os
import weakref
from dataclasses import dataclass

import mujoco
import numpy as np

from robopain.sim.gl import RenderingUnavailableError, missing_gl_message

__all__ = ["CameraRenderer", "RenderingUnavailableError"]


def model_fingerprint(model: mujoco.MjModel) -> str:
    """A digest of ``model``'s compiled content (its MuJoCo binary, ``mj_saveModel``): equal
    for two models compiled from the same scene and settings, until either is changed."""
    buffer = np.empty(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    return hashlib.sha256(buffer.tobytes()).hexdigest()


@dataclass
class _Canvas:
    """A ``mujoco.Renderer`` of this process and how many camera renderers draw with it."""

    renderer: mujoco.Renderer
    users: int = 0


class _Canvases:
    """This process's shared ``mujoco.Renderer`` objects by (model fingerprint, height, width).

    Made anew in a forked child (the parent's contexts are not the child's to use or free)."""

    def __init__(self) -> None:
        self._pid = os.getpid()
        self._by_key: dict[tuple[str, int, int], _Canvas] = {}

    def _here(self) -> dict[tuple[str, int, int], _Canvas]:
        if self._pid != os.getpid():  # inherited by a fork: forget, do not free, the parent's
            self._pid, self._by_key = os.getpid(), {}
        return self._by_key

    def acquire(self, key: tuple[str, int, int], model: mujoco.MjModel) -> mujoco.Renderer:
        canvases = self._here()
        canvas = canvases.get(key)
        if canvas is None:
            try:
                canvas = _Canvas(mujoco.Renderer(model, key[1], key[2]))
            except Exception as error:  # noqa: BLE001 - every backend fails differently
                raise RenderingUnavailableError(missing_gl_message(error)) from error
            canvases[key] = canvas
        canvas.users += 1
        return canvas.renderer

    def release(self, key: tuple[str, int, int]) -> None:
        """One user fewer of ``key``'s renderer; the last one frees it."""
        canvases = self._here()
        canvas = canvases.get(key)
        if canvas is None:
            return
        canvas.users -= 1
        if canvas.users <= 0:
            del canvases[key]
            canvas.renderer.close()

    def count(self) -> int:
        """Renderers (OpenGL contexts) this process holds."""
        return len(self._here())


_CANVASES = _Canvases()


def shared_renderer_count() -> int:
    """How many OpenGL contexts this process's camera renderers hold between them."""
    return _CANVASES.count()


class CameraRenderer:
    """Renders one MuJoCo camera to ``uint8`` RGB arrays of shape ``(height, width, 3)``.

    Args:
        model: the compiled model; its offscreen buffer (``visual.global.offwidth``
            and ``offheight``) must be at least ``width`` x ``height``.
        height: image height in pixels.
        width: image width in pixels.
        camera: name of the camera to render.
    """

    def __init__(self, model, height: int, width: int, camera: str) -> None:
        if model.vis.global_.offwidth < width or model.vis.global_.offheight < height:
            raise ValueError(
                f"offscreen buffer {model.vis.global_.offwidth}x{model.vis.global_.offheight} "
                f"is smaller than the requested image {width}x{height}"
            )
        camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if camera_id < 0:
            raise ValueError(f"the model has no camera {camera!r}")
        self._model = model
        self.height = height
        self.width = width
        self.camera = camera
        self._view = mujoco.MjvCamera()
        self._view.type, self._view.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, camera_id
        self._option = mujoco.MjvOption()
        self._key = (model_fingerprint(model), height, width)  # now: before the env changes its model
        self._renderer: mujoco.Renderer | None = None
        self._owner_pid: int | None = None
        self._release: weakref.finalize | None = None  # gives the shared renderer back, once

    def _ensure_renderer(self) -> mujoco.Renderer:
        if self._renderer is not None and self._owner_pid == os.getpid():
            return self._renderer
        # In a forked child the inherited renderer belongs to the parent: drop the
        # reference without releasing it and draw with one of this process's.
        self._renderer = None
        if self._release is not None:
            self._release.detach()
        self._renderer = _CANVASES.acquire(self._key, self._model)
        self._owner_pid = os.getpid()
        # given back by close(), or when this object is collected unclosed (not at exit: the
        # process's end frees every context)
        self._release = weakref.finalize(self, _CANVASES.release, self._key)
        self._release.atexit = False
        return self._renderer

    def render(self, data) -> np.ndarray:
        """Render the camera for the current state of ``data`` (``mujoco.MjData``)."""
        renderer = self._ensure_renderer()
        mujoco.mjv_updateScene(
            self._model, data, self._option, None, self._view, mujoco.mjtCatBit.mjCAT_ALL, renderer.scene
        )
        return renderer.render()

    def close(self) -> None:
        """Stop drawing with the shared renderer (freed with its last user, in the process
        that made it)."""
        if self._release is not None and self._owner_pid == os.getpid():
            self._release()
        self._renderer, self._release = None, None
