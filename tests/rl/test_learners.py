"""Policy observations, the four networks, the batched pain reward, and both learners."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from robopain.bodies import DodgeBallBody
from robopain.detect.detector import DetectorSettings, PerturbationDetector
from robopain.detect.dynamics import DynamicsModel, ModelSpec
from robopain.detect.noise import NoiseModel, ResidualCorrelation
from robopain.rl.logs import read_progress
from robopain.rl.networks import NETWORKS, encode, frame_encoder, make_network
from robopain.rl.observations import PolicyObservation
from robopain.rl.ppo import PPOConfig, ppo_finished, train_ppo
from robopain.rl.reinforce import NetworkAgent, ReinforceConfig, reinforce_finished, train_reinforce
from robopain.rl.rewards import IntrinsicReward, IntrinsicRewardConfig, VecIntrinsicReward
from robopain.rl.sb3_runs import SB3Agent
from robopain.rl.tasks import TaskConfig, make_policy_vec_env
from robopain.study.rl import RLConfig, load_agent
from tests.detect.test_ground_truth_boundary import WithoutGroundTruth
from tests.rl.test_rewards import _detector

TASK = TaskConfig(task="tracking", image_size=16)
ONE_BALL = TaskConfig(task="thesis", num_balls=1, image_size=16)  # short episodes: quick tests
BODY = DodgeBallBody()


def test_policy_observation_stacks_the_previous_and_current_frame_and_the_last_action():
    env = PolicyObservation(TASK.make_env(BODY))
    first, _ = env.reset(seed=0)
    assert env.observation_space.contains(first)
    np.testing.assert_array_equal(first["frames"][:3], first["frames"][3:])
    assert not first["last_action"].any()
    second, *_ = env.step(4)
    np.testing.assert_array_equal(second["frames"][:3], first["frames"][3:])
    assert second["last_action"].tolist() == [0, 0, 0, 0, 1]
    with pytest.raises(ValueError, match="camera"):
        PolicyObservation(TASK.make_env(BODY, camera=False))


def test_envs_in_worker_processes_give_the_same_observations():
    runs = {}
    for mode in ("sync", "async"):
        venv = make_policy_vec_env(ONE_BALL, BODY, 2, 7, mode)
        observations = venv.reset()
        for _ in range(4):
            observations, *_ = venv.step(np.array([0, 4]))
        runs[mode] = observations
        venv.close()
    for key in runs["sync"]:
        np.testing.assert_array_equal(runs["sync"][key], runs["async"][key])
    with pytest.raises(ValueError, match="vectorization"):
        make_policy_vec_env(ONE_BALL, BODY, 1, 0, "threads")


@pytest.mark.parametrize("name", NETWORKS)
def test_networks_give_action_logits_and_recurrent_ones_forget_at_a_reset(name):
    torch.manual_seed(0)
    net = make_network(name, (6, 16, 16), 15)
    obs = {
        "frames": torch.randint(0, 255, (6, 2, 6, 16, 16), dtype=torch.uint8),
        "state": torch.randn(6, 2, 15),
        "last_action": torch.zeros(6, 2, 5),
    }
    resets = torch.zeros(6, 2)
    resets[0] = 1
    resets[3, 0] = 1  # env 0 starts a new episode at step 3
    logits, _ = net(obs, None, resets)
    assert logits.shape == (6, 2, 5)
    tail = {k: v[3:, :1] for k, v in obs.items()}
    fresh, _ = net(tail, None, torch.tensor([[1.0], [0.0], [0.0]]))
    torch.testing.assert_close(logits[3:, :1], fresh)
    with pytest.raises(ValueError, match="unknown policy network"):
        make_network("transformer", (6, 16, 16), 15)


def test_the_frame_encoder_gives_the_features_of_each_frame_whatever_the_leading_axes():
    """``encode`` runs the CNN on channels-last copies; each frame's features are the plain
    (NCHW) forward pass of that frame alone, in order."""
    torch.manual_seed(0)
    encoder, width = frame_encoder((6, 16, 16), (4, 8, 8))
    frames = torch.rand(3, 2, 6, 16, 16)
    features = encode(encoder, frames)
    assert features.shape == (3, 2, width)
    for t, e in np.ndindex(3, 2):
        torch.testing.assert_close(features[t, e], encoder(frames[t, e : e + 1].contiguous()).flatten())


def _deterministic_detector(threshold: float) -> PerturbationDetector:
    torch.manual_seed(0)
    models = [DynamicsModel(15, 5, ModelSpec((16, 16, 16, 16, 16), "tanh", 0.0)) for _ in range(2)]
    detector = PerturbationDetector.from_models(models, DetectorSettings("thesis"))  # an ensemble: no sampling
    detector.set_threshold(threshold)
    return detector


def _windowed_detector() -> PerturbationDetector:
    """A normalised-score detector that scores the residuals of the last three steps together,
    smoothed: a running score with memory of both kinds."""
    detector = _deterministic_detector(threshold=1.0)
    detector.settings = DetectorSettings(smoothing=0.5)
    model = detector.belief.models()[0]
    detector.noise_model = NoiseModel(model.state_size, model.feature_size).eval()
    generator = torch.Generator().manual_seed(0)
    factors = [torch.randn(15 * n, 15 * n, generator=generator, dtype=torch.float64) for n in (1, 2, 3)]
    detector.correlation = ResidualCorrelation(tuple(range(15)), [f @ f.T / len(f) for f in factors])
    return detector


@pytest.mark.parametrize("windowed", [False, True])
def test_the_batched_pain_reward_equals_the_per_env_wrapper_across_episode_ends(windowed):
    task = TaskConfig(task="thesis", num_balls=1, image_size=16)
    detector = _windowed_detector() if windowed else _deterministic_detector(threshold=6.0)
    actions = [[0, 4], [4, 0], [2, 2], [1, 3]] * 60  # 240 steps: every 1-ball episode ends at least once

    def per_env() -> list[list[float]]:
        out, scores = [], []
        for i in range(2):
            env = IntrinsicReward(task.make_env(BODY, camera=False), detector)
            env.reset(seed=10 + i)
            rewards = []
            for step in actions:
                _, reward, terminated, truncated, info = env.step(step[i])
                rewards.append(reward)
                scores.append(info["pain_score"])
                if terminated or truncated:
                    env.reset()
            out.append(rewards)
        if windowed and detector.threshold == 1.0:  # about the median score of this untrained model
            detector.set_threshold(float(np.median(scores)))
            return per_env()
        return out

    single = per_env()
    venv = VecIntrinsicReward(DummyVecEnv([lambda: PolicyObservation(task.make_env(BODY)) for _ in range(2)]), detector)
    venv.seed(10)
    venv.reset()
    batched, ends = [], 0
    for step in actions:
        _, rewards, dones, _ = venv.step(np.array(step))
        batched.append(rewards)
        ends += int(dones.sum())
    assert ends >= 2
    np.testing.assert_allclose(np.array(batched), np.array(single).T, rtol=1e-5)
    assert (np.array(batched) < 0).any() and (np.array(batched) == 0).any()


def _reinforce_venv(detector, strip_ground_truth: bool, camera: bool = True):
    def make():
        env = ONE_BALL.make_env(BODY, camera)
        return PolicyObservation(WithoutGroundTruth(env) if strip_ground_truth else env, frames=camera)

    venv = DummyVecEnv([make, make])
    return VecIntrinsicReward(venv, detector)


def _parameters(module) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in module.parameters()]


def trained_blind_to_ground_truth(train, config, detector, out_dir):
    """``train(venv, config, dir)`` on the pain reward twice, once on envs whose ``info`` has
    no ground-truth keys; asserts the two networks are bit-identical and returns the first."""
    torch.manual_seed(0)
    plain = train(_reinforce_venv(detector, False), config, out_dir / "plain")
    torch.manual_seed(0)
    stripped = train(_reinforce_venv(detector, True), config, out_dir / "stripped")
    for a, b in zip(_parameters(plain), _parameters(stripped), strict=True):
        np.testing.assert_array_equal(a, b)
    return plain


def test_reinforce_trains_resumes_and_never_reads_ground_truth(tmp_path):
    detector = _detector(threshold=1.0)
    config = ReinforceConfig(network="convirnn", env_steps=480, num_envs=2, episodes_per_update=2, seed=3)
    plain = trained_blind_to_ground_truth(train_reinforce, config, detector, tmp_path)
    logged = read_progress(tmp_path / "plain")
    assert len(logged["time/env_steps"]) >= 2 and np.isfinite(logged["train/loss"]).all()
    assert reinforce_finished(config, tmp_path / "plain")
    resumed = train_reinforce(_reinforce_venv(detector, False), config, tmp_path / "plain")  # finished: no update
    for a, b in zip(_parameters(plain), _parameters(resumed), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="other settings"):
        train_reinforce(
            _reinforce_venv(detector, False), ReinforceConfig(env_steps=960, num_envs=2), tmp_path / "plain"
        )
    agent = NetworkAgent(resumed, "reinforce_convirnn")
    venv = make_policy_vec_env(TASK, BODY, 2, 0)
    actions = agent.act(venv.reset(), np.ones(2, dtype=bool))
    assert actions.shape == (2,) and set(actions) <= set(range(5))


def test_an_interrupted_reinforce_run_resumes_from_its_checkpoint_and_keeps_both_logs(tmp_path):
    detector = _detector(threshold=1.0)
    config = ReinforceConfig(network="cnn", env_steps=960, num_envs=2, episodes_per_update=2, seed=3)

    def interrupt(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_reinforce(_reinforce_venv(detector, False), config, tmp_path, progress=interrupt)
    assert not reinforce_finished(config, tmp_path)
    train_reinforce(_reinforce_venv(detector, False), config, tmp_path)
    assert reinforce_finished(config, tmp_path)
    steps = read_progress(tmp_path)["time/env_steps"]
    assert len(list((tmp_path / "logs").glob("session_*"))) == 2
    assert len(steps) >= 2 and np.all(np.diff(steps) > 0)  # the second session goes on counting
    agent = load_agent("saved", tmp_path / "checkpoint.pt", RLConfig(task=ONE_BALL), BODY)  # as rl evaluate does
    venv = make_policy_vec_env(ONE_BALL, BODY, 2, 0)
    assert agent.act(venv.reset(), np.ones(2, dtype=bool)).shape == (2,)
    with pytest.raises(FileNotFoundError, match="no saved policy"):
        load_agent("missing", tmp_path / "nothing.zip", RLConfig(), BODY)


def test_a_resumed_reinforce_run_continues_the_pain_warm_up(tmp_path):
    detector = _detector(threshold=1.0)
    config = ReinforceConfig(network="cnn", env_steps=480, num_envs=2, episodes_per_update=2, seed=3)
    warming = IntrinsicRewardConfig(warmup_steps=10_000)
    train_reinforce(VecIntrinsicReward(_reinforce_venv(detector, False).venv, detector, warming), config, tmp_path)
    resumed = VecIntrinsicReward(_reinforce_venv(detector, False).venv, detector, warming)
    train_reinforce(resumed, config, tmp_path)  # finished: loaded, its clock set to the steps trained
    trained = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["counters"]["env_steps"]
    assert resumed.env_steps == trained >= config.env_steps


def test_ppo_trains_on_the_pain_reward_without_ground_truth_and_checkpoints(tmp_path):
    detector = _detector(threshold=1.0)
    config = PPOConfig(env_steps=64, num_envs=2, n_steps=16, batch_size=16, n_epochs=1, checkpoint_every=32, seed=1)
    plain = train_ppo(_reinforce_venv(detector, False), config, tmp_path / "plain")
    stripped = train_ppo(_reinforce_venv(detector, True), config, tmp_path / "stripped")
    for a, b in zip(_parameters(plain.policy), _parameters(stripped.policy), strict=True):
        np.testing.assert_array_equal(a, b)
    assert ppo_finished(config, tmp_path / "plain")
    assert list((tmp_path / "plain" / "checkpoints").glob("model_*_steps.zip"))
    assert len(read_progress(tmp_path / "plain")["time/total_timesteps"]) == 2
    longer = PPOConfig(**{**config.__dict__, "env_steps": 96})
    with pytest.raises(ValueError, match="other settings"):
        train_ppo(_reinforce_venv(detector, False), longer, tmp_path / "plain")
    agent = SB3Agent(plain, "ppo_cnn")
    venv = make_policy_vec_env(TASK, BODY, 2, 0)
    assert agent.act(venv.reset(), np.ones(2, dtype=bool)).shape == (2,)


def test_ppo_shaped_by_fear_never_reads_ground_truth(tmp_path):
    from robopain.anticipate.anticipator import AnticipatorSpec, CollisionAnticipator
    from robopain.rl.fear import FearConfig, VecFear

    detector = _detector(threshold=1.0)
    torch.manual_seed(0)
    anticipator = CollisionAnticipator(AnticipatorSpec(channels=(2, 2, 2), image_size=ONE_BALL.image_size), "stateful")
    config = PPOConfig(env_steps=64, num_envs=2, n_steps=16, batch_size=16, n_epochs=1, checkpoint_every=64, seed=1)
    trained = [
        train_ppo(
            VecFear(_reinforce_venv(detector, strip), anticipator, FearConfig("x.pt"), 0.99),
            config,
            tmp_path / f"{strip}",
        )
        for strip in (False, True)
    ]
    for a, b in zip(*(_parameters(model.policy) for model in trained), strict=True):
        np.testing.assert_array_equal(a, b)
    assert np.isfinite(read_progress(tmp_path / "False")["rollout/fear_mean"]).all()


def test_a_killed_sessions_steps_that_the_resumed_session_trains_again_are_dropped(tmp_path):
    for number, steps in ((0, [100, 200, 300]), (1, [250, 350])):  # killed at 300, resumed from 200
        session = tmp_path / "logs" / f"session_{number}"
        session.mkdir(parents=True)
        rows = "".join(f"{step},{-step}\n" for step in steps)
        (session / "progress.csv").write_text("time/total_timesteps,rollout/ep_rew_mean\n" + rows)
    logged = read_progress(tmp_path)
    assert logged["time/total_timesteps"].tolist() == [100, 200, 250, 350]
    assert logged["rollout/ep_rew_mean"].tolist() == [-100, -200, -250, -350]
