"""Fear shaping: the anticipator's P(hit soon) as a potential, one recurrent state per env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv

from robopain.anticipate.anticipator import AnticipatorSpec, CollisionAnticipator, StreamingAnticipator
from robopain.rl.fear import FearConfig, VecFear, load_fear_anticipator
from robopain.rl.oracle import OracleConfig

SIZE = 8


class _Frames(gym.Env):
    """Random frames in PolicyObservation's layout, a constant reward of 1, random episode
    lengths (ended by termination or a time limit), and an ``info`` free of ground truth."""

    def __init__(self, seed: int) -> None:
        self.observation_space = spaces.Dict({"frames": spaces.Box(0, 255, (6, SIZE, SIZE), np.uint8)})
        self.action_space = spaces.Discrete(2)
        self.rng = np.random.default_rng(seed)
        self.shown: list[np.ndarray] = []  # every frame of every episode, in order

    def _observe(self):
        frame = self.rng.integers(0, 256, (SIZE, SIZE, 3), dtype=np.uint8)
        self.shown.append(frame)
        stacked = np.moveaxis(frame, -1, 0)
        return {"frames": np.concatenate((stacked, stacked))}

    def reset(self, *, seed=None, options=None):
        self.length, self.t = int(self.rng.integers(2, 7)), 0
        self.truncates = bool(self.rng.integers(2))
        return self._observe(), {}

    def step(self, action):
        self.t += 1
        done = self.t >= self.length
        return self._observe(), 1.0, done and not self.truncates, done and self.truncates, {}


def _model() -> CollisionAnticipator:
    torch.manual_seed(0)
    return CollisionAnticipator(AnticipatorSpec(channels=(2, 2, 2), image_size=SIZE), "stateful").eval()


def _run(config: FearConfig, gamma: float, steps: int = 40):
    envs = [_Frames(seed) for seed in range(3)]
    venv = VecFear(DummyVecEnv([lambda e=e: e for e in envs]), _model(), config, gamma)
    venv.reset()
    rewards, dones, infos = [], [], []
    for _ in range(steps):
        _, reward, done, info = venv.step(np.zeros(3, dtype=np.int64))
        rewards.append(reward)
        dones.append(done)
        infos.append(info)
    return envs, np.array(rewards), np.array(dones), infos


def _stream_fears(model: CollisionAnticipator, env: _Frames, lengths: list[int]) -> list[np.ndarray]:
    """Each episode's fears from a fresh single-stream anticipator (frames 0..T)."""
    stream, out, start = StreamingAnticipator(model), [], 0
    for length in lengths:
        stream.reset()
        out.append(np.array([stream.step(f) for f in env.shown[start : start + length + 1]]))
        start += length + 1
    return out


def test_each_envs_fear_is_a_fresh_stream_per_episode_and_the_potential_telescopes():
    weight, gamma = 3.0, 0.9
    envs, rewards, dones, infos = _run(FearConfig(anticipator="unused.pt", weight=weight), gamma)
    model = _model()
    for i, env in enumerate(envs):
        ends = np.flatnonzero(dones[:, i])
        assert len(ends) >= 3
        lengths = np.diff(np.r_[-1, ends]).tolist()
        for episode, (start, length) in enumerate(zip(np.r_[0, ends[:-1] + 1], lengths, strict=True)):
            fears = _stream_fears(model, env, lengths)[episode]  # P_0 .. P_T of that episode
            logged = np.array([infos[t][i]["fear"] for t in range(start, start + length)])
            np.testing.assert_allclose(logged, fears[1:], atol=1e-5)
            potential = -weight * fears
            truncated = infos[start + length - 1][i]["TimeLimit.truncated"]
            if not truncated:
                potential[-1] = 0.0  # a terminal state's potential
            expected = 1.0 + gamma * potential[1:] - potential[:-1]
            np.testing.assert_allclose(rewards[start : start + length, i], expected, atol=1e-4)


def test_the_penalty_form_charges_the_fear_of_every_step():
    envs, rewards, _, infos = _run(FearConfig(anticipator="unused.pt", weight=2.0, form="penalty"), 0.99)
    fears = np.array([[info["fear"] for info in step] for step in infos])
    np.testing.assert_allclose(rewards, 1.0 - 2.0 * fears, atol=1e-5)


def test_bad_fear_settings_and_anticipators_are_refused(tmp_path):
    with pytest.raises(ValueError, match="fear.weight"):
        FearConfig(weight=0.0)
    with pytest.raises(ValueError, match="fear.form"):
        FearConfig(form="dread")
    assert not FearConfig().enabled
    with pytest.raises(FileNotFoundError, match="robopain anticipate run"):
        load_fear_anticipator(FearConfig(anticipator=str(tmp_path / "missing.pt")), 64)
    from robopain.anticipate.anticipator import save_anticipator

    window = save_anticipator(CollisionAnticipator(AnticipatorSpec(image_size=SIZE), "window"), tmp_path / "w.pt")
    with pytest.raises(ValueError, match="stateful"):
        load_fear_anticipator(FearConfig(anticipator=str(window)), SIZE)
    stateful = save_anticipator(_model(), tmp_path / "s.pt")
    with pytest.raises(ValueError, match="64x64"):
        load_fear_anticipator(FearConfig(anticipator=str(stateful)), 64)
    blind = DummyVecEnv([lambda: gym.make("CartPole-v1")])
    with pytest.raises(ValueError, match="camera frames"):
        VecFear(blind, _model(), FearConfig(anticipator="unused.pt"), 0.99)


@pytest.mark.parametrize("task", ["thesis", "tracking"])
def test_each_fear_profile_records_videos_of_the_task_it_is_named_for(task):
    from robopain.rl.tasks import TASK_LAUNCHES, TaskConfig
    from robopain.study.anticipate import ANTICIPATE_PROFILES

    config = ANTICIPATE_PROFILES.load(f"fear-{task}", None, [])
    for videos in (config.videos, config.moving_videos):
        assert videos.launch == TASK_LAUNCHES[task]
        assert videos.num_balls == TaskConfig().num_balls and videos.policy == "random"
    assert config.modes == ("stateful",) and config.train.horizon is not None


def test_the_rl_stage_shapes_a_seeing_learner_by_fear_grades_it_blindfolded_and_films_it(tmp_path):
    import json

    from robopain.anticipate.anticipator import save_anticipator
    from robopain.rl.evaluation import EvaluationConfig
    from robopain.rl.ppo import PPOConfig
    from robopain.study.rl import RLConfig, run_rl
    from tests.rl.test_blind import TINY_PPO
    from tests.rl.test_learners import ONE_BALL
    from tests.rl.test_rewards import _detector

    detector = _detector(threshold=1.0).save(tmp_path / "detector.pt")
    torch.manual_seed(0)
    spec = AnticipatorSpec(channels=(2, 2, 2), image_size=ONE_BALL.image_size)
    anticipator = save_anticipator(CollisionAnticipator(spec, "stateful"), tmp_path / "fear.pt")
    config = RLConfig(
        task=ONE_BALL,
        learners=("ppo_cnn", "ppo_blind"),
        fear=FearConfig(anticipator=str(anticipator)),
        ppo=PPOConfig(**TINY_PPO),
        evaluation=EvaluationConfig(seeds=1, simulations=2, num_envs=2),
        baselines=("4",),
        oracle=True,
        oracle_config=OracleConfig(horizon=8, replan_every=8, switch_steps=(2, 4)),
        blindfold=True,
        video_episodes=1,
    )
    result = run_rl(config, detector, tmp_path / "rl")
    learners = tmp_path / "rl" / "learners"
    assert (
        json.loads((learners / "ppo_cnn" / "learner.json").read_text())["fear"]["sha256"] == config.fear.fingerprint()
    )
    assert "fear" not in json.loads((learners / "ppo_blind" / "learner.json").read_text())  # it sees no frames
    assert set(result.evaluations) == {"4", "ppo_cnn", "ppo_blind", "ppo_cnn_blindfolded", "oracle"}
    best = min(("ppo_cnn", "ppo_blind"), key=lambda n: result.evaluations[n].hits.mean())
    assert result.summary["videos"] == {best: f"videos/{best}.mp4", "oracle": "videos/oracle.mp4"}
    assert all((tmp_path / "rl" / path).stat().st_size > 0 for path in result.summary["videos"].values())
