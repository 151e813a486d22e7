"""A lazy, fork-safe MuJoCo camera renderer (headless: see :mod:`robopain.sim.gl`).

:class:`CameraRenderer` creates its OpenGL context on first use, not at
construction, and makes a new one when it finds itself in a forked child, so an
environment built in a parent process can still be used after a fork.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from robopain.sim.gl import RenderingUnavailableError, missing_gl_message

__all__ = ["CameraRenderer", "RenderingUnavailableError"]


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
        self._model = model
        self.height = height
        self.width = width
        self.camera = camera
        self._renderer = None
        self._owner_pid: int | None = None

    def _ensure_renderer(self):
        if self._renderer is not None and self._owner_pid == os.getpid():
            return self._renderer
        # In a forked child the inherited context belongs to the parent: drop the
        # reference without freeing it and make a context of our own.
        self._renderer = None
        try:
            self._renderer = mujoco.Renderer(self._model, self.height, self.width)
        except Exception as error:  # noqa: BLE001 - every backend fails differently
            raise RenderingUnavailableError(missing_gl_message(error)) from error
        self._owner_pid = os.getpid()
        return self._renderer

    def render(self, data) -> np.ndarray:
        """Render the camera for the current state of ``data`` (``mujoco.MjData``)."""
        renderer = self._ensure_renderer()
        renderer.update_scene(data, camera=self.camera)
        return renderer.render()

    def close(self) -> None:
        """Free the OpenGL context (only if this process created it)."""
        if self._renderer is not None and self._owner_pid == os.getpid():
            self._renderer.close()
        self._renderer = None
