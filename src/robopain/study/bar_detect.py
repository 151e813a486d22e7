"""Pain on an arm: the perturbation-detection study on the Rotating Bar's arm.

The same stages as Dodge Ball's (:mod:`robopain.study.detect`), on the arm's body
(:class:`robopain.bodies.ArmBody`): safe transitions from the scene
without the bar (random joint targets held 1-8 steps), dynamics models of the arm's
17-D proprioception (joint angles and velocities, end-effector position and axes) given its
continuous joint targets, calibration on held-out safe episodes only, and grading
against the bar's contacts on episodes with the bar turning (the arm moving
randomly, or reaching a target in the bar's sweep).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from robopain.bodies import ArmBody
from robopain.config import Profiles
from robopain.data.transitions import CollectConfig
from robopain.detect.evaluation import EvalConfig
from robopain.study.detect import DetectConfig


@dataclass(frozen=True)
class BarCollectConfig(CollectConfig):
    """Safe data of the arm: the Rotating Bar without its bar."""

    transitions: int = 60_000
    """Transitions to collect (rounded up to whole rounds of ``num_envs`` episodes)."""
    env: ArmBody = field(default_factory=ArmBody)
    """The arm."""


@dataclass(frozen=True)
class BarDetectConfig(DetectConfig):
    """The perturbation-detection study on the arm."""

    collect: BarCollectConfig = field(default_factory=BarCollectConfig)
    """Safe data."""
    evaluate: EvalConfig = field(
        default_factory=lambda: EvalConfig(simulations=50, policies=ArmBody.evaluation_policies, seed=10_000)
    )
    """Ground-truth evaluation episodes (the bar turning)."""


BAR_DETECT_PROFILES = Profiles(BarDetectConfig, {"default": None, "paper": "bar-detect-paper.toml"})
"""The Rotating Bar detection study's profiles (``study/profiles``); None: the defaults."""
