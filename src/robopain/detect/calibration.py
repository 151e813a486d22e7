"""Choosing the detector's threshold: the thesis' rule (needs ground truth) and ours (does not).

* :func:`thesis_threshold` (thesis 3.4.2): just above the largest score on the
  evaluation trajectories in which no ball touched the robot. Knowing which
  trajectories those are is simulator ground truth, so this threshold is for
  comparison only.
* :func:`calibrate_from_safe`: from **safe** trajectories only (held-out episodes of
  the no-ball data, where no collision can happen). The largest running score of
  each safe episode is a block maximum; a Gumbel distribution (the extreme-value
  law of block maxima of light-tailed scores) is fitted by moments to them (to
  their logarithms for the thesis score, an exponential of the residual), and the
  threshold is its ``1 - false_alarm_rate`` quantile: a collision-free episode as
  long as a safe one (6 s by default) exceeds it with probability
  ``false_alarm_rate``. Shorter episodes (one-ball episodes last ~2.5 s) have a
  lower rate still.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from robopain.data.transitions import TransitionSplit

EULER_GAMMA = 0.5772156649015329


def safe_trajectories(split: TransitionSplit) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(states (T+1, S), actions (T,))`` of every episode of a split of safe transitions."""
    out = []
    for rows in split.trajectories():
        states = np.concatenate([split.state[rows], split.next_state[rows][-1:]])
        out.append((states, split.action[rows]))
    return out


def gumbel_threshold(maxima: np.ndarray, false_alarm_rate: float, log: bool = False) -> dict[str, Any]:
    """Fit a Gumbel law to the maxima (or their logarithms) by moments; the threshold exceeded
    with probability ``false_alarm_rate``."""
    if not 0 < false_alarm_rate < 1:
        raise ValueError(f"false_alarm_rate must be in (0, 1), got {false_alarm_rate}")
    maxima = np.asarray(maxima, dtype=np.float64)
    if len(maxima) < 5:
        raise ValueError(f"calibration needs >= 5 safe trajectories, got {len(maxima)}; collect more safe data")
    if not (np.isfinite(maxima).all() and (maxima > 0).all()):
        raise ValueError("calibration scores must be finite and > 0")
    values = np.log(maxima) if log else maxima
    scale = max(float(values.std(ddof=1)) * math.sqrt(6) / math.pi, 1e-12)
    location = float(values.mean()) - EULER_GAMMA * scale
    quantile = location - scale * math.log(-math.log1p(-false_alarm_rate))
    return {
        "method": f"gumbel on {'log ' if log else ''}block maxima of safe trajectories",
        "threshold": math.exp(quantile) if log else quantile,
        "false_alarm_rate": false_alarm_rate,
        "gumbel_location": location,
        "gumbel_scale": scale,
        "trajectories": len(maxima),
        "largest_safe_maximum": float(maxima.max()),
    }


def calibrate_from_safe(detector, trajectories: list[tuple[np.ndarray, np.ndarray]], false_alarm_rate: float):
    """Set ``detector``'s threshold from safe trajectories only; returns the fit's summary."""
    scores = detector.score_trajectories(trajectories)
    # the thesis score is exp(|residual|): its logarithm is the light-tailed quantity
    log = detector.settings.score == "thesis"
    info = gumbel_threshold(np.array([s.max() for s in scores]), false_alarm_rate, log=log)
    info["steps_per_trajectory"] = float(np.mean([len(a) for _, a in trajectories]))
    detector.set_threshold(info["threshold"], info)
    return info


def thesis_threshold(collision_free_maxima: np.ndarray) -> dict[str, Any]:
    """Just above the largest score of the collision-free evaluation trajectories (uses ground truth)."""
    maxima = np.asarray(collision_free_maxima, dtype=np.float64)
    if not len(maxima):
        raise ValueError("the thesis rule needs at least one collision-free evaluation trajectory")
    largest = float(maxima.max())
    return {
        "method": "thesis: just above the largest collision-free evaluation score (ground truth)",
        "threshold": float(np.nextafter(largest, np.inf)),
        "trajectories": len(maxima),
    }
