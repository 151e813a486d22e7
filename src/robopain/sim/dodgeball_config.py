"""Every setting of a Dodge Ball env, in one frozen dataclass that checks itself (no MuJoCo).

``DodgeBallEnv(num_balls, **settings)`` builds a :class:`DodgeBallConfig` from its
arguments first, so that a bad value is refused, naming the setting, before any model is
built; :class:`robopain.bodies.DodgeBallBody` checks its values the same way without an env.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from robopain.sim.checks import (
    PHYSICS_TIMESTEP,
    ControlTiming,
    as_image_size,
    require_positive,
    require_time_limit,
    substeps_of,
)
from robopain.sim.imu import ImuNoise, as_imu_noise
from robopain.sim.launch import BallLaunch

RewardMode = Literal["none", "ground_truth_hits"]
RENDER_MODES = ("rgb_array",)
START_WALL_CLEARANCE = 0.2  # m: the farthest start (start_x_spread) keeps this far from an end wall
MAX_LANE_TILT = 20.0
"""Largest ``lane_tilt`` (degrees): a slope the robot's wheels can still climb."""
MAX_REST_SPEED = 1000.0
"""Largest ``rest_speed`` (m/s): far beyond any ball's speed, and small enough to square."""


@dataclass(frozen=True)
class DodgeBallConfig(ControlTiming):
    """The settings of :class:`robopain.sim.dodgeball.DodgeBallEnv` (its docstring says what
    each does); sizes in m, speeds in m/s, times in s. ``image_size`` / ``render_size`` are
    stored as ``(height, width)``; ``launch=None`` is the benchmark's :class:`BallLaunch` and
    ``imu_noise=None`` (or a dict of its fields) an :class:`~robopain.sim.imu.ImuNoise`."""

    num_balls: int = 1
    image_size: int | tuple[int, int] = 64
    camera_observation: bool = True
    camera_samples: int = 0
    wheel_encoders: bool = False
    imu: bool = False
    imu_noise: ImuNoise | None = None
    control_period: float = 0.025
    physics_timestep: float = PHYSICS_TIMESTEP
    max_wheel_speed: float = 0.5
    wheel_speed_noise: float = 0.2
    floor_friction: float = 0.8
    wheel_friction: float = 1.0
    lane_tilt: float = 0.0
    lane_half_width: float = 1.5
    start_x_spread: float = 0.0
    launch: BallLaunch = field(default_factory=BallLaunch)
    time_limit: float = 6.0
    pass_distance: float = 2.5
    rest_speed: float = 0.1
    reward: RewardMode = "none"
    render_mode: str | None = None
    render_size: int | tuple[int, int] = (240, 320)

    def __post_init__(self) -> None:
        balls = self.num_balls
        if not isinstance(balls, (int, np.integer)) or isinstance(balls, bool) or balls < 0:
            raise ValueError(f"num_balls must be an integer >= 0, got {balls!r}")
        object.__setattr__(self, "image_size", as_image_size(self.image_size, "image_size"))
        object.__setattr__(self, "imu_noise", as_imu_noise(self.imu_noise))
        if not isinstance(self.imu, (bool, np.bool_)):
            raise ValueError(f"imu must be True or False, got {self.imu!r}")
        object.__setattr__(self, "render_size", as_image_size(self.render_size, "render_size"))
        for name in ("control_period", "physics_timestep", "max_wheel_speed", "floor_friction", "wheel_friction",
                     "lane_half_width", "time_limit", "pass_distance", "rest_speed"):  # fmt: skip
            require_positive(name, getattr(self, name))
        spread, most = self.start_x_spread, self.lane_half_width - START_WALL_CLEARANCE
        if not (math.isfinite(spread) and 0 <= spread < most):
            raise ValueError(
                f"start_x_spread must be >= 0 m and less than lane_half_width - {START_WALL_CLEARANCE} "
                f"= {most:g} m, got {spread!r}"
            )
        if self.rest_speed > MAX_REST_SPEED:
            raise ValueError(
                f"rest_speed must be at most {MAX_REST_SPEED:g} m/s (a speed below which a ball is at rest), "
                f"got {self.rest_speed!r}"
            )
        if not (math.isfinite(self.lane_tilt) and abs(self.lane_tilt) <= MAX_LANE_TILT):
            raise ValueError(
                f"lane_tilt must be an angle in [-{MAX_LANE_TILT:g}, {MAX_LANE_TILT:g}] degrees, got {self.lane_tilt!r}"
            )
        if not (math.isfinite(self.wheel_speed_noise) and self.wheel_speed_noise >= 0):
            raise ValueError(f"wheel_speed_noise must be a finite number >= 0, got {self.wheel_speed_noise!r}")
        substeps_of(self.control_period, self.physics_timestep)
        require_time_limit(self.time_limit, self.control_period)
        if self.reward not in ("none", "ground_truth_hits"):
            raise ValueError(f"reward must be 'none' or 'ground_truth_hits', got {self.reward!r}")
        if self.render_mode not in (None, *RENDER_MODES):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {self.render_mode!r}")
        if self.launch is None:
            object.__setattr__(self, "launch", BallLaunch())
        elif not isinstance(self.launch, BallLaunch):
            raise TypeError(f"launch must be a robopain.sim.BallLaunch, got {type(self.launch).__name__}")
