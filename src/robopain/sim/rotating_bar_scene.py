"""Builds the Rotating Bar MuJoCo model from ``assets/rotating_bar.xml`` and parameters.

As for Dodge Ball, variants are made by editing the MJCF in code (dm_control's way),
not by copied XML files. Each arm is a fixed pedestal and a serial chain of four
hinges: base yaw (about +z), shoulder, elbow and wrist pitch (about -y of the turned
base, so positive angles lift the link), links of the given lengths, an end
effector (a yellow ball, site ``arm<k>_ee``) at the tip. Position servos drive the
joints with limited torque, and the links are gravity-compensated (as an arm
controller would do), so a bar strike knocks an arm off its commanded pose.

The bar is a box on a vertical hinge at ``bar_pivot``, at ``bar_height``, driven by
a velocity servo strong enough to sweep through an arm. Collision filtering makes
the bar the only thing an arm can touch: the arms' links pass through the floor,
the pedestals and each other (a safe episode, without the bar, is then free of
contacts; the scene is a benchmark of one noxious stimulus, not of self-collision). A contact sensor per arm
reports the net force between the bar and that arm's moving links at every
physics step (ground truth). Each arm's target is a mocap body with a visual-only
sphere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from robopain.sim.assets import load_spec
from robopain.sim.imu import add_imu_sensors

WORKSPACE_CAMERA = "workspace"
OVERVIEW_CAMERA = "overview"
BAR_BODY = "bar"
BAR_JOINT = "bar"
JOINTS_PER_ARM = 4
JOINT_NAMES: tuple[str, ...] = ("yaw", "shoulder", "elbow", "wrist")
#: Joint ranges (rad): base yaw, shoulder, elbow, wrist pitch.
JOINT_RANGES: tuple[tuple[float, float], ...] = (
    (-math.pi * 0.9, math.pi * 0.9),
    (-0.6, math.pi / 2),
    (-2.6, 2.6),
    (-2.0, 2.0),
)
#: Servo stiffness (N m / rad), joint damping (N m s / rad) and torque limit (N m) per joint.
SERVO_GAINS: tuple[float, ...] = (10.0, 14.0, 8.0, 3.0)
JOINT_DAMPING: tuple[float, ...] = (2.0, 2.2, 1.0, 0.25)
TORQUE_LIMITS: tuple[float, ...] = (6.0, 8.0, 5.0, 2.0)
LINK_RADII: tuple[float, ...] = (0.03, 0.025, 0.02)  # upper arm, forearm, hand (m)
LINK_DENSITY = 600.0  # kg/m^3 of the link capsules
HAND_RADIUS = 0.03  # m, the end effector's ball
PEDESTAL_RADIUS = 0.07  # m
TURRET_HEIGHT = 0.04  # m from the pedestal's top to the shoulder axis
BAR_DENSITY = 700.0  # kg/m^3
BAR_MOTOR_GAIN = 40.0  # N m s / rad
BAR_MOTOR_TORQUE = 150.0  # N m
CONTACT_SENSOR_DIM = 4  # found, fx, fy, fz
# Collision bits: geoms a and b collide when (a.contype & b.conaffinity) or (b.contype & a.conaffinity).
ARM_CONTYPE, ARM_CONAFFINITY = 2, 0  # arm links: touch nothing but the bar
BAR_CONTYPE, BAR_CONAFFINITY = 0, 2  # the bar: touches the arms only
# MuJoCo's intprm for mjSENS_CONTACT: data bits found=1 | force=2, reduce 3 = net force, one slot.
_CONTACT_SENSOR_INTPRM = [1 | 2, 3, 1]


@dataclass(frozen=True)
class BarSceneParameters:
    """What the scene builder needs; validated by the environment beforehand."""

    arm_bases: tuple[tuple[float, float], ...]  # (x, y) of each arm's pedestal (m)
    base_height: float  # pedestal height (m)
    link_lengths: tuple[float, float, float]  # upper arm, forearm, hand (m)
    bar: bool  # False: no bar (the safe scene)
    bar_pivot: tuple[float, float]  # (x, y) of the bar's vertical axis (m)
    bar_height: float  # height of the bar's centre line (m)
    bar_length: float  # full length (m), centred on the pivot
    bar_width: float  # horizontal thickness (m)
    bar_thickness: float  # vertical thickness (m)
    physics_timestep: float
    offscreen_width: int
    offscreen_height: int
    imu: bool = False  # an IMU on each arm's last link and a torque sensor on each joint


def arm_prefix(arm: int) -> str:
    return f"arm{arm}"


def joint_name(arm: int, joint: int) -> str:
    return f"{arm_prefix(arm)}_{JOINT_NAMES[joint]}"


def arm_motors(arm: int) -> tuple[str, ...]:
    """The servos of arm ``arm``, base to wrist (each named after its joint)."""
    return tuple(joint_name(arm, joint) for joint in range(JOINTS_PER_ARM))


def arm_imu_units(num_arms: int) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """Each arm's IMU as ``(prefix, motors)`` (:mod:`robopain.sim.imu`), arm by arm."""
    return tuple((f"{arm_prefix(arm)}_", arm_motors(arm)) for arm in range(num_arms))


def last_link(arm: int) -> str:
    """The body of arm ``arm``'s last link (the hand's), where its IMU sits."""
    return f"{arm_prefix(arm)}_link{len(JOINT_NAMES) - 1}"


def build_bar_model(params: BarSceneParameters) -> mujoco.MjModel:
    """Compile the Rotating Bar model for ``params``."""
    spec = load_spec("rotating_bar.xml", params.physics_timestep, params.offscreen_width, params.offscreen_height)
    for arm, base in enumerate(params.arm_bases):
        _add_arm(spec, arm, base, params)
        target = spec.worldbody.add_body(name=f"{arm_prefix(arm)}_target", mocap=True, pos=[0.3, 0.0, 0.3])
        target.add_geom(
            name=f"{arm_prefix(arm)}_target",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.025, 0, 0],
            material="target",
            contype=0,
            conaffinity=0,
            group=1,
        )
    if params.bar:
        _add_bar(spec, params)
    if params.imu:  # after every arm: the IMUs' readings are one block
        hand = params.link_lengths[-1]
        for arm, (prefix, motors) in enumerate(arm_imu_units(len(params.arm_bases))):
            add_imu_sensors(spec, last_link(arm), (hand / 2, 0.0, 0.0), motors, prefix=prefix)
    return spec.compile()


def _add_arm(spec: mujoco.MjSpec, arm: int, base: tuple[float, float], params: BarSceneParameters) -> None:
    prefix = arm_prefix(arm)
    pedestal = spec.worldbody.add_body(name=f"{prefix}_base", pos=[base[0], base[1], 0.0])
    pedestal.add_geom(
        name=f"{prefix}_pedestal",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[PEDESTAL_RADIUS, params.base_height / 2, 0],
        pos=[0, 0, params.base_height / 2],
        material="pedestal",
    )
    parent = pedestal.add_body(name=f"{prefix}_turret", pos=[0, 0, params.base_height], gravcomp=1.0)
    parent.add_geom(
        name=f"{prefix}_turret",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.05, TURRET_HEIGHT / 2, 0],
        pos=[0, 0, TURRET_HEIGHT / 2],
        material="joint",
        mass=0.3,
        contype=ARM_CONTYPE,
        conaffinity=ARM_CONAFFINITY,
    )
    _add_joint(spec, parent, arm, 0, axis=[0, 0, 1])
    position = [0, 0, TURRET_HEIGHT]
    for link, (length, radius) in enumerate(zip(params.link_lengths, LINK_RADII, strict=True)):
        body = parent.add_body(name=f"{prefix}_link{link + 1}", pos=position, gravcomp=1.0)
        _add_joint(spec, body, arm, link + 1, axis=[0, -1, 0])
        body.add_geom(
            name=f"{prefix}_link{link + 1}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, length, 0, 0],
            size=[radius, 0, 0],
            material="arm",
            density=LINK_DENSITY,
            contype=ARM_CONTYPE,
            conaffinity=ARM_CONAFFINITY,
        )
        parent, position = body, [length, 0, 0]
    parent.add_geom(
        name=f"{prefix}_hand",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[HAND_RADIUS, 0, 0],
        pos=position,
        material="hand",
        density=LINK_DENSITY,
        contype=ARM_CONTYPE,
        conaffinity=ARM_CONAFFINITY,
    )
    parent.add_site(name=f"{prefix}_ee", pos=position, size=[0.01, 0, 0])
    # Net force between the bar and this arm's moving links (turret and below).
    if params.bar:
        spec.add_sensor(
            name=f"{prefix}_bar_contact",
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_XBODY,
            objname=f"{prefix}_turret",
            reftype=mujoco.mjtObj.mjOBJ_BODY,
            refname=BAR_BODY,
            intprm=_CONTACT_SENSOR_INTPRM,
        )


def _add_joint(spec: mujoco.MjSpec, body, arm: int, joint: int, axis: list[float]) -> None:
    name = joint_name(arm, joint)
    body.add_joint(
        name=name,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=axis,
        range=list(JOINT_RANGES[joint]),
        damping=JOINT_DAMPING[joint],
        armature=0.01,
    )
    actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    actuator.set_to_position(kp=SERVO_GAINS[joint])
    actuator.ctrlrange = list(JOINT_RANGES[joint])
    actuator.forcerange = [-TORQUE_LIMITS[joint], TORQUE_LIMITS[joint]]


def _add_bar(spec: mujoco.MjSpec, params: BarSceneParameters) -> None:
    x, y = params.bar_pivot
    post_top = params.bar_height - params.bar_thickness / 2
    spec.worldbody.add_geom(
        name="bar_post",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.02, post_top / 2, 0],
        pos=[x, y, post_top / 2],
        material="post",
        contype=0,
        conaffinity=0,
        group=1,
    )
    bar = spec.worldbody.add_body(name=BAR_BODY, pos=[x, y, params.bar_height])
    bar.add_joint(name=BAR_JOINT, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], armature=0.01)
    bar.add_geom(
        name=BAR_BODY,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[params.bar_length / 2, params.bar_width / 2, params.bar_thickness / 2],
        material="bar",
        density=BAR_DENSITY,
        contype=BAR_CONTYPE,
        conaffinity=BAR_CONAFFINITY,
    )
    motor = spec.add_actuator(name="bar_motor", target=BAR_JOINT, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    motor.set_to_velocity(kv=BAR_MOTOR_GAIN)
    motor.forcerange = [-BAR_MOTOR_TORQUE, BAR_MOTOR_TORQUE]
