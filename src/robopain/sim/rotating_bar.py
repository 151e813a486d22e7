"""Rotating Bar: a fixed arm must reach its targets while a bar sweeps its workspace (thesis 1.5)."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from robopain.sim.camera_env import CameraEnv
from robopain.sim.contacts import ContactTally
from robopain.sim.imu import ImuRecorder
from robopain.sim.rotating_bar_config import RENDER_MODES, RotatingBarConfig
from robopain.sim.rotating_bar_scene import (
    BAR_JOINT,
    CONTACT_SENSOR_DIM,
    JOINT_NAMES,
    JOINT_RANGES,
    JOINTS_PER_ARM,
    OVERVIEW_CAMERA,
    WORKSPACE_CAMERA,
    BarSceneParameters,
    arm_imu_units,
    arm_prefix,
    build_bar_model,
    joint_name,
)

#: Per-arm state entries (``arm<k>_`` prefixed in ``env.state_labels``).
ARM_STATE_LABELS: tuple[str, ...] = (
    *(f"{j}_q" for j in JOINT_NAMES),
    *(f"{j}_qd" for j in JOINT_NAMES),
    "ee_x", "ee_y", "ee_z",
    "ee_ax", "ee_ay", "ee_az", "ee_bx", "ee_by", "ee_bz",
)  # fmt: skip
ARM_STATE_SIZE = len(ARM_STATE_LABELS)
#: ``info`` keys that carry simulator ground truth about the bar: evaluation only.
GROUND_TRUTH_INFO_KEYS: tuple[str, ...] = (
    "strikes", "bar_contact", "contact_impulse", "total_strikes", "arms_struck", "damage",
)  # fmt: skip
STRIKE_SEPARATION = 0.1  # s without contact before the bar can strike the same arm again
HOME_POSE: tuple[float, ...] = (0.0, math.pi / 2, 0.0, 0.0)  # arm straight up, clear of the bar (rad)


class RotatingBarEnv(CameraEnv):
    """One (or two) fixed arms reaching targets while a bar rotates through their workspace.

    Each arm stands on a pedestal (the first at the origin; with two arms, at
    ``y = -/+ arm_spacing / 2``) and has four hinges: base yaw, shoulder, elbow and
    wrist pitch, driven by torque-limited position servos. A bar of
    ``bar_length`` turns about a vertical axis at ``bar_pivot``, at ``bar_height``,
    with angular velocity ``bar_angular_velocity + bar_angular_acceleration * t``
    (capped at ``bar_max_angular_velocity``). It is strong enough to knock an arm
    aside; how hard it struck is ground truth, reported in ``info``, never in the reward.

    Actions (``Box(-1, 1, (4 * num_arms,), float32)``): each joint's target angle,
    normalised: -1 and 1 are the ends of the joint's range (:data:`JOINT_RANGES`:
    yaw +/-162 deg, shoulder -34..90 deg, elbow +/-149 deg, wrist +/-115 deg). The
    servo receives the target plus ``N(0, joint_noise)`` rad, drawn per joint and
    control step. Values outside [-1, 1] are clipped; a wrong shape or a
    non-finite value is an error.

    Observation (``Dict``):
        * ``image``: ``uint8 (H, W, 3)`` RGB from a camera above and behind the arm,
          viewing the workspace (unless ``camera_observation=False``).
        * ``state``: ``float32 (17 * num_arms,)`` proprioception per arm: joint angles
          (rad), joint velocities (rad/s), end-effector position (m, world frame) and
          orientation as the first two columns of its rotation matrix (``a``: the
          hand's pointing direction, ``b``: its sideways axis; a continuous encoding,
          unlike a quaternion, whose sign flips would look like strikes to a
          dynamics model). Labels in ``env.state_labels``.
        * ``target``: ``float32 (3 * num_arms,)`` each arm's current target position
          (m, world frame): what the task asks for.
        * ``bar`` (only with ``observe_bar=True``): ``float32 (3,)`` cos and sin of
          the bar's angle and its angular velocity (rad/s): a perfect bar sensor, a
          cheap stand-in for vision for state-based learners. Not proprioception.
        * ``imu`` (only with ``imu=True``): ``float32 (substeps, 10 * num_arms)``, each
          arm's physics-rate proprioception over the control step, one row per 5 ms
          sub-step: an IMU on its last link (specific force in m/s^2, turn rate in rad/s,
          in the link's frame) and its four joints' torques (N m), with sensor noise
          (:mod:`robopain.sim.imu`); ``env.imu_labels`` names the channels.

    Task (``task``): ``"fixed"``: reach ``target_position`` (relative to each arm's
    base, mirrored in y for the second arm); ``"sequence"``: reach ``num_targets``
    targets drawn per episode in the bar's sweep, one after another; ``"moving"``: reach a
    target circling ``target_position`` (radius ``target_orbit_radius``, angular speed
    ``target_orbit_speed``). A target is reached once the end effector stays within
    ``success_radius`` of it for ``hold_time``. ``"none"``: no task (the target is
    hidden under the floor, the reward is 0 and episodes end at the time limit only):
    the body alone, for collecting safe data.

    Reward (task only): ``-distance_weight * mean distance`` from each unfinished
    arm's end effector to its target (m) per step, plus ``success_bonus`` per target
    reached; ``info["reward_distance"]`` and ``info["reward_success"]`` break it down.

    Starting state: each arm straight up (clear of the bar) plus ``N(0, initial_noise)``
    rad per joint, at rest; the bar at a uniform random angle (or ``bar_initial_angle``)
    turning at ``bar_angular_velocity``.

    Episode end: ``terminated`` when every arm has reached all its targets
    (``info["success"]``); ``truncated`` at ``time_limit`` or when the physics
    becomes unstable (``info["physics_unstable"]``; reset before stepping again).

    ``info``: ``distance`` (per arm, m), ``targets_reached`` (per arm), ``success``,
    ``time`` (s), ``physics_unstable``, and the ground truth of the bar's contacts with
    each arm, checked at every physics sub-step (:data:`GROUND_TRUTH_INFO_KEYS`,
    evaluation only): ``strikes`` (strikes that began this step), ``bar_contact``
    (bool per arm), ``contact_impulse`` (per arm, N s, this step), ``total_strikes``,
    ``arms_struck`` and ``damage`` (summed impulse, N s) of the episode. Contacts of the
    bar with one arm less than 0.1 s apart are one strike.

    The arm's kinematics for controllers (:mod:`robopain.sim.arm_policies`): ``joint_low``
    and ``joint_high`` (rad), ``joint_qpos_ids`` / ``joint_dof_ids`` (MuJoCo addresses),
    ``ee_site_ids``, ``arm_bases``, and :meth:`normalised_action` (angles to an action).

    Args (after ``num_arms``, keywords; held and checked by
    :class:`robopain.sim.rotating_bar_config.RotatingBarConfig`, ``env.config``):
        num_arms: 1, or 2 for the two-arm variant.
        task: task complexity level (see above).
        image_size: camera resolution, an int or ``(height, width)`` in pixels.
        camera_observation: include the image; False skips rendering (physics only).
        camera_samples: multisampling samples per pixel of the camera images and the
            third-person view: 0 (the default, fast) colours each pixel from its centre;
            4 by how much of it an object covers (see ``DodgeBallEnv``).
        observe_bar: add the ``bar`` observation (see above).
        imu: add the ``imu`` observation (see above).
        imu_noise: its sensor noise, a :class:`robopain.sim.imu.ImuNoise` or a dict of its
            fields; None: a robot-grade MEMS IMU's.
        bar: False builds the scene without the bar (the safe, collision-free body
            the perturbation detector learns from).
        bar_angular_velocity: the bar's angular velocity at t=0 (rad/s; sign = direction).
        bar_angular_acceleration: its angular acceleration (rad/s^2).
        bar_max_angular_velocity: cap on the bar's angular speed (rad/s).
        bar_initial_angle: the bar's angle at reset (rad); None draws it uniformly.
        bar_length: the bar's full length (m), centred on its axis.
        bar_width: its horizontal thickness (m).
        bar_thickness: its vertical thickness (m).
        bar_height: height of the bar's centre line (m).
        bar_pivot: ``(x, y)`` of its vertical axis (m).
        link_lengths: upper arm, forearm and hand lengths (m).
        base_height: pedestal height (m).
        arm_spacing: distance between the two arms' bases (m, two-arm variant).
        joint_noise: standard deviation of the servo target noise (rad).
        initial_noise: standard deviation of the starting joint angles around home (rad).
        target_position: ``(x, y, z)`` of the fixed target or the moving target's centre,
            relative to an arm's base (m).
        num_targets: targets per episode of the ``sequence`` task.
        target_orbit_radius: radius of the moving target's circle (m).
        target_orbit_speed: its angular speed (rad/s).
        success_radius: distance within which a target counts as reached (m).
        hold_time: how long the end effector must stay there (s).
        distance_weight: weight of the distance term of the reward (1/m).
        success_bonus: reward per target reached.
        control_period: seconds per ``step``; a multiple of ``physics_timestep``.
        physics_timestep: MuJoCo time step (s).
        time_limit: episode length limit (s).
        render_mode: None or ``"rgb_array"`` (side view for videos).
        render_size: ``(height, width)`` of the side view in pixels.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 40, "autoreset_mode": AutoresetMode.NEXT_STEP}
    camera_name = WORKSPACE_CAMERA
    overview_name = OVERVIEW_CAMERA

    def __init__(self, num_arms: int = 1, **settings: Any) -> None:
        config = RotatingBarConfig(num_arms=num_arms, **settings)  # checks every value, names a bad one
        self.config = config
        self.image_size, self.render_size = config.image_size, config.render_size
        self.num_arms = int(num_arms)
        self.arm_bases = config.arm_bases
        self.shoulder_height = config.shoulder_height
        self.reach = config.reach
        self.task = config.task
        self.reach_task = config.reach_task
        self.workspace = config.workspace
        self.camera_observation = bool(config.camera_observation)
        self.observe_bar = bool(config.observe_bar)
        self.has_bar = bool(config.bar)
        self.bar_angular_velocity = float(config.bar_angular_velocity)
        self.bar_angular_acceleration = float(config.bar_angular_acceleration)
        self.bar_max_angular_velocity = float(config.bar_max_angular_velocity)
        self.bar_initial_angle = config.bar_initial_angle
        self.bar_pivot = config.bar_pivot
        self.bar_length = config.bar_length
        self.bar_height = config.bar_height
        self.joint_noise = float(config.joint_noise)
        self.initial_noise = float(config.initial_noise)
        self.target_position = config.target_position
        self.num_targets = self.reach_task.num_targets
        self.success_radius = config.success_radius
        self.hold_steps = config.hold_steps
        self.distance_weight = config.distance_weight
        self.success_bonus = config.success_bonus
        self.control_period = config.control_period
        self.substeps = config.substeps
        self.time_limit = config.time_limit
        self.max_steps = config.max_steps
        self.render_mode = render_mode = config.render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / config.control_period)}
        self.state_labels = tuple(f"{arm_prefix(a)}_{label}" for a in range(num_arms) for label in ARM_STATE_LABELS)

        largest = [self.image_size] + ([self.render_size] if render_mode else [])
        self.model = build_bar_model(
            BarSceneParameters(
                arm_bases=self.arm_bases,
                base_height=config.base_height,
                link_lengths=config.link_lengths,
                bar=self.has_bar,
                bar_pivot=config.bar_pivot,
                bar_height=config.bar_height,
                bar_length=config.bar_length,
                bar_width=config.bar_width,
                bar_thickness=config.bar_thickness,
                physics_timestep=config.physics_timestep,
                offscreen_width=max(w for _, w in largest),
                offscreen_height=max(h for h, _ in largest),
                imu=bool(config.imu),
            )
        )
        self.data = mujoco.MjData(self.model)
        self.imu = bool(config.imu)
        if self.imu:
            units = arm_imu_units(self.num_arms)
            self._imu = ImuRecorder(self.model, self.data, units, self.substeps, config.imu_noise)
        self.imu_labels = self._imu.labels if self.imu else ()
        self._bind_views()
        self._make_cameras(config.camera_observation, render_mode, config.camera_samples)

        joints = JOINTS_PER_ARM * self.num_arms
        self.action_space = spaces.Box(-1.0, 1.0, shape=(joints,), dtype=np.float32)
        observation_spaces: dict[str, spaces.Space] = {
            "state": spaces.Box(-np.inf, np.inf, shape=(len(self.state_labels),), dtype=np.float32),
            "target": spaces.Box(-np.inf, np.inf, shape=(3 * self.num_arms,), dtype=np.float32),
        }
        if self.observe_bar:
            observation_spaces["bar"] = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
        if self.camera_observation:
            observation_spaces["image"] = spaces.Box(0, 255, shape=(*self.image_size, 3), dtype=np.uint8)
        if self.imu:
            observation_spaces["imu"] = spaces.Box(-np.inf, np.inf, shape=self._imu.shape, dtype=np.float32)
        self.observation_space = spaces.Dict(observation_spaces)

        ranges = np.array(JOINT_RANGES * self.num_arms)
        self.joint_low, self.joint_high = ranges[:, 0], ranges[:, 1]  # rad, (4 * num_arms,)
        self._joint_centre = ranges.mean(axis=1)
        self._joint_half_range = (self.joint_high - self.joint_low) / 2
        self._home = np.array(HOME_POSE * self.num_arms)
        self._tally = ContactTally.empty(self.num_arms, STRIKE_SEPARATION)
        self._targets = np.zeros((self.num_arms, self.num_targets, 3))
        self._orbit_phase = np.zeros(self.num_arms)
        self._reached = np.zeros(self.num_arms, dtype=np.int64)
        self._held = np.zeros(self.num_arms, dtype=np.int64)
        self._steps = 0
        self._broken = False

    # --- construction helpers -------------------------------------------------------
    def _bind_views(self) -> None:
        model, data = self.model, self.data
        self._bind_instability_warnings()
        names = [joint_name(a, j) for a in range(self.num_arms) for j in range(JOINTS_PER_ARM)]
        self.joint_qpos_ids = np.array([model.joint(n).qposadr[0] for n in names])
        self.joint_dof_ids = np.array([model.joint(n).dofadr[0] for n in names])
        self._actuator_ids = np.array([model.actuator(n).id for n in names])
        self.ee_site_ids = [model.site(f"{arm_prefix(a)}_ee").id for a in range(self.num_arms)]
        self._target_mocap = [model.body(f"{arm_prefix(a)}_target").mocapid[0] for a in range(self.num_arms)]
        if self.has_bar:
            bar = model.joint(BAR_JOINT)
            self._bar_qpos, self._bar_qvel = bar.qposadr[0], bar.dofadr[0]
            self._bar_actuator = model.actuator("bar_motor").id
            first = model.sensor(f"{arm_prefix(0)}_bar_contact").adr[0]
            block = data.sensordata[first : first + CONTACT_SENSOR_DIM * self.num_arms]
            self._contact_block = block.reshape(self.num_arms, CONTACT_SENSOR_DIM)
            self._contact_found = self._contact_block[:, 0]

    # --- Gymnasium API -------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        model, data, rng = self.model, self.data, self.np_random
        mujoco.mj_resetData(model, data)
        start = self._home + self.initial_noise * rng.normal(size=len(self._home))
        data.qpos[self.joint_qpos_ids] = np.clip(start, self.joint_low, self.joint_high)
        data.ctrl[self._actuator_ids] = data.qpos[self.joint_qpos_ids]
        if self.has_bar:
            angle = rng.uniform(0, 2 * math.pi) if self.bar_initial_angle is None else self.bar_initial_angle
            data.qpos[self._bar_qpos] = angle
            data.qvel[self._bar_qvel] = self._bar_speed_command(0.0)
            data.ctrl[self._bar_actuator] = data.qvel[self._bar_qvel]
        self._targets = self.reach_task.draw(self.workspace, rng)
        self._orbit_phase = rng.uniform(0, 2 * math.pi, size=self.num_arms)
        self._reached[:] = 0
        self._held[:] = 0
        self._tally = ContactTally.empty(self.num_arms, STRIKE_SEPARATION)
        self._steps = 0
        self._broken = False
        self._place_targets()
        self._start_imu_episode()
        mujoco.mj_forward(model, data)
        return self._observation(), self._info(0.0, 0.0)

    def step(self, action) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        action = self._checked_action(action)
        self._require_intact()
        data = self.data
        targets = self._joint_centre + action * self._joint_half_range
        if self.joint_noise:
            targets = targets + self.joint_noise * self.np_random.normal(size=len(targets))
        data.ctrl[self._actuator_ids] = targets
        if self.has_bar:
            data.ctrl[self._bar_actuator] = self._bar_speed_command(data.time)
        state = self._advance_physics(contact_possible=self.has_bar)
        if state is None:
            return self._physics_failure(self._info(0.0, 0.0))

        if self.reach_task.moves:
            self._place_targets()
        if not self.reach_task.rewarded:
            return self._observation(state), 0.0, False, self._steps >= self.max_steps, self._info(0.0, 0.0)
        distances = self._distances()
        active = self._reached < self.num_targets
        near = active & (distances < self.success_radius)
        self._held = np.where(near, self._held + 1, 0)
        completed = self._held >= self.hold_steps
        self._reached += completed
        self._held[completed] = 0
        reward_distance = -self.distance_weight * float(np.where(active, distances, 0.0).mean())
        reward_success = self.success_bonus * int(np.count_nonzero(completed))
        if completed.any():  # the next targets appear
            self._place_targets()
            distances = self._distances()
        terminated = bool((self._reached >= self.num_targets).all())
        truncated = not terminated and self._steps >= self.max_steps
        observation = self._observation(state)
        info = self._info(reward_distance, reward_success, distances)
        return observation, reward_distance + reward_success, terminated, truncated, info

    def normalised_action(self, angles: np.ndarray) -> np.ndarray:
        """Joint angles (rad, ``(4 * num_arms,)``) as the action that targets them (clipped to [-1, 1])."""
        return np.clip((np.asarray(angles) - self._joint_centre) / self._joint_half_range, -1.0, 1.0)

    # --- internals -----------------------------------------------------------------
    def _checked_action(self, action) -> np.ndarray:
        try:
            array = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise ValueError(f"invalid action {action!r}: expected {self.action_space.shape[0]} numbers") from error
        if array.shape != self.action_space.shape:
            raise ValueError(
                f"invalid action shape {array.shape}: expected {self.action_space.shape} "
                f"(normalised joint targets in [-1, 1]: {', '.join(JOINT_NAMES)} per arm)"
            )
        if not np.isfinite(array).all():
            raise ValueError(f"invalid action {array.tolist()}: every joint target must be finite")
        return np.clip(array, -1.0, 1.0)

    def _bar_speed_command(self, time: float) -> float:
        speed = self.bar_angular_velocity + self.bar_angular_acceleration * time
        return float(np.clip(speed, -self.bar_max_angular_velocity, self.bar_max_angular_velocity))

    def _current_targets(self) -> np.ndarray:
        """``(arms, 3)`` world positions of each arm's current target."""
        index = np.minimum(self._reached, self.num_targets - 1)
        return self.reach_task.current(
            self._targets[np.arange(self.num_arms), index], self._orbit_phase, self.data.time
        )

    def _place_targets(self) -> None:
        self.data.mocap_pos[self._target_mocap] = self._current_targets()

    def _distances(self) -> np.ndarray:
        ee = self.data.site_xpos[self.ee_site_ids]
        return np.linalg.norm(ee - self.data.mocap_pos[self._target_mocap], axis=1)

    def _state(self) -> np.ndarray:
        data = self.data
        parts = []
        for arm, site in enumerate(self.ee_site_ids):
            joints = slice(arm * JOINTS_PER_ARM, (arm + 1) * JOINTS_PER_ARM)
            axes = data.site_xmat[site].reshape(3, 3)[:, :2].T.ravel()  # columns a, b of the rotation matrix
            angles, speeds = data.qpos[self.joint_qpos_ids[joints]], data.qvel[self.joint_dof_ids[joints]]
            parts += [angles, speeds, data.site_xpos[site], axes]
        return np.concatenate(parts).astype(np.float32)

    def _observation(self, state: np.ndarray | None = None) -> dict[str, np.ndarray]:
        observation = {
            "state": self._state() if state is None else state,
            "target": self.data.mocap_pos[self._target_mocap].astype(np.float32).ravel(),
        }
        if self.observe_bar:
            angle, speed = (
                (self.data.qpos[self._bar_qpos], self.data.qvel[self._bar_qvel]) if self.has_bar else (0.0, 0.0)
            )
            observation["bar"] = np.array([math.cos(angle), math.sin(angle), speed], dtype=np.float32)
        if self.camera_observation:
            observation["image"] = self._camera_image(stepped=state is not None)
        self._add_imu_window(observation, stepped=state is not None)
        self._last_observation = observation
        return observation

    def _info(
        self, reward_distance: float, reward_success: float, distances: np.ndarray | None = None
    ) -> dict[str, Any]:
        """The step's ``info``; ``distances`` (per arm, m) when the step already measured them."""
        tally = self._tally
        return {
            "distance": self._distances() if distances is None else distances,
            "targets_reached": self._reached.copy(),
            "success": self.reach_task.rewarded and bool((self._reached >= self.num_targets).all()),
            "reward_distance": reward_distance,
            "reward_success": reward_success,
            "strikes": tally.step_hits,
            "bar_contact": tally.touching_this_step(),
            "contact_impulse": tally.impulse_this_step(),
            "total_strikes": tally.total_hits,
            "arms_struck": tally.struck,
            "damage": tally.damage,
            "time": self.data.time,
            "physics_unstable": False,
        }
