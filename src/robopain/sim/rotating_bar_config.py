"""Every setting of a Rotating Bar env, in one frozen dataclass that checks itself (no MuJoCo).

``RotatingBarEnv(num_arms, **settings)`` builds a :class:`RotatingBarConfig` from its
arguments first, so that a bad value is refused, naming the setting, before any model is
built; :class:`robopain.bodies.ArmBody` checks its values the same way without an env.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from robopain.sim.checks import (
    PHYSICS_TIMESTEP,
    ControlTiming,
    as_image_size,
    finite_tuple,
    require_finite,
    require_positive,
    require_time_limit,
    substeps_of,
)
from robopain.sim.imu import ImuNoise, as_imu_noise
from robopain.sim.reach_tasks import TASK_LEVELS, ReachTask, TaskLevel, Workspace, make_reach_task
from robopain.sim.rotating_bar_scene import PEDESTAL_RADIUS, TURRET_HEIGHT

RENDER_MODES = ("rgb_array",)
ARM_CLEARANCE = 0.05  # m between the bar's sweep and an arm's pedestal
MIN_BAR_SIZE = 1e-3
"""The smallest length, width or thickness of the bar (m): below it MuJoCo cannot give it a mass."""


@dataclass(frozen=True)
class RotatingBarConfig(ControlTiming):
    """The settings of :class:`robopain.sim.rotating_bar.RotatingBarEnv` (its docstring says
    what each does); sizes in m, angles in rad, times in s. Tuples are stored as floats and
    ``image_size`` / ``render_size`` as ``(height, width)``."""

    num_arms: int = 1
    task: TaskLevel = "fixed"
    image_size: int | tuple[int, int] = 64
    camera_observation: bool = True
    camera_samples: int = 0
    observe_bar: bool = False
    bar: bool = True
    imu: bool = False
    imu_noise: ImuNoise | None = None
    bar_angular_velocity: float = 1.5
    bar_angular_acceleration: float = 0.0
    bar_max_angular_velocity: float = 6.0
    bar_initial_angle: float | None = None
    bar_length: float = 0.7
    bar_width: float = 0.04
    bar_thickness: float = 0.04
    bar_height: float = 0.3
    bar_pivot: tuple[float, float] = (0.5, 0.0)
    link_lengths: tuple[float, float, float] = (0.35, 0.3, 0.1)
    base_height: float = 0.15
    arm_spacing: float = 0.6
    joint_noise: float = 0.02
    initial_noise: float = 0.05
    target_position: tuple[float, float, float] = (0.45, 0.2, 0.3)
    num_targets: int = 3
    target_orbit_radius: float = 0.1
    target_orbit_speed: float = 0.6
    success_radius: float = 0.05
    hold_time: float = 0.2
    distance_weight: float = 1.0
    success_bonus: float = 10.0
    control_period: float = 0.025
    physics_timestep: float = PHYSICS_TIMESTEP
    time_limit: float = 8.0
    render_mode: str | None = None
    render_size: int | tuple[int, int] = (240, 320)

    def __post_init__(self) -> None:
        if self.num_arms not in (1, 2) or isinstance(self.num_arms, bool):
            raise ValueError(f"num_arms must be 1 or 2, got {self.num_arms!r}")
        if self.task not in TASK_LEVELS:
            raise ValueError(f"task must be one of {TASK_LEVELS}, got {self.task!r}")
        self._set("image_size", as_image_size(self.image_size, "image_size"))
        self._set("imu_noise", as_imu_noise(self.imu_noise))
        if not isinstance(self.imu, (bool, np.bool_)):
            raise ValueError(f"imu must be True or False, got {self.imu!r}")
        self._set("render_size", as_image_size(self.render_size, "render_size"))
        for name in ("bar_max_angular_velocity", "bar_length", "bar_width", "bar_thickness", "bar_height",
                     "base_height", "arm_spacing", "target_orbit_radius", "success_radius", "hold_time",
                     "control_period", "physics_timestep", "time_limit"):  # fmt: skip
            require_positive(name, getattr(self, name))
        for name in ("bar_length", "bar_width", "bar_thickness"):
            if getattr(self, name) < MIN_BAR_SIZE:
                raise ValueError(
                    f"{name} must be at least {MIN_BAR_SIZE} m (MuJoCo needs a mass), got {getattr(self, name)!r}"
                )
        for name in ("bar_angular_velocity", "bar_angular_acceleration", "target_orbit_speed", "distance_weight",
                     "success_bonus"):  # fmt: skip
            require_finite(name, getattr(self, name))
        for name in ("joint_noise", "initial_noise"):
            require_finite(name, getattr(self, name), minimum=0)
        if self.bar_initial_angle is not None and not math.isfinite(self.bar_initial_angle):
            raise ValueError(f"bar_initial_angle must be a finite angle in rad or None, got {self.bar_initial_angle!r}")
        self._set("link_lengths", finite_tuple("link_lengths", self.link_lengths, 3, positive=True))
        self._set("bar_pivot", finite_tuple("bar_pivot", self.bar_pivot, 2))
        self._set("target_position", finite_tuple("target_position", self.target_position, 3))
        if not isinstance(self.num_targets, (int, np.integer)) or self.num_targets < 1:
            raise ValueError(f"num_targets must be an integer >= 1, got {self.num_targets!r}")
        substeps_of(self.control_period, self.physics_timestep)
        require_time_limit(self.time_limit, self.control_period)
        if self.render_mode not in (None, *RENDER_MODES):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {self.render_mode!r}")
        self._check_geometry()
        if self.task == "sequence":
            self.reach_task.draw(self.workspace, np.random.default_rng(0))  # refuses a sweep the arm cannot reach

    def _set(self, name: str, value: object) -> None:
        object.__setattr__(self, name, value)

    @property
    def arm_bases(self) -> tuple[tuple[float, float], ...]:
        """``(x, y)`` of each arm's base (m): the origin, or ``y = -/+ arm_spacing / 2`` for two arms."""
        if self.num_arms == 1:
            return ((0.0, 0.0),)
        return ((0.0, -self.arm_spacing / 2), (0.0, self.arm_spacing / 2))

    @property
    def shoulder_height(self) -> float:
        return self.base_height + TURRET_HEIGHT

    @property
    def reach(self) -> float:
        return float(sum(self.link_lengths))

    @property
    def workspace(self) -> Workspace:
        return Workspace(
            self.arm_bases, self.shoulder_height, self.reach, self.bar_pivot, self.bar_length, self.bar_height
        )

    @cached_property
    def reach_task(self) -> ReachTask:
        """The task object of ``task`` with these settings."""
        return make_reach_task(
            self.task, self.target_position, int(self.num_targets), self.target_orbit_radius, self.target_orbit_speed
        )

    @property
    def hold_steps(self) -> int:
        """Control steps the hand must stay on a target to reach it (at least one)."""
        return max(1, math.ceil(self.hold_time / self.control_period - 1e-9))

    def _check_geometry(self) -> None:
        """The bar must clear the pedestals and the floor, and the targets must be reachable."""
        if self.bar:
            pivot = self.bar_pivot
            sweep = math.hypot(self.bar_length / 2, self.bar_width / 2)
            for x, y in self.arm_bases:
                if math.hypot(pivot[0] - x, pivot[1] - y) < sweep + PEDESTAL_RADIUS + ARM_CLEARANCE:
                    raise ValueError(
                        f"the bar (sweep radius {sweep:.3f} m about {pivot}: half the diagonal of bar_length x "
                        f"bar_width) would hit the pedestal of an arm at ({x}, {y}); "
                        "move bar_pivot away, or shorten bar_length or bar_width"
                    )
            if self.bar_height - self.bar_thickness / 2 <= 0:
                raise ValueError(f"the bar must be above the floor: bar_height {self.bar_height} <= bar_thickness / 2")
        shoulder = np.array([0.0, 0.0, self.shoulder_height])
        if np.linalg.norm(np.asarray(self.target_position) - shoulder) > 0.95 * self.reach:
            raise ValueError(
                f"target_position {self.target_position} is out of the arm's reach ({self.reach:.2f} m from the "
                f"shoulder at height {self.shoulder_height:.2f} m: base_height + turret); move it closer, lower "
                "base_height or lengthen link_lengths"
            )
