"""What both MuJoCo benchmarks share: their cameras, rendering, closing and the unstable-physics exit."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from robopain.sim.checks import INSTABILITY_WARNINGS, as_camera_samples
from robopain.sim.render import CameraRenderer


class CameraEnv(gym.Env):
    """Base of :class:`~robopain.sim.dodgeball.DodgeBallEnv` and :class:`~robopain.sim.rotating_bar.RotatingBarEnv`.

    A subclass sets ``model``, ``data``, ``image_size``, ``render_size`` and
    ``camera_name`` (the observation camera), then calls :meth:`_make_cameras`; it
    keeps ``_last_observation`` (what a failed step returns) and ``_steps``.
    """

    camera_name: str
    overview_name: str = "overview"

    def _make_cameras(self, camera_observation: bool, render_mode: str | None, camera_samples: int = 0) -> None:
        """The observation camera and the third-person view; GL contexts are made on first use.

        ``camera_samples``: multisampling samples per pixel of every offscreen render
        (the scenes ship with 0, one sample at each pixel's centre).
        """
        self.camera_samples = as_camera_samples(camera_samples)
        self.model.vis.quality.offsamples = self.camera_samples  # read when a renderer makes its context
        self._camera = CameraRenderer(self.model, *self.image_size, self.camera_name) if camera_observation else None
        self._overview = CameraRenderer(self.model, *self.render_size, self.overview_name) if render_mode else None

    def render(self) -> np.ndarray | None:
        """Third-person RGB view, ``uint8 (height, width, 3)`` at ``render_size``."""
        if self._overview is None:
            gym.logger.warn("render() called without render_mode='rgb_array'; nothing to render")
            return None
        return self._overview.render(self.data)

    def render_camera(self) -> np.ndarray:
        """The observation camera's image for the current state, ``uint8 (H, W, 3)``."""
        if self._camera is None:
            self._camera = CameraRenderer(self.model, *self.image_size, self.camera_name)
        return self._camera.render(self.data)

    def close(self) -> None:
        for renderer in (self._camera, self._overview):
            if renderer is not None:
                renderer.close()

    def _physics_failure(self, info: dict[str, Any]):
        """End the episode after MuJoCo met unstable physics: truncated, the last valid
        observation, ``info["physics_unstable"]`` and a message naming MuJoCo's warnings."""
        self._broken = True
        warnings = {w.name: int(self.data.warning[int(w)].number) for w in INSTABILITY_WARNINGS}
        warnings = {name: count for name, count in warnings.items() if count}
        info["physics_unstable"] = True
        info["physics_message"] = (
            f"MuJoCo reported unstable physics at step {self._steps}: {warnings or 'non-finite state'}"
        )
        gym.logger.warn(info["physics_message"] + "; episode truncated")
        return self._last_observation, 0.0, False, True, info
