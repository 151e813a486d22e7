"""Argument checks and physics-failure signals shared by the MuJoCo benchmarks."""

from __future__ import annotations

import math

import mujoco
import numpy as np

#: MuJoCo warnings after which it has reset the simulation itself.
INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


class PhysicsInstabilityError(RuntimeError):
    """The simulation blew up; the episode was truncated and needs a reset."""


def as_image_size(value: int | tuple[int, int], name: str) -> tuple[int, int]:
    size = (value, value) if isinstance(value, (int, np.integer)) else tuple(value)
    if len(size) != 2 or not all(isinstance(v, (int, np.integer)) and 8 <= v <= 4096 for v in size):
        raise ValueError(f"{name} must be an int or (height, width) of ints in [8, 4096], got {value!r}")
    return int(size[0]), int(size[1])


MAX_CAMERA_SAMPLES = 16
"""The most multisampling samples per pixel a camera may ask for."""


def as_camera_samples(value: int) -> int:
    """Validated multisampling samples per pixel: an int in ``[0, MAX_CAMERA_SAMPLES]``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value <= MAX_CAMERA_SAMPLES:
        raise ValueError(
            f"camera_samples must be an int in [0, {MAX_CAMERA_SAMPLES}] (0: one sample per pixel), got {value!r}"
        )
    return int(value)


def require_positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def require_finite(name: str, value: float, minimum: float | None = None) -> None:
    """``value`` must be a finite number, and at least ``minimum`` if one is given."""
    if not (isinstance(value, (int, float, np.floating)) and not isinstance(value, bool) and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be >= {minimum:g}, got {value!r}")


def finite_tuple(name: str, value, length: int, positive: bool = False) -> tuple[float, ...]:
    """``value`` as a tuple of ``length`` finite floats (all > 0 if ``positive``)."""
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be {length} numbers, got {value!r}") from error
    if len(out) != length or not all(math.isfinite(v) and (v > 0 or not positive) for v in out):
        kind = "positive finite" if positive else "finite"
        raise ValueError(f"{name} must be {length} {kind} numbers, got {value!r}")
    return out


PHYSICS_TIMESTEP = 0.005
"""Both benchmarks' default physics time step (s)."""
MIN_PHYSICS_TIMESTEP = 1e-5
"""The shortest physics time step an env may be asked for (s): 10 us, 500x finer than the default."""
MAX_PHYSICS_TIMESTEP = 0.05
"""The longest physics time step (s): beyond it the contacts of these scenes are not resolved."""
MAX_SUBSTEPS = 1000
"""The most physics steps one control step may take (e.g. a 25 ms control period at 25 us)."""
MAX_TIME_LIMIT = 3600.0
"""The longest episode an env may be asked for (s)."""


def substeps_of(control_period: float, physics_timestep: float) -> int:
    """Physics steps per control step; the control period must be a whole multiple of the time step,
    at most :data:`MAX_SUBSTEPS` of them."""
    require_positive("control_period", control_period)
    require_positive("physics_timestep", physics_timestep)
    if not MIN_PHYSICS_TIMESTEP <= physics_timestep <= MAX_PHYSICS_TIMESTEP:
        raise ValueError(
            f"physics_timestep must be in [{MIN_PHYSICS_TIMESTEP:g}, {MAX_PHYSICS_TIMESTEP:g}] s, "
            f"got {physics_timestep!r}"
        )
    ratio = control_period / physics_timestep
    if not ratio <= MAX_SUBSTEPS + 0.5:
        raise ValueError(
            f"control_period / physics_timestep must be at most {MAX_SUBSTEPS} physics steps per control step, "
            f"got {control_period} / {physics_timestep}"
        )
    substeps = round(ratio)
    if substeps < 1 or abs(substeps * physics_timestep - control_period) > 1e-9:
        raise ValueError(
            f"control_period ({control_period} s) must be a whole multiple of physics_timestep ({physics_timestep} s)"
        )
    return substeps


def require_time_limit(time_limit: float, control_period: float) -> int:
    """Control steps of an episode of ``time_limit`` s: a limit in (0, :data:`MAX_TIME_LIMIT`] s."""
    require_positive("time_limit", time_limit)
    if time_limit > MAX_TIME_LIMIT:
        raise ValueError(f"time_limit must be at most {MAX_TIME_LIMIT:g} s (an hour), got {time_limit!r}")
    return math.ceil(time_limit / control_period - 1e-9)


class ControlTiming:
    """The control steps of an env config with ``control_period``, ``physics_timestep`` and
    ``time_limit`` (s) fields (both envs' configs are one)."""

    control_period: float
    physics_timestep: float
    time_limit: float

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return substeps_of(self.control_period, self.physics_timestep)

    @property
    def max_steps(self) -> int:
        """Control steps of an episode that runs to the time limit."""
        return require_time_limit(self.time_limit, self.control_period)
