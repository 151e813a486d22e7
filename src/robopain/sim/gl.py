"""Headless OpenGL for MuJoCo: the defaults set before MuJoCo is imported, and its errors.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when ``mujoco`` is first imported,
and Mesa's llvmpipe reads ``LP_NUM_THREADS`` when it creates its screen.
:mod:`robopain.sim` therefore calls :func:`configure_headless_gl` before it imports
MuJoCo, and this module imports no MuJoCo itself:

* ``MUJOCO_GL=egl`` unless the user already chose a backend (their value is kept);
* ``LP_NUM_THREADS=0`` unless set: llvmpipe's worker threads are slower at 64x64
  images, and a process forked after its parent made an EGL context with worker
  threads hangs when it makes its own (this is what ``AsyncVectorEnv`` does with
  the default ``fork`` start method).
"""

from __future__ import annotations

import os
import sys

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


def _use_egl_in_loaded_mujoco() -> None:
    # imported here, not above: only for a MuJoCo the user loaded first, and only where it has EGL
    try:
        from mujoco.egl import GLContext as EGLContext
        from mujoco.rendering.classic import gl_context
    except ImportError:  # no EGL here, or another MuJoCo layout: the renderer's error explains
        return
    gl_context.GLContext = EGLContext


def missing_gl_message(error: BaseException) -> str:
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
