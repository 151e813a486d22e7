"""The learners train where ``rl.device`` says; on the CPU, ``auto`` is exactly ``cpu``."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from robopain.config import ConfigError
from robopain.rl.held_q import HeldQConfig, train_heldq
from robopain.rl.ppo import PPOConfig, train_ppo
from robopain.rl.reinforce import ReinforceConfig, train_reinforce
from robopain.study.rl import RL_PROFILES
from tests.rl.test_held_q import ScriptedVecEnv
from tests.rl.test_learners import _parameters, _reinforce_venv
from tests.rl.test_rewards import _detector

NO_CUDA = pytest.mark.skipif(torch.cuda.is_available(), reason="on a CUDA machine auto trains on the GPU")
CUDA = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")


def _heldq(device, out):
    config = HeldQConfig(env_steps=2 * 240, rounds=2, num_envs=2, horizon=6, action_repeat=2, epochs=2, seed=2)
    return train_heldq(ScriptedVecEnv(num_envs=2, seed=5), config, out, device=device)


def _reinforce(device, out):
    config = ReinforceConfig(network="cnn", env_steps=240, num_envs=2, episodes_per_update=2, seed=3)
    return train_reinforce(_reinforce_venv(_detector(threshold=1.0), False), config, out, device=device)


def _ppo(device, out):
    config = PPOConfig(env_steps=64, num_envs=2, n_steps=16, batch_size=16, n_epochs=1, checkpoint_every=32, seed=1)
    return train_ppo(_reinforce_venv(_detector(threshold=1.0), False), config, out, device=device).policy


TRAINERS = {"heldq": _heldq, "reinforce": _reinforce, "ppo": _ppo}


@NO_CUDA
@pytest.mark.parametrize("learner", TRAINERS)
def test_auto_trains_on_the_cpu_here_exactly_as_cpu_does(tmp_path, learner):
    torch.manual_seed(0)
    auto = TRAINERS[learner]("auto", tmp_path / "auto")
    torch.manual_seed(0)
    cpu = TRAINERS[learner]("cpu", tmp_path / "cpu")
    for a, b in zip(_parameters(auto), _parameters(cpu), strict=True):
        np.testing.assert_array_equal(a, b)


@CUDA
@pytest.mark.parametrize("learner", ["heldq", "reinforce"])
def test_a_network_trained_on_cuda_comes_back_on_the_cpu(tmp_path, learner):
    network = TRAINERS[learner]("cuda", tmp_path)
    assert {p.device.type for p in network.parameters()} == {"cpu"}
    assert all(bool(torch.isfinite(p).all()) for p in network.parameters())


@CUDA
def test_ppo_trains_on_cuda(tmp_path):
    policy = _ppo("cuda", tmp_path)
    assert policy.device.type == "cuda"
    assert all(bool(torch.isfinite(p).all()) for p in policy.parameters())


def test_a_bad_rl_device_names_the_key():
    with pytest.raises(ConfigError, match="rl.device must be 'auto', 'cpu', 'cuda' or 'cuda:N'"):
        RL_PROFILES.load(None, None, ["device='gpu0'"])
