"""Builds the Dodge Ball MuJoCo model from ``assets/dodgeball.xml`` and parameters.

Variants come from editing the MJCF in code (as dm_control does), not from copied
XML files: the balls, their colours and contact sensors, the lane walls, the
launcher post, friction, time step and offscreen buffer size are set here.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import mujoco

from robopain.sim.assets import load_spec
from robopain.sim.imu import add_imu_sensors

ROBOT_BODY = "robot"
ROBOT_CAMERA = "robot_camera"
OVERVIEW_CAMERA = "overview"
WALL_HALF_THICKNESS = 0.05  # m, see assets/dodgeball.xml
WHEEL_MOTORS = ("wheel_left", "wheel_right")  # the actuators of assets/dodgeball.xml
IMU_POSITION = (0.0, 0.0, 0.01)  # m in the robot's frame: the chassis' centre

# Distinct ball colours (RGBA); more balls than listed get evenly spaced hues.
BALL_COLOURS: tuple[tuple[float, float, float, float], ...] = (
    (0.90, 0.10, 0.10, 1.0),  # red
    (0.10, 0.30, 0.95, 1.0),  # blue
    (0.95, 0.85, 0.10, 1.0),  # yellow
    (0.85, 0.15, 0.85, 1.0),  # magenta
    (0.10, 0.85, 0.90, 1.0),  # cyan
    (1.00, 0.50, 0.05, 1.0),  # orange
    (0.50, 0.15, 0.75, 1.0),  # purple
    (0.97, 0.97, 0.97, 1.0),  # white
)


def ball_colour(index: int) -> tuple[float, float, float, float]:
    """RGBA colour of ball ``index``: the fixed palette, then evenly spaced hues."""
    if index < len(BALL_COLOURS):
        return BALL_COLOURS[index]
    hue = (index * 0.618033988749895) % 1.0
    return (*colorsys.hsv_to_rgb(hue, 0.9, 0.9), 1.0)


@dataclass(frozen=True)
class SceneParameters:
    """What the scene builder needs; validated by the environment beforehand."""

    num_balls: int
    ball_radius: float
    ball_mass: float
    lane_half_width: float
    launch_distance: float
    launch_height: float
    physics_timestep: float
    floor_friction: float
    wheel_friction: float
    offscreen_width: int
    offscreen_height: int
    imu: bool = False


def ball_name(index: int) -> str:
    return f"ball{index}"


def build_model(params: SceneParameters) -> mujoco.MjModel:
    """Compile the Dodge Ball model for ``params``."""
    spec = load_spec("dodgeball.xml", params.physics_timestep, params.offscreen_width, params.offscreen_height)

    floor = spec.geom("floor")
    floor.friction = [params.floor_friction, *floor.friction[1:]]
    for side in WHEEL_MOTORS:  # each wheel's collision geom is named after its motor
        wheel = spec.geom(side)
        wheel.friction = [params.wheel_friction, *wheel.friction[1:]]
    for side, sign in (("wall_right", 1.0), ("wall_left", -1.0)):
        wall = spec.geom(side)
        wall.pos = [sign * (params.lane_half_width + WALL_HALF_THICKNESS), *wall.pos[1:]]
    launcher = spec.geom("launcher")
    post_half_height = max(params.launch_height - params.ball_radius, 0.01) / 2
    launcher.size = [launcher.size[0], post_half_height, 0]
    launcher.pos = [0.0, params.launch_distance + 2 * params.ball_radius, post_half_height]

    for index in range(params.num_balls):
        name = ball_name(index)
        # Parked far behind the launcher until launched (see DodgeBallEnv).
        body = spec.worldbody.add_body(name=name, pos=parking_position(index, params))
        body.gravcomp = 1.0  # hovers while parked; the env sets 0 at launch
        body.add_freejoint(name=name)
        body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[params.ball_radius, 0, 0],
            mass=params.ball_mass,
            rgba=list(ball_colour(index)),
            # condim 6 adds rolling friction so that balls on the floor come to rest.
            condim=6,
            friction=[0.6, 0.005, 0.01],
        )
        # Net contact force between the robot (whole subtree) and this ball,
        # computed by MuJoCo at every physics step: data = found + force (3).
        spec.add_sensor(
            name=f"{name}_contact",
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_XBODY,
            objname=ROBOT_BODY,
            reftype=mujoco.mjtObj.mjOBJ_BODY,
            refname=name,
            intprm=[CONTACT_SENSOR_DATA, CONTACT_SENSOR_REDUCE_NETFORCE, 1],
        )
    if params.imu:
        add_imu_sensors(spec, ROBOT_BODY, IMU_POSITION, WHEEL_MOTORS)
    return spec.compile()


# Contact sensor settings (MuJoCo's intprm for mjSENS_CONTACT): data bits found=1 |
# force=2, reduce mode 3 = net force over all matching contacts, one output slot.
CONTACT_SENSOR_DATA = 1 | 2
CONTACT_SENSOR_REDUCE_NETFORCE = 3
CONTACT_SENSOR_DIM = 4  # found, fx, fy, fz


def parking_position(index: int, params: SceneParameters) -> list[float]:
    """Where ball ``index`` waits before its launch: in a row far behind the launcher."""
    spacing = 3 * params.ball_radius
    return [
        (index - (params.num_balls - 1) / 2) * spacing,
        params.launch_distance + 20.0,
        params.ball_radius + 1.0,
    ]
