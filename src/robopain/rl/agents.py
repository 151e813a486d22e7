"""What the evaluation protocol drives: an agent acting for a batch of Dodge Ball envs.

An agent sees the batch's observations (a dict of arrays with a leading env axis,
as a Gymnasium or Stable-Baselines3 vector env returns them) and a flag per env
that is True on the first step of an episode (recurrent agents reset their memory
there), and returns one action per env. Learned agents live with their learners
(:mod:`robopain.rl.reinforce`, :mod:`robopain.rl.ppo`); the oracle planner in
:mod:`robopain.rl.oracle`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import gymnasium as gym
import numpy as np

from robopain.rl.observations import PolicyView
from robopain.sim.arm_policies import make_arm_policy
from robopain.sim.dodgeball import ACTION_NAMES, STATE_LABELS
from robopain.sim.policies import make_policy


class Agent(Protocol):
    name: str
    needs_camera: bool
    """Whether the agent reads ``observation["image"]`` (False: the env may skip rendering)."""

    def attach(self, envs: Sequence[gym.Env]) -> None:
        """The envs the batch comes from, index for index, before the first ``act``.
        Only the oracle reads them (it plans in copies of their simulators)."""

    def seed(self, seed: int) -> None:
        """Seed the agent's own randomness (called once per evaluation seed)."""

    def act(self, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        """Actions ``int (B,)`` for observations with a leading env axis ``B``; ``episode_starts`` bool ``(B,)``."""


def frames_read_next(agent: Agent) -> bool:
    """Whether ``agent`` may read the camera frames of the observations the next step
    returns: its own ``frames_read_next()`` where it has one (an agent that looks only every
    few steps, or never), else True. The evaluation leaves unread frames unrendered."""
    says = getattr(agent, "frames_read_next", None)
    return True if says is None else bool(says())


class FixedAgent:
    """A fixed policy of :mod:`robopain.sim.policies`: ``"stationary"``, ``"random"``
    or a constant action ``"0"``-``"4"``."""

    needs_camera = False

    def __init__(self, policy: str) -> None:
        self.name = policy
        self._policy = make_policy(policy)
        self._rng = np.random.default_rng(0)

    def attach(self, envs: Sequence[gym.Env]) -> None:
        """A fixed policy ignores its envs."""

    def seed(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def act(self, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        return np.array([self._policy(None, self._rng) for _ in range(len(episode_starts))], dtype=np.int64)


_POSE_INDICES = tuple(STATE_LABELS.index(label) for label in ("x", "qw", "qz"))


class WeaveAgent:
    """A scripted, blind reference for the eight-ball tasks: drive at full speed along
    the lane and turn back once the robot is more than ``turn_at`` metres from its centre.

    It reads only the robot's own pose (``state`` entries ``x`` and the orientation
    quaternion, proprioception) and never the camera or the balls: what a policy can
    reach on the ``tracking`` task without seeing anything, against which a learner's
    use of its eyes is measured. Directions are in the world: a hit that spins the
    robot round does not reverse its weave. The first leg is toward +x.
    """

    needs_camera = False

    def __init__(self, turn_at: float = 1.2) -> None:
        if not (np.isfinite(turn_at) and turn_at > 0):
            raise ValueError(f"turn_at must be a distance > 0 m, got {turn_at!r}")
        self.name, self.turn_at = "weave", float(turn_at)
        self._toward_minus_x = np.zeros(0, dtype=bool)

    def attach(self, envs: Sequence[gym.Env]) -> None:
        self._toward_minus_x = np.zeros(len(envs), dtype=bool)

    def seed(self, seed: int) -> None:
        """The weave is deterministic."""

    def act(self, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        state = np.asarray(observations["state"], dtype=np.float64)
        x, qw, qz = (state[:, index] for index in _POSE_INDICES)
        heading_x = np.cos(2.0 * np.arctan2(qz, qw))  # the body's forward axis along world x (yaw only)
        backward = self._toward_minus_x[: len(x)]
        backward[np.asarray(episode_starts, dtype=bool)] = False
        backward[x > self.turn_at] = True
        backward[x < -self.turn_at] = False
        forward = np.where(backward, -heading_x, heading_x) >= 0
        return np.where(forward, ACTION_NAMES.index("full right"), ACTION_NAMES.index("full left")).astype(np.int64)


PICTURE_KEYS = ("frames", "image")
"""Observation entries that hold camera pictures."""


class BlindfoldedAgent:
    """A learned ``agent`` graded with its camera pictures replaced by zeros (a black
    camera): how much of what it does comes from its eyes. Its name is the agent's with
    ``_blindfolded`` appended; everything else (state, last action, memory) it sees as before."""

    def __init__(self, agent: Agent) -> None:
        if not agent.needs_camera:
            raise ValueError(f"{agent.name} sees no camera: there is nothing to blindfold")
        self.agent, self.name, self.needs_camera = agent, f"{agent.name}_blindfolded", True

    def attach(self, envs: Sequence[gym.Env]) -> None:
        self.agent.attach(envs)

    def frames_read_next(self) -> bool:
        """A blindfolded agent reads no frame."""
        return False

    def seed(self, seed: int) -> None:
        self.agent.seed(seed)

    def act(self, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        dark = {k: np.zeros_like(v) if k in PICTURE_KEYS else v for k, v in observations.items()}
        return self.agent.act(dark, episode_starts)


class AgentPolicy:
    """An :class:`Agent` driving one Dodge Ball env as a :data:`robopain.sim.policies.Policy`
    (``policy(raw observation, rng) -> action``), e.g. for :func:`robopain.sim.video.record_video`:
    it builds the policy's view (:class:`robopain.rl.observations.PolicyView`) from the raw
    observations. Call :meth:`start` with the episode's seed before each episode."""

    def __init__(self, agent: Agent, env: gym.Env) -> None:
        self.agent, self.env = agent, env
        self.view = PolicyView(int(env.action_space.n), frames=agent.needs_camera)
        self._first, self._last = True, None

    def start(self, seed: int) -> None:
        self.view.reset()
        self.agent.attach([self.env])
        self.agent.seed(seed)
        self._first, self._last = True, None

    def __call__(self, observation: dict[str, np.ndarray], rng: np.random.Generator) -> int:
        seen = self.view.observe(observation, self._last)
        action = int(self.agent.act({k: v[None] for k, v in seen.items()}, np.array([self._first]))[0])
        self._first, self._last = False, action
        return action


class ArmPolicyAgent:
    """A fixed Rotating Bar policy of :mod:`robopain.sim.arm_policies` (``stationary``,
    ``random``, ``reach``), one instance per env (the random one holds its targets)."""

    needs_camera = False

    def __init__(self, policy: str) -> None:
        self.name = policy
        self._policies: list = []
        self._rng = np.random.default_rng(0)

    def attach(self, envs: Sequence[gym.Env]) -> None:
        """Builds one policy per env (``reach`` uses the arm's kinematic model, never contacts)."""
        self._policies = [make_arm_policy(self.name, env.unwrapped) for env in envs]

    def seed(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def act(self, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        return np.stack(
            [
                policy({key: value[i] for key, value in observations.items()}, self._rng)
                for i, policy in enumerate(self._policies[: len(episode_starts)])
            ]
        )
