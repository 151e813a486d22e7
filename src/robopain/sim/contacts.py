"""Contact ground truth accumulated over the physics sub-steps of one control step.

Both benchmarks count *hits* between the robot and ``N`` strikers (Dodge Ball: the
balls; Rotating Bar: the bar, once per arm) from MuJoCo contact sensors read after
every physics sub-step. A contact starts a new hit unless the same striker touched
less than ``separation`` seconds before (a ball resting against the robot, or a bar
pushing an arm for several steps, is one hit, not many). Ground truth: for
evaluation only, never for a training signal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ContactTally:
    """Hits and contact impulses of ``N`` strikers, per control step and per episode.

    Attributes:
        separation: seconds without contact before the same striker can hit again.
        last_touch: ``(N,)`` sim time of each striker's latest contact (s), ``-inf`` if none.
        ever_hit: ``(N,)`` bool, the striker touched the robot this episode.
        step_hits: hits that started during the current control step.
        step_touching: ``(N,)`` bool, touching at any sub-step of this step; None: no contact.
        step_impulse: ``(N,)`` contact impulse this step (N s); None: no contact.
        total_hits: hits this episode.
        struck: strikers that touched the robot this episode, the count of ``ever_hit``, kept
            by :meth:`record` (its only writer) so that a step does not count it again.
        damage: summed contact impulse this episode (N s).
    """

    separation: float
    last_touch: np.ndarray
    ever_hit: np.ndarray
    step_hits: int = 0
    step_touching: np.ndarray | None = None
    step_impulse: np.ndarray | None = None
    total_hits: int = 0
    struck: int = 0
    damage: float = 0.0

    @classmethod
    def empty(cls, strikers: int, separation: float) -> ContactTally:
        """A tally at the start of an episode."""
        return cls(separation, np.full(strikers, -np.inf), np.zeros(strikers, dtype=bool))

    @property
    def strikers(self) -> int:
        return len(self.last_touch)

    def start_step(self) -> None:
        """Forget the previous control step's contacts (episode totals stay)."""
        self.step_hits = 0
        self.step_touching = None
        self.step_impulse = None

    def record(self, touching: np.ndarray, force: np.ndarray, now: float, timestep: float) -> None:
        """One physics sub-step's contacts.

        Args:
            touching: ``(N,)`` bool, the striker touches the robot now (a fresh array: the
                tally may keep it).
            force: ``(N,)`` magnitude of its net contact force now (N); a fresh array too.
            now: simulation time (s).
            timestep: physics time step (s); impulse = force * timestep.
        """
        onsets = touching & (now - self.last_touch > self.separation)
        self.last_touch[touching] = now
        count = int(np.count_nonzero(onsets))
        self.step_hits += count
        self.total_hits += count
        self.ever_hit |= touching
        self.struck = int(np.count_nonzero(self.ever_hit))
        impulse = force
        impulse *= timestep
        impulse[~touching] = 0.0
        if self.step_touching is None:
            self.step_touching, self.step_impulse = touching, impulse
        else:
            self.step_touching |= touching
            self.step_impulse += impulse
        self.damage += float(impulse.sum())

    def touching_this_step(self) -> np.ndarray:
        """``(N,)`` bool of this step (all False when nothing touched)."""
        return np.zeros(self.strikers, dtype=bool) if self.step_touching is None else self.step_touching

    def impulse_this_step(self) -> np.ndarray:
        """``(N,)`` contact impulse of this step in N s (zeros when nothing touched)."""
        return np.zeros(self.strikers) if self.step_impulse is None else self.step_impulse
