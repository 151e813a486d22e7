"""Small safe datasets and models shared by the perception tests (seconds, not minutes)."""

from __future__ import annotations

import pytest
import torch

from robopain.data.transitions import CollectConfig, collect_transitions
from robopain.perception.dynamics import ModelSpec, TrainConfig, train_model

#: 80 safe episodes of 240 steps: enough for every split to hold whole episodes.
SMALL_COLLECT = CollectConfig(transitions=19_200, num_envs=4, seed=3)
#: Overrides that make the detect stage run in seconds.
TINY_DETECT = [
    "collect.transitions=19200",
    "models.train.epochs=2",
    "noise.epochs=2",
    "passes=16",
    "evaluate.simulations=6",
]


@pytest.fixture(scope="session")
def safe_data(tmp_path_factory):
    return collect_transitions(SMALL_COLLECT, tmp_path_factory.mktemp("safe") / "safe.h5")


@pytest.fixture(scope="session")
def trained(safe_data):
    spec = ModelSpec((32, 24, 16, 12, 12), "tanh", 0.3)
    return train_model(
        spec, safe_data.splits["train"], safe_data.splits["validation"], safe_data.num_actions, TrainConfig(epochs=3)
    )


def same_weights(a, b) -> bool:
    """Whether two modules hold identical parameters and buffers."""
    x, y = a.state_dict(), b.state_dict()
    return x.keys() == y.keys() and all(torch.equal(x[k], y[k]) for k in x)
