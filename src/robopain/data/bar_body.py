"""The Rotating Bar arm as a body for the perturbation-detection study.

:class:`BarBodyConfig` has the interface of :class:`robopain.data.transitions.SafeEnvConfig`
(Dodge Ball's body), so the same collector, trainer, calibration and evaluation
(:mod:`robopain.study.detect`) run on the arm: safe data from the scene **without
the bar** (task ``none``: no target, episodes end at the time limit), random joint
targets held for a few steps; graded on episodes with the bar turning, the arm
moving randomly or reaching its target (ground truth: the bar's contacts).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

from robopain.sim.arm_policies import ARM_POLICY_NAMES, make_arm_policy
from robopain.sim.rotating_bar import ARM_STATE_LABELS, RotatingBarEnv
from robopain.sim.rotating_bar_scene import JOINTS_PER_ARM, arm_prefix


@dataclass(frozen=True)
class BarBodyConfig:
    """The arm the detector learns (arguments of ``RotatingBarEnv`` that shape its motion)."""

    body = "rotating_bar"
    """Which body this is (saved in a detector's metadata)."""
    striker = "bar"
    """What perturbs the body in the evaluation episodes (for reports)."""
    evaluation_episodes = "Rotating Bar episodes with the bar turning"
    """The evaluation episodes, in words (for reports)."""
    num_actions = 0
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

    def __post_init__(self) -> None:
        self.make_env()  # the env validates every value and names the bad one

    @property
    def action_size(self) -> int:
        """Continuous action dimensions: four joint targets per arm."""
        return JOINTS_PER_ARM * self.num_arms

    @property
    def state_labels(self) -> tuple[str, ...]:

        return tuple(f"{arm_prefix(a)}_{label}" for a in range(self.num_arms) for label in ARM_STATE_LABELS)

    @property
    def policy_names(self) -> tuple[str, ...]:

        return ARM_POLICY_NAMES

    def _env_kwargs(self) -> dict[str, Any]:
        kwargs = asdict(self)
        kwargs.pop("evaluation_task")
        return kwargs

    def make_env(self, bar: bool = False, camera: bool = False, task: str = "none", **kwargs: Any):
        """A ``RotatingBarEnv`` of this body; by default the safe one (no bar, no task, state only)."""

        return RotatingBarEnv(task=task, bar=bar, camera_observation=camera, **self._env_kwargs(), **kwargs)

    def make_perturbed_env(self):
        """The detector's evaluation env: the bar turning, the evaluation task, state only."""
        return self.make_env(bar=True, task=self.evaluation_task)

    def make_policy(self, name: str, env):
        """Evaluation policy ``name`` for ``env`` (:data:`robopain.sim.arm_policies.ARM_POLICY_NAMES`)."""

        return make_arm_policy(name, env)

    def env_arguments(self) -> dict[str, Any]:
        """The safe env's constructor arguments (recorded in the transition file)."""
        return {"task": "none", "bar": False, "camera_observation": False, **self._env_kwargs()}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> BarBodyConfig:
        """Rebuild from ``asdict`` output read back from JSON or a checkpoint (lists become tuples)."""
        values = dict(values)
        if "link_lengths" in values:
            values["link_lengths"] = tuple(values["link_lengths"])
        return cls(**values)
