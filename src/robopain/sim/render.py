"""Headless MuJoCo rendering: GL set-up and a lazy, fork-safe camera renderer.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when ``mujoco`` first creates a
context, and Mesa's llvmpipe reads ``LP_NUM_THREADS`` when it creates its screen.
:func:`configure_headless_gl` therefore runs when :mod:`robopain.sim` is imported,
before any renderer exists:

* ``MUJOCO_GL=egl`` unless the user already chose a backend (their value is kept);
* ``LP_NUM_THREADS=0`` unless set: llvmpipe's worker threads are slower at 64x64
  images, and a process forked after its parent made an EGL context with worker
  threads hangs when it makes its own (this is what ``AsyncVectorEnv`` does with
  the default ``fork`` start method).

:class:`CameraRenderer` creates its OpenGL context on first use, not at
construction, and makes a new one when it finds itself in a forked child, so an
environment built in a parent process can still be used after a fork.
"""

from __future__ import annotations

import os
import sys

import numpy as np

HEADLESS_GL_DEFAULTS: dict[str, str] = {"MUJOCO_GL": "egl", "LP_NUM_THREADS": "0"}


class RenderingUnavailableError(RuntimeError):
    """No OpenGL context could be created for offscreen rendering."""


def configure_headless_gl() -> None:
    """Set the headless rendering defaults that the user has not set themselves.

    If ``mujoco`` was imported before robopain with ``MUJOCO_GL`` unset, MuJoCo has
    already picked GLFW, which needs a display; without one, its renderer is pointed
    at the EGL context instead (what setting ``MUJOCO_GL=egl`` first would have done).
    """
    backend_was_chosen = "MUJOCO_GL" in os.environ
    for name, value in HEADLESS_GL_DEFAULTS.items():
        os.environ.setdefault(name, value)
    if not backend_was_chosen and "mujoco" in sys.modules and not os.environ.get("DISPLAY"):
        _use_egl_in_loaded_mujoco()


def import_mujoco():
    """Import ``mujoco``, turning a GL back-end failure at import time into a clear error.

    MuJoCo loads its OpenGL back-end when it is imported; a missing library (e.g.
    ``MUJOCO_GL=osmesa`` without libOSMesa) fails there with an unrelated-looking
    ``AttributeError`` from PyOpenGL.
    """
    try:
        import mujoco
    except ImportError:
        raise
    except Exception as error:  # noqa: BLE001 - PyOpenGL raises AttributeError, OSError, ...
        raise RenderingUnavailableError(_missing_gl_message(error)) from error
    return mujoco


def _use_egl_in_loaded_mujoco() -> None:
    try:
        from mujoco.egl import GLContext as EGLContext
        from mujoco.rendering.classic import gl_context
    except ImportError:  # no EGL here, or another MuJoCo layout: the renderer's error explains
        return
    gl_context.GLContext = EGLContext


def _missing_gl_message(error: BaseException) -> str:
    backend = os.environ.get("MUJOCO_GL", "")
    libraries = {
        "egl": (
            "libEGL.so.1 and Mesa's EGL driver (Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri)"
        ),
        "osmesa": "libOSMesa.so (Debian/Ubuntu: apt-get install libosmesa6)",
        "glx": "an X display and libGL.so.1 (set DISPLAY, or use MUJOCO_GL=egl)",
    }
    needed = libraries.get(backend.lower(), "a working OpenGL library for this backend")
    return (
        f"MuJoCo could not create an offscreen OpenGL context with MUJOCO_GL={backend!r}: "
        f"{type(error).__name__}: {error}. Headless rendering needs {needed}. "
        "robopain sets MUJOCO_GL=egl when it is unset; MUJOCO_GL=osmesa selects the "
        "OSMesa backend, and MUJOCO_GL=disable allows physics-only use "
        "(DodgeBallEnv(camera_observation=False)) without any GL."
    )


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
        import mujoco

        try:
            self._renderer = mujoco.Renderer(self._model, self.height, self.width)
        except Exception as error:  # noqa: BLE001 - every backend fails differently
            raise RenderingUnavailableError(_missing_gl_message(error)) from error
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
