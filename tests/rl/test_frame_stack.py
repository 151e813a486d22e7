"""Frame stacks further apart in time: what they hold, in training envs and graded agents, and held-action Q on them."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from robopain.rl.evaluation import EvaluationConfig, evaluate_agent
from robopain.rl.frame_stack import FrameStacker, VecFrameStacker
from robopain.rl.held_q import HeldQAgent, HeldQConfig, read_samples, train_heldq
from robopain.rl.observations import PolicyView
from robopain.rl.tasks import make_policy_env
from robopain.study.rl import RLConfig, load_agent
from tests.rl.test_held_q import ScriptedVecEnv
from tests.rl.test_learners import BODY, ONE_BALL, _reinforce_venv, trained_blind_to_ground_truth
from tests.rl.test_rewards import _detector

SIZE = 4


def _episodes(lengths: list[int], seed: int = 0) -> list[np.ndarray]:
    """Per episode, its raw camera frames ``uint8 (length, H, W, 3)``, each step's distinct."""
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, size=(length, SIZE, SIZE, 3), dtype=np.uint8) for length in lengths]


def _policy_frames(episodes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The policy observations' frames ``(T, 6, H, W)`` of the episodes played one after another
    (through :class:`PolicyView`), and the episode starts ``(T,)``."""
    view, frames, starts = PolicyView(5), [], []
    for episode in episodes:
        view.reset()
        for step, image in enumerate(episode):
            frames.append(view.observe({"image": image, "state": np.zeros(1)}, None if step == 0 else 0)["frames"])
            starts.append(step == 0)
    return np.stack(frames), np.array(starts)


def _channels_first(image: np.ndarray) -> np.ndarray:
    return np.transpose(image, (2, 0, 1))


def test_a_stack_of_two_frames_one_step_apart_is_the_policy_observations_own():
    frames, starts = _policy_frames(_episodes([5, 3, 4]))
    stacker = FrameStacker(2, 1)
    for t in range(len(frames)):
        np.testing.assert_array_equal(stacker(frames[t][None], starts[t][None])[0], frames[t])


def test_a_stack_holds_frames_stride_steps_apart_oldest_first_and_the_first_frame_before_the_episode():
    episodes = _episodes([7, 4])
    frames, starts = _policy_frames(episodes)
    stacker = FrameStacker(3, 2)
    flat = [(e, t) for e, episode in enumerate(episodes) for t in range(len(episode))]
    for (episode, step), observed, start in zip(flat, frames, starts, strict=True):
        stacked = stacker(observed[None], start[None])[0]
        assert stacked.shape == (9, SIZE, SIZE)
        expected = [_channels_first(episodes[episode][max(step - k * 2, 0)]) for k in (2, 1, 0)]
        np.testing.assert_array_equal(stacked, np.concatenate(expected))


def test_each_env_of_a_batch_starts_its_own_stack_anew():
    stacker = FrameStacker(2, 2)
    ones, twos, threes = (np.full((2, 6, SIZE, SIZE), v, dtype=np.uint8) for v in (1, 2, 3))
    stacker(ones, np.array([True, True]))
    stacker(twos, np.array([False, False]))
    stacked = stacker(threes, np.array([False, True]))  # env 1's episode starts here
    assert stacked[0, :3].max() == 1 and stacked[0, 3:].min() == 3  # two steps back: the first frame
    assert stacked[1].min() == stacked[1].max() == 3


def test_bad_stacks_and_a_batch_changing_mid_episode_are_refused():
    for count, stride in ((0, 1), (2, 0), (2.5, 1), (True, 1)):
        with pytest.raises(ValueError, match="whole number >= 1"):
            FrameStacker(count, stride)
    with pytest.raises(ValueError, match="frame_stack"):
        HeldQConfig(frame_stack=0)
    stacker = FrameStacker(2, 1)
    stacker(np.zeros((2, 6, SIZE, SIZE), np.uint8), np.array([True, True]))
    with pytest.raises(ValueError, match="changed size"):
        stacker(np.zeros((3, 6, SIZE, SIZE), np.uint8), np.array([True, False, True]))
    stacker(np.zeros((3, 6, SIZE, SIZE), np.uint8), np.ones(3, dtype=bool))  # a new batch, all starting


def test_a_vector_env_restacks_its_frames_and_starts_an_ended_episodes_stack_anew():
    venv = VecFrameStacker(ScriptedVecEnv(num_envs=2, length=3), count=3, stride=1)
    assert venv.observation_space["frames"].shape == (9, 8, 8)
    first = venv.reset()
    assert first["frames"].shape == (2, 9, 8, 8) and venv.observation_space.contains(
        {k: v[0] for k, v in first.items()}
    )
    for _ in range(3):  # the third step ends every episode: the next observation starts one
        observations, _, dones, _ = venv.step(np.array([2, 2]))
    assert dones.all()
    for env in range(2):
        current = observations["frames"][env, -3:]
        np.testing.assert_array_equal(observations["frames"][env], np.concatenate([current] * 3))


def test_heldq_trains_on_a_stack_of_frames_without_ground_truth_and_grades_and_reloads_with_it(tmp_path):
    config = HeldQConfig(env_steps=2 * 240, rounds=2, num_envs=2, horizon=8, action_repeat=2, epochs=1, seed=1,
                         frame_stack=3, frame_stride=2)  # fmt: skip
    network = trained_blind_to_ground_truth(train_heldq, config, _detector(threshold=1.0), tmp_path)
    assert network.encoder[0].in_channels == 9
    samples = read_samples(tmp_path / "plain" / "samples.npz")
    assert samples["frames"].shape[1:] == (9, 16, 16)
    agent = load_agent("heldq_cnn", tmp_path / "plain" / "checkpoint.pt", RLConfig(task=ONE_BALL), BODY)
    assert isinstance(agent, HeldQAgent) and agent.frames_read_next()  # a stack reads every frame
    graded = evaluate_agent(
        agent, lambda camera: make_policy_env(ONE_BALL, BODY, camera), EvaluationConfig(seeds=1, simulations=2)
    )
    again = evaluate_agent(
        HeldQAgent(network, "heldq_cnn", config),
        lambda camera: make_policy_env(ONE_BALL, BODY, camera),
        EvaluationConfig(seeds=1, simulations=2),
    )
    np.testing.assert_array_equal(graded.hits, again.hits)
    with pytest.raises(ValueError, match="other settings"):  # a stack is a setting of the run
        train_heldq(
            _reinforce_venv(_detector(threshold=1.0), False), replace(config, frame_stack=2), tmp_path / "plain"
        )
