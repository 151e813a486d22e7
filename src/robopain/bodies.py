"""The robots whose pain is learned, each described once: a :class:`Body` per robot.

A body says everything the studies need to know about "which robot": the env it lives
in (safe, and perturbed for grading), its state and its actions, the policies it is
driven by, and how it is named in reports and in a detector's metadata. Everything
downstream (safe-data collection, the dynamics models, the detector's calibration and
grading, the RL tasks) asks the body and never branches on which robot it is.

* :class:`DodgeBallBody`: the wheeled robot of Dodge Ball; its safe world has no balls,
  its perturbed one a ball fired at it.
* :class:`ArmBody`: the Rotating Bar's arm; its safe world has no bar, its perturbed one
  the bar turning through the arm's workspace.

Bodies are frozen dataclasses of the env arguments that shape the robot's motion; they
check their values when made, without building an env. :func:`body_from_metadata`
rebuilds the body a detector was calibrated on.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar, Literal, Protocol, runtime_checkable

from robopain.sim.arm_policies import ARM_POLICY_NAMES, make_arm_policy
from robopain.sim.checks import PHYSICS_TIMESTEP, substeps_of
from robopain.sim.dodgeball import IMU_LABELS, STATE_LABELS, WHEEL_STATE_LABELS, DodgeBallEnv
from robopain.sim.dodgeball_config import DodgeBallConfig
from robopain.sim.imu import proprioception_labels, units_channel_labels
from robopain.sim.policies import POLICY_NAMES, make_policy
from robopain.sim.rotating_bar import ARM_STATE_LABELS, RotatingBarEnv
from robopain.sim.rotating_bar_config import RotatingBarConfig
from robopain.sim.rotating_bar_scene import JOINTS_PER_ARM, arm_imu_units, arm_prefix


def _felt_labels(state: tuple[str, ...], channels: tuple[str, ...], control_period: float) -> tuple[str, ...]:
    """The detector's input labels of a body with an IMU: its state's, then each sub-step's channels."""
    return proprioception_labels(state, channels, substeps_of(control_period, PHYSICS_TIMESTEP))


@runtime_checkable
class Body(Protocol):
    """What every robot of the studies provides (see :class:`DodgeBallBody` and :class:`ArmBody`)."""

    name: ClassVar[str]
    """Which body this is: a key of :data:`BODIES`, saved in a detector's metadata."""
    striker: ClassVar[str]
    """What perturbs the body in its evaluation episodes (for reports)."""
    evaluation_episodes: ClassVar[str]
    """The evaluation episodes, in words (for reports)."""
    evaluation_policies: ClassVar[tuple[str, ...]]
    """The policies its detector is graded with by default (names :meth:`make_policy` knows)."""
    num_actions: ClassVar[int]
    """Discrete actions (0 when the actions are continuous)."""
    control_period: float
    """Seconds per control step."""

    @property
    def action_size(self) -> int:
        """Continuous action dimensions (0 when the actions are discrete)."""

    @property
    def state_labels(self) -> tuple[str, ...]:
        """The names of the state's entries, in order: the detector's state is this long."""

    @property
    def policy_names(self) -> tuple[str, ...]:
        """The policies :meth:`make_policy` knows."""

    def make_env(self, *args: Any, **kwargs: Any) -> Any:
        """The safe env of this body (nothing perturbs it), state only unless asked for a camera."""

    def make_perturbed_env(self, **kwargs: Any) -> Any:
        """The env its detector is graded on: the body's striker present, state only; ``kwargs``
        change other env settings (a variant of the world the detector never saw)."""

    def make_policy(self, name: str, env: Any = None) -> Any:
        """Evaluation policy ``name`` for ``env``: ``policy(observation, rng) -> action``."""

    def env_arguments(self) -> dict[str, Any]:
        """The safe env's constructor arguments (recorded in a transition file)."""


@dataclass(frozen=True)
class DodgeBallBody:
    """The wheeled robot of Dodge Ball (arguments of ``DodgeBallEnv`` that shape its motion).

    Safe data come from Dodge Ball with no balls (thesis 3.3.2); its detector is graded on
    one-ball episodes.
    """

    name: ClassVar[str] = "dodgeball"
    striker: ClassVar[str] = "ball"
    evaluation_episodes: ClassVar[str] = "one-ball episodes"
    evaluation_policies: ClassVar[tuple[str, ...]] = ("stationary", "random")
    num_actions: ClassVar[int] = 5
    """Discrete actions (Dodge Ball's five wheel speeds)."""

    time_limit: float = 6.0
    """Episode length (s); with no balls every episode runs to this limit."""
    control_period: float = 0.025
    """Seconds per control step."""
    wheel_speed_noise: float = 0.2
    """Standard deviation of the multiplicative wheel-speed noise."""
    floor_friction: float = 0.8
    """Sliding friction of the floor."""
    wheel_friction: float = 1.0
    """Sliding friction of the wheels; they grip with the larger of the two (MuJoCo's rule)."""
    lane_tilt: float = 0.0
    """Slope of the lane toward +x (degrees; 0: level, the benchmark's)."""
    wheel_encoders: bool = True
    """Include the wheels' rim speeds in the state (15-D); False: the thesis' 13-D state."""
    imu: bool = False
    """Feel at the physics rate as well: the env's ``imu`` window (an accelerometer, a gyroscope
    and both wheel motors' torques every 5 ms sub-step, :mod:`robopain.sim.imu`) follows the
    state in the detector's input (:func:`robopain.sim.imu.proprioception`)."""

    def __post_init__(self) -> None:  # the env's own checks, without building one
        DodgeBallConfig(num_balls=0, camera_observation=False, **asdict(self))

    @property
    def action_size(self) -> int:
        """Continuous action dimensions: none."""
        return 0

    @property
    def state_labels(self) -> tuple[str, ...]:
        """The 13-D state of the thesis, plus the two wheels' rim speeds with ``wheel_encoders``,
        plus every sub-step's IMU channels with ``imu`` (what the detector reads, in order)."""
        state = self.observed_state_labels
        return _felt_labels(state, IMU_LABELS, self.control_period) if self.imu else state

    @property
    def observed_state_labels(self) -> tuple[str, ...]:
        """The entries of the env's ``state`` observation, which the policies read: the 13-D
        state of the thesis, plus the wheels' rim speeds with ``wheel_encoders`` (never the IMU
        window, a key of its own)."""
        return STATE_LABELS + (WHEEL_STATE_LABELS if self.wheel_encoders else ())

    @property
    def policy_names(self) -> tuple[str, ...]:
        """Evaluation policies :meth:`make_policy` knows."""
        return POLICY_NAMES

    def make_env(self, num_balls: int = 0, camera: bool = False, **kwargs: Any) -> DodgeBallEnv:
        """A ``DodgeBallEnv`` with these settings (``num_balls=0``: safe); state only unless ``camera``."""
        return DodgeBallEnv(num_balls, camera_observation=camera, **asdict(self), **kwargs)

    def make_perturbed_env(self, **kwargs: Any) -> DodgeBallEnv:
        """The detector's evaluation env: one ball, state only (``kwargs``: other env settings)."""
        return self.make_env(num_balls=1, **kwargs)

    def make_policy(self, name: str, env: Any = None):
        """Evaluation policy ``name`` (:data:`robopain.sim.policies.POLICY_NAMES`)."""
        return make_policy(name)

    def env_arguments(self) -> dict[str, Any]:
        """The safe env's constructor arguments (recorded in the transition file)."""
        return {"num_balls": 0, "camera_observation": False, **asdict(self)}


#: The tasks an arm's evaluation episodes may have (what its ``reach`` policy reaches for).
ARM_EVALUATION_TASKS = ("fixed", "sequence", "moving")


@dataclass(frozen=True)
class ArmBody:
    """The Rotating Bar's arm (arguments of ``RotatingBarEnv`` that shape its motion).

    Safe data come from the scene **without the bar** (task ``none``: no target, episodes
    end at the time limit), random joint targets held for a few steps; its detector is
    graded on episodes with the bar turning, the arm moving randomly or reaching its
    target (ground truth: the bar's contacts).
    """

    name: ClassVar[str] = "rotating_bar"
    striker: ClassVar[str] = "bar"
    evaluation_episodes: ClassVar[str] = "Rotating Bar episodes with the bar turning"
    evaluation_policies: ClassVar[tuple[str, ...]] = ("random", "reach")
    num_actions: ClassVar[int] = 0
    """Discrete actions (none: the arm takes continuous joint targets)."""

    num_arms: int = 1
    """Arms (1, or 2 for the two-arm variant)."""
    time_limit: float = 8.0
    """Episode length (s); a safe episode runs to this limit."""
    control_period: float = 0.025
    """Seconds per control step."""
    joint_noise: float = 0.02
    """Standard deviation of the servo target noise (rad)."""
    link_lengths: tuple[float, float, float] = (0.35, 0.3, 0.1)
    """Upper arm, forearm and hand lengths (m)."""
    bar_angular_velocity: float = 1.5
    """The bar's angular velocity in the evaluation episodes (rad/s)."""
    evaluation_task: Literal["fixed", "sequence", "moving"] = "fixed"
    """The task of the evaluation episodes (what the ``reach`` policy reaches for)."""
    imu: bool = False
    """Feel at the physics rate as well: the env's ``imu`` window (an IMU on each arm's last
    link and its four joints' torques every 5 ms sub-step, :mod:`robopain.sim.imu`) follows
    the state in the detector's input (:func:`robopain.sim.imu.proprioception`)."""

    def __post_init__(self) -> None:  # the env's own checks, of both envs, without building one
        if self.evaluation_task not in ARM_EVALUATION_TASKS:
            raise ValueError(f"evaluation_task must be one of {ARM_EVALUATION_TASKS}, got {self.evaluation_task!r}")
        RotatingBarConfig(task="none", bar=False, camera_observation=False, **self._env_kwargs())
        RotatingBarConfig(task=self.evaluation_task, bar=True, camera_observation=False, **self._env_kwargs())

    @property
    def action_size(self) -> int:
        """Continuous action dimensions: four joint targets per arm."""
        return JOINTS_PER_ARM * self.num_arms

    @property
    def state_labels(self) -> tuple[str, ...]:
        """Each arm's 17-D proprioception, arm by arm, then with ``imu`` every sub-step's IMU
        channels (what the detector reads, in order)."""
        state = tuple(f"{arm_prefix(a)}_{label}" for a in range(self.num_arms) for label in ARM_STATE_LABELS)
        channels = units_channel_labels(arm_imu_units(self.num_arms))
        return _felt_labels(state, channels, self.control_period) if self.imu else state

    @property
    def policy_names(self) -> tuple[str, ...]:
        """Evaluation policies :meth:`make_policy` knows."""
        return ARM_POLICY_NAMES

    def _env_kwargs(self) -> dict[str, Any]:
        kwargs = asdict(self)
        kwargs.pop("evaluation_task")
        return kwargs

    def make_env(self, bar: bool = False, camera: bool = False, task: str = "none", **kwargs: Any) -> RotatingBarEnv:
        """A ``RotatingBarEnv`` of this body; by default the safe one (no bar, no task, state only)."""
        return RotatingBarEnv(task=task, bar=bar, camera_observation=camera, **self._env_kwargs(), **kwargs)

    def make_perturbed_env(self, **kwargs: Any) -> RotatingBarEnv:
        """The detector's evaluation env: the bar turning, the evaluation task, state only
        (``kwargs``: other env settings)."""
        return self.make_env(bar=True, task=self.evaluation_task, **kwargs)

    def make_policy(self, name: str, env: Any = None):
        """Evaluation policy ``name`` for ``env`` (:data:`robopain.sim.arm_policies.ARM_POLICY_NAMES`)."""
        return make_arm_policy(name, env)

    def env_arguments(self) -> dict[str, Any]:
        """The safe env's constructor arguments (recorded in the transition file)."""
        return {"task": "none", "bar": False, "camera_observation": False, **self._env_kwargs()}


#: Every body, by its :attr:`Body.name`.
BODIES: dict[str, type[DodgeBallBody] | type[ArmBody]] = {body.name: body for body in (DodgeBallBody, ArmBody)}


def make_body(name: str, values: dict[str, Any] | None = None) -> DodgeBallBody | ArmBody:
    """The body ``name`` (a key of :data:`BODIES`) from ``asdict`` output read back from JSON
    or a checkpoint (lists become tuples); the defaults for missing values."""
    if name not in BODIES:
        raise ValueError(f"unknown body {name!r}; the bodies are {', '.join(BODIES)}")
    cls = BODIES[name]
    values = dict(values or {})
    for field in fields(cls):
        if isinstance(values.get(field.name), list):
            values[field.name] = tuple(values[field.name])
    return cls(**values)


def body_from_metadata(metadata: dict[str, Any]) -> DodgeBallBody | ArmBody:
    """The body a detector was calibrated on, from its ``metadata`` (``body`` and ``env``);
    Dodge Ball's defaults for a detector saved without them."""
    return make_body(metadata.get("body", DodgeBallBody.name), metadata.get("env", {}))
