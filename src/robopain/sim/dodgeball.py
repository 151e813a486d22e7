"""Dodge Ball: a wheeled robot on a lane must avoid balls fired at it (thesis 1.5, 3.2)."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from robopain.sim.camera_env import CameraEnv
from robopain.sim.contacts import ContactTally
from robopain.sim.dodgeball_config import RENDER_MODES, DodgeBallConfig
from robopain.sim.dodgeball_scene import (
    CONTACT_SENSOR_DIM,
    OVERVIEW_CAMERA,
    ROBOT_CAMERA,
    WHEEL_MOTORS,
    SceneParameters,
    ball_name,
    build_model,
)
from robopain.sim.imu import ImuRecorder, imu_channel_labels
from robopain.sim.launch import LaunchDraw, aimed_velocities, draw_launch

#: Wheel speed of each action as a fraction of ``max_wheel_speed``; + drives right (+x).
ACTION_SPEED_FRACTIONS: tuple[float, ...] = (1.0, 0.5, 0.0, -0.5, -1.0)
ACTION_NAMES: tuple[str, ...] = ("full right", "half right", "stop", "half left", "full left")
STATE_LABELS: tuple[str, ...] = (
    "x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz",
)  # fmt: skip
#: Appended to the state with ``wheel_encoders=True``: each wheel's rim speed (m/s).
WHEEL_STATE_LABELS: tuple[str, ...] = ("wheel_left_speed", "wheel_right_speed")
#: The channels of the ``imu`` observation (``imu=True``), see :mod:`robopain.sim.imu`.
IMU_LABELS: tuple[str, ...] = imu_channel_labels(WHEEL_MOTORS)
#: ``info`` keys that carry simulator ground truth: for evaluation only, never for
#: a training signal, a label or a threshold.
GROUND_TRUTH_INFO_KEYS: tuple[str, ...] = (
    "hits", "hit_balls", "contact_impulse", "damage", "total_hits", "balls_hit", "reward_ground_truth_hits",
)  # fmt: skip
WHEEL_RADIUS = 0.035  # m, see assets/dodgeball.xml
SETTLE_TIME = 0.5  # s the robot rests on the floor once, at construction
MIN_FLIGHT_BEFORE_REST = 0.5  # s after launch before a slow ball counts as at rest
HIT_SEPARATION = 0.1  # s without contact before the same ball can hit again
ARENA_MARGIN = 1.5  # m beyond the lane ends and the launch point where a ball has left the arena
ROBOT_BOUNDING_RADIUS = 0.16  # m around the robot body's origin that holds every robot geom (tested)
CONTACT_SPEED_MARGIN = 1.0  # m/s added to the speed bound of the contact check


@dataclass(frozen=True)
class DodgeBallSnapshot:
    """Everything that decides the rest of a Dodge Ball episode (:meth:`DodgeBallEnv.snapshot`).

    MuJoCo's integration state (time, qpos, qvel, warm start, controls), the balls'
    flight switches, the contact bookkeeping and the episode's random generator, so
    the wheel noise still to come: restored into an env of the same physics
    configuration, the same actions replay the same future exactly. Ground truth:
    for planners with simulator access (the oracle), never for training signals.
    """

    signature: tuple
    physics: np.ndarray
    warnings: np.ndarray
    ball_gravcomp: np.ndarray
    episode: dict[str, Any]


class DodgeBallEnv(CameraEnv):
    """A small differential-drive robot on a bounded lane, with balls fired at it.

    The robot (two driven wheels and a caster, in the spirit of V-REP's Linetracer)
    drives along the lane's x axis; its body camera faces the launch area at +y.
    Balls start at Gaussian positions around a launch point and fly toward the robot
    with uniform random velocity offsets (:class:`robopain.sim.launch.BallLaunch`).
    Wheel-speed noise and finite friction make the robot slip and drift off its
    lateral axis. The benchmark ships **no** pain reward: the reward is 0.

    Actions (``Discrete(5)``): 0 full speed right (+x), 1 half right, 2 stop,
    3 half left, 4 full left. Each wheel's target speed is the action's fraction of
    ``max_wheel_speed`` times ``1 + N(0, wheel_speed_noise)``, drawn per wheel and
    control step.

    Observation (``Dict``):
        * ``image``: ``uint8 (H, W, 3)`` RGB from the robot's body camera (present
          unless ``camera_observation=False``).
        * ``state``: ``float32 (13,)`` robot root state: position x y z (m),
          orientation quaternion w x y z, linear velocity vx vy vz (m/s, world frame),
          angular velocity wx wy wz (rad/s, body frame) - MuJoCo's free-joint
          ``qpos`` and ``qvel``. Labels in :data:`STATE_LABELS`. With
          ``wheel_encoders=True`` it is ``(15,)``: the left and right wheels' rim
          speeds (m/s, what wheel encoders measure) follow
          (:data:`WHEEL_STATE_LABELS`); ``env.state_labels`` names every entry.
        * ``imu`` (only with ``imu=True``): ``float32 (substeps, 8)``, the body's
          physics-rate proprioception over the control step, one row per 5 ms sub-step:
          the chassis IMU's specific force (m/s^2) and turn rate (rad/s) in its frame and
          both wheel motors' torques (N m), with sensor noise (:mod:`robopain.sim.imu`;
          channels in :data:`IMU_LABELS`, ``env.imu_labels``).

    Starting state: the robot at rest at the origin, heading +x; every ball scheduled
    to launch at t=0 is in flight.

    Episode end: ``terminated`` once every ball has been launched and has passed
    the robot (``pass_distance`` behind it), left the arena or come to rest;
    ``truncated`` at ``time_limit`` or when the physics becomes unstable (then
    ``info["physics_unstable"]`` is True and the env must be reset).

    ``info`` (ground truth from MuJoCo's contacts, checked at every physics
    sub-step; evaluation only, see :data:`GROUND_TRUTH_INFO_KEYS`):
        * ``hits`` (int): balls that started touching the robot during this step;
        * ``hit_balls`` (bool ``(N,)``): balls touching the robot during this step;
        * ``contact_impulse`` (float ``(N,)``): contact impulse per ball this step (N s);
        * ``total_hits`` (int), ``balls_hit`` (int, distinct balls) and ``damage``
          (float, summed contact impulse in N s): episode totals. Contacts of one ball
          less than ``HIT_SEPARATION`` (0.1 s) apart count as one hit;
        * ``time`` (s) and ``physics_unstable`` (bool; when True, ``physics_message``
          says what MuJoCo reported).

    Planners with simulator access (the oracle of :mod:`robopain.rl.oracle`) copy an
    episode with :meth:`snapshot` and :meth:`restore` it into an env built from
    ``physics_settings``; the copy replays the same future for the same actions.

    Args (after ``num_balls``, keywords; held and checked by
    :class:`robopain.sim.dodgeball_config.DodgeBallConfig`, ``env.config``):
        num_balls: number of balls (>= 0; 0 gives a safe, collision-free scene).
        image_size: robot camera resolution, an int or ``(height, width)`` in pixels.
        camera_observation: include the camera image in the observation; False gives
            a state-only observation and skips rendering (physics-only use).
        camera_samples: multisampling samples per pixel of the camera images (and of
            the third-person view). 0 (the default, fast) colours each pixel from its
            centre, so an object narrower than a pixel or two moves in whole-pixel
            steps; 4 colours it by how much of the pixel an object covers, as a real
            camera's pixel gathers light over its area (slower to render).
        wheel_encoders: append the two wheels' rim speeds to the state (proprioception
            of a robot with wheel encoders; the thesis' state has only the 13 root values).
        imu: add the ``imu`` observation (an IMU on the chassis and the wheel motors'
            torques, read at every physics sub-step).
        imu_noise: its sensor noise, a :class:`robopain.sim.imu.ImuNoise` or a dict of its
            fields; None: a robot-grade MEMS IMU's (see that class).
        control_period: seconds per ``step``; a multiple of ``physics_timestep``.
        physics_timestep: MuJoCo time step (s).
        max_wheel_speed: wheel rim speed at full speed (m/s).
        wheel_speed_noise: standard deviation of the multiplicative wheel-speed noise.
        floor_friction: sliding friction coefficient of the floor (finite: wheels slip).
            MuJoCo's contact takes the larger of its two geoms' coefficients, so the
            wheels grip with ``max(wheel_friction, floor_friction)`` (1 by default: a
            floor below 1 changes only the balls' rolling, not the robot's slip).
        wheel_friction: sliding friction coefficient of the wheels' tyres (1, MuJoCo's default).
        lane_tilt: the lane slopes down toward +x by this angle (degrees; 0, level, by
            default): gravity is turned about the y axis, for balls and robot alike (the
            camera's view stays level). For testing a detector on a floor it never saw.
        lane_half_width: distance from the lane centre to each end wall (m).
        start_x_spread: the robot starts at an x drawn uniformly from
            ``[-start_x_spread, start_x_spread]`` (m) at each reset, from the episode's
            generator; 0 (the benchmark) starts it at the origin. Less than
            ``lane_half_width - 0.2``. Balls aimed at the robot's start aim there.
        launch: the ball launch schedule; the default :class:`BallLaunch` if None.
        time_limit: episode length limit (s).
        pass_distance: how far behind the robot (along -y) a ball counts as passed (m).
        rest_speed: speed below which a launched ball counts as at rest (m/s).
        reward: ``"none"`` (0, the benchmark) or ``"ground_truth_hits"``: -1 per hit,
            read from simulator ground truth - for oracle baselines only.
        render_mode: None or ``"rgb_array"`` (third-person view for videos).
        render_size: ``(height, width)`` of the third-person view in pixels.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 40, "autoreset_mode": AutoresetMode.NEXT_STEP}
    camera_name = ROBOT_CAMERA
    overview_name = OVERVIEW_CAMERA

    def __init__(self, num_balls: int = 1, **settings: Any) -> None:
        config = DodgeBallConfig(num_balls=num_balls, **settings)  # checks every value, names a bad one
        self.config = config
        launch, control_period, render_mode = config.launch, config.control_period, config.render_mode
        self.image_size, self.render_size = config.image_size, config.render_size
        self.num_balls = int(num_balls)
        self.camera_observation = config.camera_observation
        self.wheel_encoders = bool(config.wheel_encoders)
        self.state_labels = STATE_LABELS + (WHEEL_STATE_LABELS if self.wheel_encoders else ())
        self.control_period = control_period
        self.substeps = config.substeps
        self.max_wheel_speed = config.max_wheel_speed
        self.wheel_speed_noise = config.wheel_speed_noise
        self.lane_half_width = config.lane_half_width
        self.start_x_spread = float(config.start_x_spread)
        self.launch = launch
        self.time_limit = config.time_limit
        self.max_steps = config.max_steps
        self.pass_distance = config.pass_distance
        self.rest_speed = config.rest_speed
        self.reward_mode = config.reward
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / control_period)}

        largest = [self.image_size] + ([self.render_size] if render_mode else [])
        self.model = build_model(
            SceneParameters(
                num_balls=self.num_balls,
                ball_radius=launch.ball_radius,
                ball_mass=launch.ball_mass,
                lane_half_width=config.lane_half_width,
                launch_distance=launch.distance,
                launch_height=launch.height,
                physics_timestep=config.physics_timestep,
                floor_friction=config.floor_friction,
                wheel_friction=config.wheel_friction,
                imu=bool(config.imu),
                offscreen_width=max(w for _, w in largest),
                offscreen_height=max(h for h, _ in largest),
            )
        )
        if config.lane_tilt:
            tilt, gravity = math.radians(config.lane_tilt), float(np.linalg.norm(self.model.opt.gravity))
            self.model.opt.gravity[:] = (gravity * math.sin(tilt), 0.0, -gravity * math.cos(tilt))
        self.data = mujoco.MjData(self.model)
        self.imu = bool(config.imu)
        self.imu_labels = IMU_LABELS if self.imu else ()
        if self.imu:
            self._imu = ImuRecorder(self.model, self.data, [("", WHEEL_MOTORS)], self.substeps, config.imu_noise)
        self._bind_state_views()
        self._rest_pose = self._settled_robot_pose()
        self.physics_settings: dict[str, Any] = {
            "num_balls": self.num_balls,
            "wheel_encoders": self.wheel_encoders,
            "control_period": control_period,
            "physics_timestep": config.physics_timestep,
            "max_wheel_speed": config.max_wheel_speed,
            "wheel_speed_noise": config.wheel_speed_noise,
            "floor_friction": config.floor_friction,
            "wheel_friction": config.wheel_friction,
            "lane_tilt": config.lane_tilt,
            "lane_half_width": config.lane_half_width,
            "launch": launch,
            "time_limit": config.time_limit,
            "pass_distance": config.pass_distance,
            "rest_speed": config.rest_speed,
        }
        """The constructor arguments that decide the physics: ``DodgeBallEnv(**physics_settings)``
        simulates the same world (without camera, rendering or reward)."""

        self._make_cameras(config.camera_observation, render_mode, config.camera_samples)

        state_space = spaces.Box(-np.inf, np.inf, shape=(len(self.state_labels),), dtype=np.float32)
        observation_spaces: dict[str, spaces.Space] = {"state": state_space}
        if config.camera_observation:
            observation_spaces["image"] = spaces.Box(0, 255, shape=(*self.image_size, 3), dtype=np.uint8)
        if self.imu:
            observation_spaces["imu"] = spaces.Box(-np.inf, np.inf, shape=self._imu.shape, dtype=np.float32)
        self.observation_space = spaces.Dict(observation_spaces)
        self.action_space = spaces.Discrete(len(ACTION_SPEED_FRACTIONS))

        self._launch_times = tuple(launch.launch_times(self.num_balls).tolist())  # s, read every step
        self._launch_draw = LaunchDraw(*(np.zeros((self.num_balls, 3)) for _ in range(4)))  # drawn at reset
        self._next_launch = 0
        self._balls_done = [False] * self.num_balls  # each ball passed, left the arena or rests
        self._tally = self._new_tally()
        self._steps = 0
        self._broken = False
        self._contact_possible = True
        self._contact_radius = ROBOT_BOUNDING_RADIUS + launch.ball_radius
        # where a ball has left the arena (|x|, y in m), and its rest speed squared ((m/s)^2)
        self._arena_x_limit = self.lane_half_width + ARENA_MARGIN
        self._arena_y_limit = launch.distance + ARENA_MARGIN
        self._rest_speed_sq = self.rest_speed**2
        self._noise, self._noise_index = np.empty((0, 2)), 0

    # --- model bookkeeping -------------------------------------------------------
    def _bind_state_views(self) -> None:
        """Persistent numpy views into MjData for the robot, the balls and the sensors."""
        model, data = self.model, self.data
        self._bind_instability_warnings()
        root = model.joint("robot_root")
        self._robot_qpos = data.qpos[root.qposadr[0] : root.qposadr[0] + 7]
        self._robot_qvel = data.qvel[root.dofadr[0] : root.dofadr[0] + 6]
        self._robot_position, self._robot_planar_velocity = self._robot_qpos[:3], self._robot_qvel[:2]
        self._wheel_dofs = [model.joint(name).dofadr[0] for name in ("wheel_left", "wheel_right")]
        assert [model.actuator(motor).id for motor in WHEEL_MOTORS] == [0, 1] and model.nu == 2
        self._wheel_controls = data.ctrl  # target wheel speeds, left then right (rad/s)
        self._wheel_speed_scale = self.max_wheel_speed / WHEEL_RADIUS  # rad/s at full speed
        #: each action's wheel speed before the noise (rad/s)
        self._action_wheel_speeds = tuple(fraction * self._wheel_speed_scale for fraction in ACTION_SPEED_FRACTIONS)
        if self.num_balls:
            first = model.joint(ball_name(0))
            q0, v0 = first.qposadr[0], first.dofadr[0]
            for index in range(self.num_balls):
                joint = model.joint(ball_name(index))
                assert joint.qposadr[0] == q0 + 7 * index and joint.dofadr[0] == v0 + 6 * index
            self._ball_qpos = data.qpos[q0 : q0 + 7 * self.num_balls].reshape(self.num_balls, 7)
            self._ball_qvel = data.qvel[v0 : v0 + 6 * self.num_balls].reshape(self.num_balls, 6)
            s0 = model.sensor(f"{ball_name(0)}_contact").adr[0]
            block = data.sensordata[s0 : s0 + CONTACT_SENSOR_DIM * self.num_balls]
            self._contact_block = block.reshape(self.num_balls, CONTACT_SENSOR_DIM)
            self._contact_found = self._contact_block[:, 0]
            self._ball_body_ids = np.array([model.body(ball_name(i)).id for i in range(self.num_balls)])
        else:
            self._ball_qpos = np.zeros((0, 7))
            self._ball_qvel = np.zeros((0, 6))
            self._contact_found = np.zeros(0)
            self._ball_body_ids = np.zeros(0, dtype=np.int64)
        self._ball_positions, self._ball_velocities = self._ball_qpos[:, :3], self._ball_qvel[:, :3]

    def _settled_robot_pose(self) -> np.ndarray:
        """Let the robot settle on its wheels once; resets start at rest in this pose (qpos, 7)."""
        mujoco.mj_resetData(self.model, self.data)
        for _ in range(round(SETTLE_TIME / self.model.opt.timestep)):
            mujoco.mj_step(self.model, self.data)
        pose = self._robot_qpos.copy()
        pose[:2] = 0.0  # settling may creep by micrometres; start exactly at the origin
        return pose

    def _new_tally(self) -> ContactTally:
        return ContactTally.empty(self.num_balls, HIT_SEPARATION)

    # --- Gymnasium API -------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)  # zero velocities, parked balls, no warnings
        self._robot_qpos[:] = self._rest_pose
        if self.start_x_spread > 0:
            self._robot_qpos[0] = self.np_random.uniform(-self.start_x_spread, self.start_x_spread)
        model.body_gravcomp[self._ball_body_ids] = 1.0  # parked balls hover
        start_xy = (float(self._robot_qpos[0]), 0.0)
        self._launch_draw = draw_launch(self.launch, self.num_balls, start_xy, self.np_random)
        self._next_launch = 0
        self._balls_done = [False] * self.num_balls
        self._tally = self._new_tally()
        self._steps = 0
        self._broken = False
        self._noise, self._noise_index = np.empty((0, 2)), 0
        self._start_imu_episode()
        self._launch_due_balls()
        mujoco.mj_forward(model, data)
        self._update_balls()
        return self._observation(), self._info()

    def launch_draw(self) -> LaunchDraw:
        """Copies of the ball launches drawn at the last reset (positions, velocities and their
        random offsets; a tracking launch re-aims the velocities when each ball launches).
        Simulator ground truth: for evaluation and analysis, never a training signal."""
        if self._np_random is None:
            raise RuntimeError("call reset() before launch_draw()")
        return copy.deepcopy(self._launch_draw)

    def step(self, action: int) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        self._apply_action(action)
        # sub-step by sub-step only while a ball can reach the robot in this control step (see _update_balls)
        return self._finish_step(self._advance_physics(self._contact_possible))

    def _apply_action(self, action: int) -> None:
        """Check ``action`` and set the wheel controls of the next control step (with their noise)."""
        if not (type(action) is int and 0 <= action < len(ACTION_SPEED_FRACTIONS)):
            if not self.action_space.contains(action):
                raise ValueError(
                    f"invalid action {action!r}: expected an integer in [0, {self.action_space.n - 1}] "
                    f"({', '.join(f'{i} {name}' for i, name in enumerate(ACTION_NAMES))})"
                )
            action = int(action)
        self._require_intact()
        left, right = self._next_wheel_noise()
        speed = self._action_wheel_speeds[action]
        self._wheel_controls[0], self._wheel_controls[1] = speed * left, speed * right

    def _finish_step(self, state: np.ndarray | None) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """What a control step returns once its physics ran (``state``: the new state, None when
        it failed): launches due, balls that are done, the ground-truth tally, the observation."""
        if state is None:
            return self._physics_failure(self._info())

        self._launch_due_balls()
        terminated = self._update_balls()
        truncated = not terminated and self._steps >= self.max_steps
        reward = 0.0
        info = self._info()
        if self.reward_mode == "ground_truth_hits":
            reward = -float(self._tally.step_hits)
            info["reward_ground_truth_hits"] = reward
        return self._observation(state), reward, terminated, truncated, info

    # --- simulator copies (planners with ground-truth access only) ------------------
    _EPISODE_FIELDS = (
        "_launch_draw",
        "_next_launch",
        "_balls_done",
        "_tally",
        "_steps",
        "_broken",
        "_contact_possible",
        "_noise",
        "_noise_index",
    )
    _PHYSICS_STATE = mujoco.mjtState.mjSTATE_INTEGRATION

    def _signature(self) -> tuple:
        return tuple(sorted(self.physics_settings.items()))

    def snapshot(self) -> DodgeBallSnapshot:
        """The current episode's full simulator state (see :class:`DodgeBallSnapshot`)."""
        if self._np_random is None:
            raise RuntimeError("call reset() before snapshot()")
        physics = np.empty(mujoco.mj_stateSize(self.model, self._PHYSICS_STATE))
        mujoco.mj_getState(self.model, self.data, physics, self._PHYSICS_STATE)
        episode = {name: copy.deepcopy(getattr(self, name)) for name in self._EPISODE_FIELDS}
        episode["rng_state"] = copy.deepcopy(self.np_random.bit_generator.state)
        episode["imu_state"] = None if self._imu is None else copy.deepcopy(self._imu.state())
        return DodgeBallSnapshot(
            signature=self._signature(),
            physics=physics,
            warnings=self.data.warning.number.copy(),
            ball_gravcomp=self.model.body_gravcomp[self._ball_body_ids].copy(),
            episode=episode,
        )

    def restore(self, snapshot: DodgeBallSnapshot) -> None:
        """Put this env in the state of ``snapshot``, taken from this env or from one of the
        same physics configuration (camera, render and reward settings may differ)."""
        if not isinstance(snapshot, DodgeBallSnapshot):
            raise TypeError(f"expected a DodgeBallSnapshot, got {type(snapshot).__name__}")
        if snapshot.signature != self._signature():
            raise ValueError(
                "the snapshot comes from a Dodge Ball env of another configuration: "
                f"{dict(snapshot.signature)} here {self.physics_settings}"
            )
        if self._np_random is None:
            self.reset()  # creates the generator whose state is overwritten below
        mujoco.mj_setState(self.model, self.data, snapshot.physics, self._PHYSICS_STATE)
        self.data.warning.number[:] = snapshot.warnings
        self.model.body_gravcomp[self._ball_body_ids] = snapshot.ball_gravcomp
        episode = dict(snapshot.episode)
        self.np_random.bit_generator.state = copy.deepcopy(episode.pop("rng_state"))
        imu_state = episode.pop("imu_state", None)
        for name, value in episode.items():
            setattr(self, name, copy.deepcopy(value))
        mujoco.mj_forward(self.model, self.data)
        self._last_observation = self._observation()
        if (
            self._imu is not None and imu_state is not None
        ):  # after the observation's draw: the snapshot's noise to come
            self._imu.set_state(copy.deepcopy(imu_state))

    # --- internals -----------------------------------------------------------------
    def _launch_due_balls(self) -> None:
        while self._next_launch < self.num_balls and self._launch_times[self._next_launch] <= self.data.time + 1e-9:
            index = self._next_launch
            self._ball_qpos[index, :3] = self._launch_draw.positions[index]
            self._ball_qpos[index, 3:] = (1.0, 0.0, 0.0, 0.0)
            if self.launch.aim == "robot":  # aim at the robot's position now
                robot_xy = (float(self._robot_qpos[0]), float(self._robot_qpos[1]))
                aimed = aimed_velocities(self.launch, self._launch_draw.aim_origins[index], robot_xy)[0]
                self._ball_qvel[index, :3] = aimed + self._launch_draw.velocity_offsets[index]
            else:
                self._ball_qvel[index, :3] = self._launch_draw.velocities[index]
            self._ball_qvel[index, 3:] = 0.0
            self.model.body_gravcomp[self._ball_body_ids[index]] = 0.0
            self._next_launch += 1

    def _update_balls(self) -> bool:
        """Mark launched balls that passed, left the arena or rest; True when all are done.

        Also decides whether a ball could touch the robot during the next control
        step (``self._contact_possible``): only then are contacts checked at every
        physics sub-step; otherwise the sub-steps run in one ``mj_step`` call. The
        bound is conservative: every launched ball, done or not, with the fastest
        ball's speed plus the robot's speed plus ``CONTACT_SPEED_MARGIN``.
        """
        self._contact_possible = False
        launched = self._next_launch
        if launched == 0:
            return False
        positions, velocities = self._ball_positions.tolist(), self._ball_velocities.tolist()
        robot_x, robot_y, robot_z = self._robot_position.tolist()
        robot_vx, robot_vy = self._robot_planar_velocity.tolist()
        done = self._balls_done
        behind = robot_y - self.pass_distance
        x_limit, y_limit, rest_speed_sq = self._arena_x_limit, self._arena_y_limit, self._rest_speed_sq
        time, launch_times = self.data.time, self._launch_times
        closest_sq, fastest_sq = math.inf, 0.0
        launched_balls = zip(positions[:launched], velocities, done, strict=False)  # the first `launched` balls
        for i, ((x, y, z), (vx, vy, vz), was_done) in enumerate(launched_balls):
            speed_sq = vx * vx + vy * vy + vz * vz
            if speed_sq > fastest_sq:
                fastest_sq = speed_sq
            dx, dy, dz = x - robot_x, y - robot_y, z - robot_z
            distance_sq = dx * dx + dy * dy + dz * dz
            if distance_sq < closest_sq:
                closest_sq = distance_sq
            if not was_done and (
                y < behind
                or abs(x) > x_limit
                or y > y_limit
                or z < -ARENA_MARGIN
                or (speed_sq < rest_speed_sq and time - launch_times[i] > MIN_FLIGHT_BEFORE_REST)
            ):
                done[i] = True
        robot_speed = math.hypot(robot_vx, robot_vy)
        reach = (
            self._contact_radius + (math.sqrt(fastest_sq) + robot_speed + CONTACT_SPEED_MARGIN) * self.control_period
        )
        self._contact_possible = closest_sq < reach * reach
        return launched == self.num_balls and all(done)

    def _next_wheel_noise(self) -> list[float]:
        """Multiplicative noise ``1 + N(0, wheel_speed_noise)`` of both wheels: ``[left, right]``.

        Drawn from the episode's generator in blocks (one call per 256 steps).
        """
        if self.wheel_speed_noise == 0:
            return [1.0, 1.0]
        if self._noise_index >= len(self._noise):
            self._noise = 1.0 + self.wheel_speed_noise * self.np_random.normal(size=(256, 2))
            self._noise_index = 0
        self._noise_index += 1
        return self._noise[self._noise_index - 1].tolist()  # an array block: cheap to snapshot

    def _state(self) -> np.ndarray:
        if self.wheel_encoders:
            wheels = self.data.qvel[self._wheel_dofs] * WHEEL_RADIUS
            return np.concatenate((self._robot_qpos, self._robot_qvel, wheels), dtype=np.float32)
        return np.concatenate((self._robot_qpos, self._robot_qvel), dtype=np.float32)

    def _observation(self, state: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The observation now; ``state``: the state a step has just returned (None: not after a step)."""
        observation = {"state": self._state() if state is None else state}
        if self.camera_observation:
            observation["image"] = self._camera_image(stepped=state is not None)
        self._add_imu_window(observation, stepped=state is not None)
        self._last_observation = observation
        return observation

    def _info(self) -> dict[str, Any]:
        tally = self._tally
        return {
            "hits": tally.step_hits,
            "hit_balls": tally.touching_this_step(),
            "contact_impulse": tally.impulse_this_step(),
            "total_hits": tally.total_hits,
            "balls_hit": tally.struck,
            "damage": tally.damage,
            "time": self.data.time,
            "physics_unstable": False,
        }
