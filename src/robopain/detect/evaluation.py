"""Evaluating a perturbation detector against simulator ground truth (thesis 3.4.2).

This is the only place in :mod:`robopain.detect` that reads contact ground
truth, and it only grades: nothing computed here feeds training or calibration
(the thesis' threshold rule, which does use ground truth, is reported for
comparison).

Protocol: ``simulations`` seeded episodes of the body's perturbed env per policy
(Dodge Ball: one ball, the robot stationary or moving randomly; Rotating Bar: the
bar turning, the arm moving randomly or reaching its target). Definitions:

* trajectory level (thesis): a *hit* trajectory is one in which the ball (bar)
  touched the robot; a false positive is a trajectory without a hit whose score
  crossed the threshold; a false negative is a hit trajectory whose score never did.
* step level: a step is positive when the ball (bar) touched the robot during it
  (``info["contact_impulse"] > 0``); precision and recall of the flags; AUROC of
  the running score (and, per trajectory, of its largest score against "hit").
* detection delay: control steps from the first contact to the first flag at or
  after it (hit trajectories that were flagged).
* contact events: each run of consecutive contact steps is one event; it is *felt*
  when a step from its first to ``EVENT_GRACE_STEPS`` after its last is flagged.
  Event recall overall and per third of the events' summed impulse (light, middle,
  heavy) says which contacts the detector feels.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robopain.bodies import Body, DodgeBallBody
from robopain.sim.episodes import StepRecord, episode_seed, run_episode
from robopain.sim.imu import proprioception


@dataclass(frozen=True)
class EvalConfig:
    """Which ground-truth simulations grade the detector."""

    simulations: int = 150
    """Evaluation episodes per policy (the thesis: 150 one-ball episodes)."""
    policies: tuple[str, ...] = DodgeBallBody.evaluation_policies
    """Robot policies, names the body knows (Dodge Ball: stationary, random, or an
    action index; Rotating Bar: stationary, random, reach)."""
    seed: int = 10_000
    """Seed of the first episode (away from the safe data's seeds)."""

    def __post_init__(self) -> None:
        if self.simulations < 1:
            raise ValueError(f"evaluate.simulations must be >= 1, got {self.simulations}")
        if not self.policies:
            raise ValueError("evaluate.policies must not be empty")

    def check_policies(self, body) -> None:
        """Every policy must be one ``body`` (a :class:`DodgeBallBody`-like config) knows."""
        unknown = [name for name in self.policies if name not in body.policy_names]
        if unknown:
            raise ValueError(
                f"evaluate.policies: unknown policy {unknown[0]!r} for the {body.name} body; "
                f"choose from {', '.join(body.policy_names)}"
            )


@dataclass(frozen=True)
class EvalTrajectory:
    """One graded episode: what the robot sensed, and (for grading only) the contacts."""

    policy: str
    seed: int
    states: np.ndarray  # float32 (T+1, S)
    actions: np.ndarray  # int64 (T,) discrete, float (T, A) continuous
    contact_impulse: np.ndarray  # float64 (T,) contact impulse on the robot per step (N s), ground truth

    @property
    def contact(self) -> np.ndarray:
        return self.contact_impulse > 0

    @property
    def hit(self) -> bool:
        return bool(self.contact.any())


def simulate_evaluation(
    config: EvalConfig, env_config: Body | None = None, progress=None, env_kwargs: dict[str, Any] | None = None
) -> list[EvalTrajectory]:
    """Run the seeded evaluation episodes of every policy (:func:`robopain.sim.episodes.run_episode`)
    and keep their ground truth; ``env_kwargs`` change the perturbed env's other settings."""
    env_config = env_config or DodgeBallBody()
    config.check_policies(env_config)
    env = env_config.make_perturbed_env(**(env_kwargs or {}))
    out = []
    try:
        for policy_name in config.policies:
            policy = env_config.make_policy(policy_name, env)
            for k in range(config.simulations):
                seed = episode_seed(config.seed, 0, k, stride=config.simulations)  # one evaluation seed
                trajectory = _TrajectoryRecorder()
                run_episode(env, policy, seed, trajectory)
                out.append(EvalTrajectory(policy_name, seed, *trajectory.arrays()))
                if progress:
                    progress(f"evaluation episodes ({policy_name})", k + 1, config.simulations)
    finally:
        env.close()
    return out


class _TrajectoryRecorder:
    """Keeps an episode's states, actions and contact impulses, up to its last valid step (the
    state an env returns when its physics became unstable is not the next state)."""

    def __init__(self) -> None:
        self.states: list[np.ndarray] = []
        self.actions: list[Any] = []
        self.impulses: list[float] = []
        self.valid = True

    def __call__(self, record: StepRecord) -> None:
        if record.action is None:
            self.states.append(proprioception(record.observation))
            return
        self.valid = self.valid and not record.info["physics_unstable"]
        if self.valid:
            self.states.append(proprioception(record.observation))
            self.actions.append(record.action)
            self.impulses.append(float(np.sum(record.info["contact_impulse"])))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(states (T+1, S), actions (T,) or (T, A), contact impulses (T,))``."""
        return np.array(self.states), np.array(self.actions), np.array(self.impulses)


def auroc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve (Mann-Whitney U with mid-ranks for ties); NaN without both classes."""
    scores, labels = np.asarray(scores, dtype=np.float64), np.asarray(labels, dtype=bool)
    positives, negatives = int(labels.sum()), int((~labels).sum())
    if not positives or not negatives:
        return float("nan")
    order = np.argsort(scores, kind="mergesort")
    sorted_scores = scores[order]
    ranks = np.empty(len(scores))
    boundaries = np.flatnonzero(np.diff(sorted_scores)) + 1
    starts = np.concatenate([[0], boundaries])
    ends = np.concatenate([boundaries, [len(scores)]])
    for a, b in zip(starts, ends, strict=True):
        ranks[order[a:b]] = (a + b + 1) / 2  # mid-rank, 1-based
    return float((ranks[labels].sum() - positives * (positives + 1) / 2) / (positives * negatives))


EVENT_GRACE_STEPS = 2  # control steps after a contact event in which a flag still counts as feeling it


def contact_events(trajectory: EvalTrajectory, flags: np.ndarray) -> list[tuple[float, bool]]:
    """``(summed impulse in N s, felt)`` of every run of consecutive contact steps."""
    contact = trajectory.contact
    starts = np.flatnonzero(contact & ~np.concatenate([[False], contact[:-1]]))
    ends = np.flatnonzero(contact & ~np.concatenate([contact[1:], [False]])) + 1
    return [
        (float(trajectory.contact_impulse[a:b].sum()), bool(flags[a : b + EVENT_GRACE_STEPS].any()))
        for a, b in zip(starts, ends, strict=True)
    ]


@dataclass
class DetectionMetrics:
    """Grades of one detector (one threshold) on a set of trajectories."""

    trajectories: int
    hit_trajectories: int
    false_positives: int
    false_negatives: int
    step_precision: float
    step_recall: float
    step_auroc: float
    trajectory_auroc: float  # largest score of a trajectory against "the ball hit it"
    median_delay_steps: float
    event_recall: float = float("nan")  # contact events felt, of all
    event_recall_by_impulse: list[float] = field(default_factory=list)  # light, middle, heavy third
    delays: list[int] = field(default_factory=list)
    per_policy: dict[str, dict[str, int]] = field(default_factory=dict)

    def as_row(self) -> dict[str, Any]:
        return {
            "trajectories": self.trajectories,
            "hits": self.hit_trajectories,
            "FP": self.false_positives,
            "FN": self.false_negatives,
            "FN %": 100 * self.false_negatives / max(self.hit_trajectories, 1),
            "precision": self.step_precision,
            "recall": self.step_recall,
            "AUROC": self.step_auroc,
            "trajectory AUROC": self.trajectory_auroc,
            "median delay": self.median_delay_steps,
            "event recall": self.event_recall,
            "event recall light/middle/heavy": "/".join(f"{r:.2f}" for r in self.event_recall_by_impulse) or "-",
        }


def grade(trajectories: list[EvalTrajectory], scores: list[np.ndarray], threshold: float) -> DetectionMetrics:
    """Trajectory- and step-level grades of running ``scores`` (one array per trajectory)."""
    if len(trajectories) != len(scores):
        raise ValueError(f"{len(trajectories)} trajectories but {len(scores)} score arrays")
    fp = fn = hits = 0
    delays: list[int] = []
    per_policy: dict[str, dict[str, int]] = {}
    events: list[tuple[float, bool]] = []
    for trajectory, score in zip(trajectories, scores, strict=True):
        flags = score > threshold
        events += contact_events(trajectory, flags)
        counts = per_policy.setdefault(trajectory.policy, {"trajectories": 0, "hits": 0, "FP": 0, "FN": 0})
        counts["trajectories"] += 1
        if trajectory.hit:
            hits += 1
            counts["hits"] += 1
            first_contact = int(np.argmax(trajectory.contact))
            later_flags = np.flatnonzero(flags[first_contact:])
            if later_flags.size:
                delays.append(int(later_flags[0]))
            if not flags.any():
                fn += 1
                counts["FN"] += 1
        elif flags.any():
            fp += 1
            counts["FP"] += 1
    impulse = np.array([e[0] for e in events])
    felt = np.array([e[1] for e in events], dtype=bool)
    by_impulse = []
    if len(events) >= 3:
        order = np.argsort(impulse, kind="mergesort")
        by_impulse = [float(felt[part].mean()) for part in np.array_split(order, 3)]
    all_scores = np.concatenate(scores)
    labels = np.concatenate([t.contact for t in trajectories])
    flags = all_scores > threshold
    true_flags = int((flags & labels).sum())
    return DetectionMetrics(
        trajectories=len(trajectories),
        hit_trajectories=hits,
        false_positives=fp,
        false_negatives=fn,
        step_precision=true_flags / flags.sum() if flags.any() else float("nan"),
        step_recall=true_flags / labels.sum() if labels.any() else float("nan"),
        step_auroc=auroc(all_scores, labels),
        trajectory_auroc=auroc(np.array([s.max() for s in scores]), np.array([t.hit for t in trajectories])),
        median_delay_steps=float(np.median(delays)) if delays else float("nan"),
        event_recall=float(felt.mean()) if len(events) else float("nan"),
        event_recall_by_impulse=by_impulse,
        delays=delays,
        per_policy=per_policy,
    )
