"""Ball launch schedule and sampling for Dodge Ball (thesis sections 1.5 and 3.2).

Each ball starts at a Gaussian position around the launch point and is fired in
projectile motion toward the robot's starting position: the nominal velocity is
the ballistic one that reaches the aim point after ``horizontal distance / speed``
seconds, and a uniform random offset in x, y and z is added to it, so that a
stationary robot is hit by some balls and missed by others.

Where the nominal velocity is aimed from is a choice (``BallLaunch.aim_from``). From
each ball's own start (the default), the start's offset cancels out and only the
velocity offset decides hit or miss, which the body camera sees only as the ball's
path bends away, by under a pixel early in the flight. From the launch point, every
ball gets the same nominal velocity and its start offset carries through to where it
arrives: the thesis' "random normal position ... and random uniform velocity" (section
3.2) drawn independently, under which the start, seen from the first frame, can
decide much of the outcome.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

GRAVITY = 9.81  # m/s^2, MuJoCo's default |g|


def _require(condition: bool, name: str, message: str) -> None:
    if not condition:
        raise ValueError(f"invalid launch config: {name} {message}")


@dataclass(frozen=True)
class BallLaunch:
    """Where, when and how hard the balls are fired.

    Coordinates are world metres with the robot starting at the origin, +y toward
    the launch area and +z up.
    """

    distance: float = 4.0
    """Launch point's distance from the robot's start along +y (m)."""
    height: float = 0.5
    """Launch point's height above the floor (m)."""
    position_std: tuple[float, float, float] = (0.4, 0.2, 0.1)
    """Standard deviation of the initial ball position around the launch point, x y z (m)."""
    speed: float = 3.5
    """Nominal horizontal speed toward the aim point (m/s); sets the flight time."""
    velocity_spread: tuple[float, float, float] = (0.15, 0.5, 0.4)
    """Half-width of the uniform velocity offset added to the nominal velocity, x y z (m/s)."""
    aim_height: float = 0.06
    """Height of the aim point above the floor (m): about the robot's body centre."""
    interval: float = 0.0
    """Time between consecutive launches (s); 0 fires every ball at t=0."""
    aim: Literal["start", "robot"] = "start"
    """``"start"``: every ball is aimed at the robot's starting position (the thesis);
    ``"robot"``: each ball is aimed, when it launches, at where the robot is then (a
    tracking launcher: with ``interval > 0`` a robot that keeps driving one way ends
    up at an end wall under fire)."""
    aim_from: Literal["ball", "launch_point"] = "ball"
    """Where the nominal velocity is aimed from: ``"ball"``, each ball's own start (its
    position offset cancels out); ``"launch_point"``, the launch point, for every ball (its
    position offset carries through to where it arrives; see the module docstring)."""
    start_time: float = 0.0
    """Time of the first launch (s)."""
    ball_radius: float = 0.07
    """Ball radius (m)."""
    ball_mass: float = 0.25
    """Ball mass (kg)."""

    def __post_init__(self) -> None:
        _require(self.distance > 0, "distance", f"must be > 0 m, got {self.distance}")
        _require(self.height >= 0, "height", f"must be >= 0 m, got {self.height}")
        _require(self.speed > 0, "speed", f"must be > 0 m/s, got {self.speed}")
        _require(self.interval >= 0, "interval", f"must be >= 0 s, got {self.interval}")
        _require(self.aim in ("start", "robot"), "aim", f"must be 'start' or 'robot', got {self.aim!r}")
        _require(
            self.aim_from in ("ball", "launch_point"),
            "aim_from",
            f"must be 'ball' or 'launch_point', got {self.aim_from!r}",
        )
        _require(self.start_time >= 0, "start_time", f"must be >= 0 s, got {self.start_time}")
        _require(self.ball_radius > 0, "ball_radius", f"must be > 0 m, got {self.ball_radius}")
        _require(self.ball_mass > 0, "ball_mass", f"must be > 0 kg, got {self.ball_mass}")
        for name in ("position_std", "velocity_spread"):
            value = getattr(self, name)
            _require(
                len(value) == 3 and all(np.isfinite(v) and v >= 0 for v in value),
                name,
                f"must be three finite values >= 0, got {value}",
            )
        for name in ("distance", "height", "speed", "aim_height", "interval", "start_time"):
            _require(bool(np.isfinite(getattr(self, name))), name, "must be finite")

    def launch_times(self, num_balls: int) -> np.ndarray:
        """Launch time of each ball (s), shape ``(num_balls,)``."""
        return self.start_time + self.interval * np.arange(num_balls, dtype=np.float64)


@dataclass(frozen=True)
class LaunchDraw:
    """Initial ball states drawn for one episode.

    Attributes:
        positions: ``(num_balls, 3)`` initial ball centres (m).
        velocities: ``(num_balls, 3)`` initial ball velocities (m/s), aimed at ``aim_xy``.
        velocity_offsets: ``(num_balls, 3)`` the random part of ``velocities`` (m/s), to
            re-aim a ball at launch time (:func:`aimed_velocities`).
        aim_origins: ``(num_balls, 3)`` the points the nominal velocities are aimed from (m):
            ``positions``, or the launch point for every ball (``BallLaunch.aim_from``).
    """

    positions: np.ndarray
    velocities: np.ndarray
    velocity_offsets: np.ndarray
    aim_origins: np.ndarray


def draw_launch(
    launch: BallLaunch, num_balls: int, aim_xy: tuple[float, float], rng: np.random.Generator
) -> LaunchDraw:
    """Draw the initial positions and velocities of ``num_balls`` balls.

    Args:
        launch: the launch configuration.
        num_balls: number of balls.
        aim_xy: the point on the floor plane the balls are aimed at (m), normally the
            robot's starting position.
        rng: the episode's random generator.
    """
    centre = np.array([aim_xy[0], aim_xy[1] + launch.distance, launch.height])
    positions = centre + rng.normal(size=(num_balls, 3)) * np.asarray(launch.position_std)
    positions[:, 2] = np.maximum(positions[:, 2], launch.ball_radius)
    spread = np.asarray(launch.velocity_spread)
    offsets = rng.uniform(-1.0, 1.0, size=(num_balls, 3)) * spread
    origins = positions.copy() if launch.aim_from == "ball" else np.tile(centre, (num_balls, 1))
    velocities = aimed_velocities(launch, origins, aim_xy) + offsets
    return LaunchDraw(positions=positions, velocities=velocities, velocity_offsets=offsets, aim_origins=origins)


def aimed_velocities(launch: BallLaunch, positions: np.ndarray, aim_xy: tuple[float, float]) -> np.ndarray:
    """Nominal ballistic velocities ``(N, 3)`` (m/s) from ``positions`` ``(N, 3)`` (the aim
    origins, :attr:`LaunchDraw.aim_origins`) to the aim point above ``aim_xy`` at
    ``launch.aim_height``, at horizontal speed ``launch.speed``."""
    positions = np.atleast_2d(positions)
    aim = np.array([aim_xy[0], aim_xy[1], launch.aim_height])
    offset = aim - positions
    horizontal = np.linalg.norm(offset[:, :2], axis=1)
    flight_time = horizontal / launch.speed
    nominal = np.empty_like(offset)
    nominal[:, :2] = offset[:, :2] / flight_time[:, None]
    nominal[:, 2] = (offset[:, 2] + 0.5 * GRAVITY * flight_time**2) / flight_time
    return nominal


TRACKING_LAUNCH = BallLaunch(interval=0.6, aim="robot")
"""The refined eight-ball schedule (``robopain/DodgeBall8Tracking-v0``): balls 0.6 s
apart, each aimed at the robot's position when it launches."""
