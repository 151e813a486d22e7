"""The Rotating Bar's task objects and its self-checking config."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robopain.sim.reach_tasks import FixedTarget, MovingTarget, NoTask, TargetSequence, make_reach_task
from robopain.sim.rotating_bar_config import RotatingBarConfig

TWO_ARMS = RotatingBarConfig(num_arms=2, camera_observation=False).workspace


def test_a_fixed_target_is_mirrored_for_the_second_arm_and_stays_put():
    task = FixedTarget((0.4, 0.2, 0.3))
    targets = task.draw(TWO_ARMS, np.random.default_rng(0))
    assert targets.shape == (2, 1, 3)
    np.testing.assert_allclose(targets[:, 0], [[0.4, -0.1, 0.3], [0.4, 0.1, 0.3]])
    np.testing.assert_array_equal(task.current(targets[:, 0], np.zeros(2), time=5.0), targets[:, 0])
    assert task.rewarded and not task.moves and task.num_targets == 1


def test_a_moving_target_circles_its_centre_at_its_speed():
    task = MovingTarget((0.4, 0.2, 0.3), orbit_radius=0.1, orbit_speed=0.5)
    centre = task.draw(TWO_ARMS, np.random.default_rng(0))[:, 0]
    phase = np.array([0.0, math.pi / 2])
    later = task.current(centre, phase, time=math.pi)  # a quarter turn further
    np.testing.assert_allclose(np.linalg.norm(later - centre, axis=1), 0.1)
    np.testing.assert_allclose(later[0] - centre[0], [0.0, 0.1, 0.0], atol=1e-12)
    assert task.moves and centre.shape == (2, 3)


def test_sequence_targets_lie_in_the_bars_sweep_in_front_of_each_arm():
    config = RotatingBarConfig(task="sequence", num_targets=5, camera_observation=False)
    targets = TargetSequence(5).draw(config.workspace, np.random.default_rng(3))
    assert targets.shape == (1, 5, 3)
    offsets = targets[0, :, :2] - np.asarray(config.bar_pivot)
    assert np.all(np.linalg.norm(offsets, axis=1) <= 0.9 * config.bar_length / 2)
    assert np.all(np.abs(targets[0, :, 2] - config.bar_height) <= 0.05) and np.all(targets[0, :, 0] > 0.15)


def test_no_task_hides_its_target_and_rewards_nothing():
    targets = NoTask().draw(TWO_ARMS, np.random.default_rng(0))
    assert np.all(targets[..., 2] == -1.0) and not NoTask.rewarded


def test_the_config_names_a_bad_setting_and_knows_its_task():
    assert isinstance(RotatingBarConfig().reach_task, FixedTarget)
    assert make_reach_task("sequence", (0.45, 0.2, 0.3), 4, 0.1, 0.6) == TargetSequence(4)
    assert RotatingBarConfig(image_size=32).image_size == (32, 32)
    with pytest.raises(ValueError, match="task must be one of"):
        RotatingBarConfig(task="juggle")
    with pytest.raises(ValueError, match="pedestal"):
        RotatingBarConfig(bar_pivot=(0.2, 0.0))
    RotatingBarConfig(bar=False, bar_pivot=(0.2, 0.0))  # no bar, nothing to collide with
    with pytest.raises(ValueError, match="joint_noise must be >= 0"):
        RotatingBarConfig(joint_noise=-0.1)
    with pytest.raises(TypeError, match="bar_speed"):
        RotatingBarConfig(bar_speed=2.0)
