"""What the robot senses versus what only the evaluator may read.

Training signals, labels and thresholds may use the observation (camera image and
the robot's own state) but never simulator ground truth. These tests keep the
boundary explicit: the observation carries no contact information, and every
``info`` key is either listed in ``GROUND_TRUTH_INFO_KEYS`` or is bookkeeping.
"""

from __future__ import annotations

import numpy as np

from robopain.sim import BallLaunch, DodgeBallEnv
from robopain.sim.dodgeball import GROUND_TRUTH_INFO_KEYS, STATE_LABELS

BOOKKEEPING_INFO_KEYS = {"time", "physics_unstable", "physics_message"}


def test_every_info_key_is_classified_as_ground_truth_or_bookkeeping():
    env = DodgeBallEnv(2, reward="ground_truth_hits", camera_observation=False)
    _, info = env.reset(seed=0)
    seen = set(info)
    for _ in range(80):
        *_, info = env.step(2)
        seen |= set(info)
    unclassified = seen - set(GROUND_TRUTH_INFO_KEYS) - BOOKKEEPING_INFO_KEYS
    assert not unclassified, f"classify these info keys: {unclassified}"


def test_the_observation_is_only_camera_and_proprioception():
    aimed = BallLaunch(position_std=(0, 0, 0), velocity_spread=(0, 0, 0))
    env = DodgeBallEnv(1, launch=aimed)
    observation, _ = env.reset(seed=0)
    assert set(observation) == {"image", "state"}
    assert observation["state"].shape == (len(STATE_LABELS),)
    hit_seen = False
    for _ in range(200):
        observation, _, terminated, truncated, info = env.step(2)
        assert set(observation) == {"image", "state"}
        hit_seen |= bool(np.any(info["hit_balls"]))
        if terminated or truncated:
            break
    assert hit_seen  # contacts happened, and still only image + state were observed
