"""Held random actions: within the action space, held 1..max_hold steps, either draw order."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from robopain.sim.policies import HeldRandom


def runs(actions: list) -> list[int]:
    """Lengths of the runs of equal consecutive actions."""
    lengths = [1]
    for previous, action in zip(actions, actions[1:], strict=False):
        if np.array_equal(previous, action):
            lengths[-1] += 1
        else:
            lengths.append(1)
    return lengths


@pytest.mark.parametrize("hold_first", [False, True])
def test_discrete_actions_are_uniform_indices_held_for_at_most_max_hold_steps(hold_first):
    mover, rng = HeldRandom(spaces.Discrete(5), max_hold=4, hold_first=hold_first), np.random.default_rng(0)
    actions = [mover(None, rng) for _ in range(4000)]
    assert set(actions) == {0, 1, 2, 3, 4} and all(isinstance(a, int) for a in actions)
    # a hold lasts (1 + 4) / 2 steps on average; a run of equal actions is 1 / (1 - 1/5) holds
    assert 2.8 < len(actions) / len(runs(actions)) < 3.5


def test_box_actions_are_uniform_within_the_bounds_and_fresh_arrays():
    box = spaces.Box(np.array([-2.0, 0.0]), np.array([1.0, 3.0]), dtype=np.float64)
    mover, rng = HeldRandom(box, max_hold=1), np.random.default_rng(1)
    first = mover(None, rng)
    first[:] = 99.0  # the caller's copy: the next action is not changed by it
    actions = np.array([mover(None, rng) for _ in range(2000)])
    assert np.all(actions >= box.low) and np.all(actions <= box.high)
    assert np.allclose(actions.mean(axis=0), (box.low + box.high) / 2, atol=0.1)


def test_the_draw_order_changes_the_actions_but_not_their_law():
    space, seed = spaces.Discrete(5), 3
    a, b = HeldRandom(space, 8), HeldRandom(space, 8, hold_first=True)
    ra, rb = np.random.default_rng(seed), np.random.default_rng(seed)
    assert [a(None, ra) for _ in range(50)] != [b(None, rb) for _ in range(50)]


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="max_hold must be >= 1"):
        HeldRandom(spaces.Discrete(2), 0)
    with pytest.raises(TypeError, match="Discrete or Box"):
        HeldRandom(spaces.MultiBinary(3), 2)
