"""What the Rotating Bar's arms are asked to reach: one object per task level.

A task draws each arm's targets at reset (:meth:`ReachTask.draw`) and says where the
current one is at time ``t`` (:meth:`ReachTask.current`); the env rewards reaching them
(unless :attr:`ReachTask.rewarded` is False) and moves the target markers every step
when :attr:`ReachTask.moves`. Positions are in metres, in the world frame.

* :class:`FixedTarget` (``"fixed"``): one target at ``target_position`` from each
  arm's base, mirrored in y for the second arm;
* :class:`TargetSequence` (``"sequence"``): ``num_targets`` targets per episode, drawn
  in the bar's sweep, reached one after another;
* :class:`MovingTarget` (``"moving"``): a target circling ``target_position``;
* :class:`NoTask` (``"none"``): no target (hidden under the floor) and no reward: the
  body alone, for collecting safe data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

TaskLevel = Literal["fixed", "sequence", "moving", "none"]
TASK_LEVELS: tuple[TaskLevel, ...] = ("fixed", "sequence", "moving", "none")


@dataclass(frozen=True)
class Workspace:
    """Where the arms stand and the bar sweeps, as the tasks need it (m)."""

    arm_bases: tuple[tuple[float, float], ...]
    """``(x, y)`` of each arm's base on the floor."""
    shoulder_height: float
    """Height of the shoulder joint above the floor."""
    reach: float
    """Summed link lengths: the farthest the hand gets from the shoulder."""
    bar_pivot: tuple[float, float]
    """``(x, y)`` of the bar's vertical axis."""
    bar_length: float
    """The bar's full length, centred on its axis."""
    bar_height: float
    """Height of the bar's centre line."""

    def bases(self) -> np.ndarray:
        """``(arms, 3)`` the arms' bases, on the floor."""
        return np.array([[x, y, 0.0] for x, y in self.arm_bases])


class ReachTask:
    """A task level: its targets per episode and the current one."""

    name: ClassVar[TaskLevel]
    rewarded: ClassVar[bool] = True
    """False: no reward, no success, episodes end at the time limit only."""
    moves: ClassVar[bool] = False
    """The current target changes with time (placed again every step)."""
    num_targets: int = 1
    """Targets per arm and episode."""

    def draw(self, workspace: Workspace, rng: np.random.Generator) -> np.ndarray:
        """``(arms, num_targets, 3)`` each arm's targets this episode."""
        raise NotImplementedError

    def current(self, targets: np.ndarray, phase: np.ndarray, time: float) -> np.ndarray:
        """``(arms, 3)`` where each arm's current target is at ``time`` (s), from its drawn
        target ``targets (arms, 3)`` and its orbit phase ``phase (arms,)`` (rad, drawn at reset)."""
        return targets


def _mirrored(workspace: Workspace, position: tuple[float, float, float]) -> np.ndarray:
    """``(arms, 1, 3)``: ``position`` from each arm's base, y mirrored for the second arm."""
    mirror = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 1.0]])[: len(workspace.arm_bases)]
    return (workspace.bases() + mirror * np.asarray(position))[:, None, :]


@dataclass(frozen=True)
class FixedTarget(ReachTask):
    """Reach ``target_position`` (relative to each arm's base, m) and hold it there."""

    name: ClassVar[TaskLevel] = "fixed"
    target_position: tuple[float, float, float] = (0.45, 0.2, 0.3)

    def draw(self, workspace: Workspace, rng: np.random.Generator) -> np.ndarray:
        return _mirrored(workspace, self.target_position)


@dataclass(frozen=True)
class MovingTarget(ReachTask):
    """Reach a target circling ``target_position`` (radius ``orbit_radius`` m, horizontal,
    ``orbit_speed`` rad/s, from a phase drawn per arm at reset)."""

    name: ClassVar[TaskLevel] = "moving"
    moves: ClassVar[bool] = True
    target_position: tuple[float, float, float] = (0.45, 0.2, 0.3)
    orbit_radius: float = 0.1
    orbit_speed: float = 0.6

    def draw(self, workspace: Workspace, rng: np.random.Generator) -> np.ndarray:
        return _mirrored(workspace, self.target_position)

    def current(self, targets: np.ndarray, phase: np.ndarray, time: float) -> np.ndarray:
        angle = phase + self.orbit_speed * time
        out = targets.copy()
        out[:, 0] += self.orbit_radius * np.cos(angle)
        out[:, 1] += self.orbit_radius * np.sin(angle)
        return out


@dataclass(frozen=True)
class TargetSequence(ReachTask):
    """Reach ``num_targets`` targets one after another, drawn per episode in the bar's sweep
    (a disc of 90 % of its radius around the pivot), at the bar's height +/- 5 cm, within
    90 % of the arm's reach and at least 15 cm in front of its base."""

    name: ClassVar[TaskLevel] = "sequence"
    num_targets: int = 3

    def draw(self, workspace: Workspace, rng: np.random.Generator) -> np.ndarray:
        bases = workspace.bases()
        out = np.empty((len(bases), self.num_targets, 3))
        for arm, base in enumerate(bases):
            shoulder = base + (0.0, 0.0, workspace.shoulder_height)
            k, attempts = 0, 0
            while k < self.num_targets:
                attempts += 1
                if attempts > 10_000:
                    raise ValueError(
                        "no point of the bar's sweep is within the arm's reach and in front of it: move bar_pivot "
                        "closer to the arm, or lengthen link_lengths (the sequence task draws its targets there)"
                    )
                radius = 0.9 * workspace.bar_length / 2 * math.sqrt(rng.random())
                angle = rng.uniform(0, 2 * math.pi)
                point = np.array(
                    [
                        workspace.bar_pivot[0] + radius * math.cos(angle),
                        workspace.bar_pivot[1] + radius * math.sin(angle),
                        workspace.bar_height + rng.uniform(-0.05, 0.05),
                    ]
                )
                if np.linalg.norm(point - shoulder) <= 0.9 * workspace.reach and point[0] - base[0] > 0.15:
                    out[arm, k] = point
                    k += 1
        return out


@dataclass(frozen=True)
class NoTask(ReachTask):
    """No target (hidden 1 m under the floor), no reward: the body alone."""

    name: ClassVar[TaskLevel] = "none"
    rewarded: ClassVar[bool] = False

    def draw(self, workspace: Workspace, rng: np.random.Generator) -> np.ndarray:
        return (workspace.bases() + (0.0, 0.0, -1.0))[:, None, :]


def make_reach_task(
    level: str,
    target_position: tuple[float, float, float],
    num_targets: int,
    orbit_radius: float,
    orbit_speed: float,
) -> ReachTask:
    """The task of ``level`` (:data:`TASK_LEVELS`) with the env's task settings."""
    if level == "fixed":
        return FixedTarget(target_position)
    if level == "moving":
        return MovingTarget(target_position, orbit_radius, orbit_speed)
    if level == "sequence":
        return TargetSequence(num_targets)
    if level == "none":
        return NoTask()
    raise ValueError(f"task must be one of {TASK_LEVELS}, got {level!r}")
