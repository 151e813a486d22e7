"""What both MuJoCo benchmarks share: their cameras, rendering, closing, the physics of one
control step (its sub-steps, contact ground truth and instability check) and the
unstable-physics exit."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from robopain.sim.checks import INSTABILITY_WARNINGS, PhysicsInstabilityError, as_camera_samples
from robopain.sim.imu import ImuRecorder
from robopain.sim.render import CameraRenderer


class CameraEnv(gym.Env):
    """Base of :class:`~robopain.sim.dodgeball.DodgeBallEnv` and :class:`~robopain.sim.rotating_bar.RotatingBarEnv`.

    A subclass sets ``model``, ``data``, ``substeps``, ``image_size``, ``render_size`` and
    ``camera_name`` (the observation camera), then calls :meth:`_make_cameras` and
    :meth:`_bind_instability_warnings`; it keeps ``_last_observation`` (what a failed step
    returns), ``_steps``, ``_broken``, ``_tally`` (a :class:`~robopain.sim.contacts.ContactTally`)
    and, where contacts are graded, ``_contact_block`` (the contact sensors' rows, ``(strikers,
    CONTACT_SENSOR_DIM)``: found, then the force) and ``_contact_found`` (its first column);
    it defines ``_state()``.
    """

    camera_name: str
    overview_name: str = "overview"
    _imu: ImuRecorder | None = None
    """The physics-rate proprioception read at every sub-step, where the subclass has it."""

    def _make_cameras(self, camera_observation: bool, render_mode: str | None, camera_samples: int = 0) -> None:
        """The observation camera and the third-person view; GL contexts are made on first use.

        ``camera_samples``: multisampling samples per pixel of every offscreen render
        (the scenes ship with 0, one sample at each pixel's centre).
        """
        self.camera_samples = as_camera_samples(camera_samples)
        self.model.vis.quality.offsamples = self.camera_samples  # read when a renderer makes its context
        self._camera = CameraRenderer(self.model, *self.image_size, self.camera_name) if camera_observation else None
        self._overview = CameraRenderer(self.model, *self.render_size, self.overview_name) if render_mode else None
        self._camera_frame_wanted = True

    def _start_imu_episode(self) -> None:
        """At a reset (after the episode's generator is seeded): the IMU's noise for this episode,
        from a generator of its own spawned from the episode's seed, so that the IMU draws
        nothing from the generator the rest of the episode uses."""
        if self._imu is not None:
            self._imu.start_episode(np.random.default_rng(self.np_random.bit_generator.seed_seq.spawn(1)[0]))

    def _add_imu_window(self, observation: dict[str, np.ndarray], stepped: bool) -> None:
        """Put the IMU's window in ``observation`` (where there is an IMU): the sub-steps of the
        step just simulated (``stepped``), else every sub-step reading the sensors now."""
        if self._imu is None:
            return
        if not stepped:
            self._imu.fill()
        observation["imu"] = self._imu.window()

    def want_camera_frame(self, wanted: bool) -> None:
        """Whether :meth:`step` renders the observation camera (True, the default). While
        False, a step's observation carries an all-zero ``image`` instead of a rendered one
        and costs only its physics: for a caller that will not read those frames, such as a
        learner that looks only every few steps. :meth:`reset` always renders."""
        self._camera_frame_wanted = bool(wanted)

    def _camera_image(self, stepped: bool) -> np.ndarray:
        """The observation camera's image, ``uint8 (H, W, 3)``: rendered, or all zeros after a
        step (``stepped``) while :meth:`want_camera_frame` is off."""
        if stepped and not self._camera_frame_wanted:
            return np.zeros((*self.image_size, 3), dtype=np.uint8)
        return self._camera.render(self.data)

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

    def _bind_instability_warnings(self) -> None:
        """A view of MuJoCo's counters of the warnings after which it resets the simulation."""
        warning_ids = [int(w) for w in INSTABILITY_WARNINGS]
        assert warning_ids == list(range(warning_ids[0], warning_ids[-1] + 1))
        self._instability_warnings = self.data.warning.number[warning_ids[0] : warning_ids[-1] + 1]

    def _require_intact(self) -> None:
        if self._broken:
            raise PhysicsInstabilityError(
                "the physics became unstable in an earlier step (info['physics_unstable']); call reset()"
            )

    def _advance_physics(self, contact_possible: bool) -> np.ndarray | None:
        """One control step of physics (the controls already set): ``substeps`` MuJoCo steps,
        the contacts of each sub-step tallied when ``contact_possible``, else all in one call
        (one at a time, though, where an IMU reads every sub-step).

        Returns the new state, or None when MuJoCo met unstable physics (it resets the data
        and counts a warning) or the state is not finite.
        """
        model, data = self.model, self.data
        self._tally.start_step()
        imu = self._imu
        if contact_possible or imu is not None:
            found = self._contact_found if contact_possible else None
            for substep in range(self.substeps):
                mujoco.mj_step(model, data)
                if contact_possible and np.count_nonzero(found):
                    self._record_contacts()
                if imu is not None:
                    imu.record(substep)
        else:
            mujoco.mj_step(model, data, self.substeps)
        return self._stepped_state()

    def _stepped_state(self) -> np.ndarray | None:
        """Count the control step that has just been simulated and return its state, or None
        when MuJoCo met unstable physics or the state is not finite."""
        self._steps += 1
        state = self._state()
        # (Python's any and sum over lists: a fraction of numpy's per-call cost at these sizes)
        if any(self._instability_warnings.tolist()) or not math.isfinite(sum(state.tolist())):
            return None
        return state

    def _record_contacts(self) -> None:
        """One sub-step's contacts (the rare path: something is touching)."""
        force = np.linalg.norm(self._contact_block[:, 1:4], axis=1)
        self._tally.record(self._contact_found > 0, force, self.data.time, self.model.opt.timestep)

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
