"""Held-action Q: its samples' labels, that it learns what it sees, resumption, and the ground-truth boundary."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from robopain.bodies import DodgeBallBody
from robopain.config import as_json_data
from robopain.rl import evaluation
from robopain.rl.agents import BlindfoldedAgent
from robopain.rl.evaluation import EvaluationConfig, evaluate_agent
from robopain.rl.fear import FearConfig
from robopain.rl.held_q import (
    SAMPLE_KEYS,
    HeldQAgent,
    HeldQConfig,
    _Collector,
    fitted_samples,
    greedy_actions,
    heldq_finished,
    is_heldq_checkpoint,
    make_heldq_network,
    read_samples,
    safety_logits,
    shifted_frames,
    train_heldq,
)
from robopain.rl.networks import make_network
from robopain.rl.tasks import make_policy_env, make_policy_vec_env
from robopain.sim.render import CameraRenderer
from robopain.study.rl import RLConfig, _feels_fear, _learner_settings, load_agent
from tests.rl.test_learners import BODY, ONE_BALL, _parameters, _reinforce_venv, trained_blind_to_ground_truth
from tests.rl.test_rewards import _detector

SIZE = 8


class ScriptedVecEnv(VecEnv):
    """Episodes of ``length`` steps in which a hidden side (action 0 or 4) is drawn at each
    reset; holding that side's action hurts (reward -1) on every step, any other action never.
    The frames show the side (all 255 for action 0, all 0 for action 4); ``state`` is
    ``(step of the episode, env index, steps the env has taken)``. It records every action
    it was given, in ``taken[env]``."""

    def __init__(self, num_envs: int, length: int = 24, seed: int = 0) -> None:
        observation_space = spaces.Dict(
            {
                "frames": spaces.Box(0, 255, (6, SIZE, SIZE), np.uint8),
                "state": spaces.Box(-np.inf, np.inf, (3,), np.float32),
                "last_action": spaces.Box(0.0, 1.0, (5,), np.float32),
            }
        )
        super().__init__(num_envs, observation_space, spaces.Discrete(5))
        self.length, self.rng = length, np.random.default_rng(seed)
        self.t = np.zeros(num_envs, dtype=np.int64)
        self.side = self.rng.choice([0, 4], size=num_envs)
        self.taken: list[list[int]] = [[] for _ in range(num_envs)]

    def _observations(self) -> dict[str, np.ndarray]:
        frames = np.zeros((self.num_envs, 6, SIZE, SIZE), dtype=np.uint8)
        frames[self.side == 0] = 255
        steps = [len(taken) for taken in self.taken]
        state = np.stack((self.t, np.arange(self.num_envs), steps), 1).astype(np.float32)
        return {"frames": frames, "state": state, "last_action": np.zeros((self.num_envs, 5), np.float32)}

    def reset(self):
        self.t[:] = 0
        return self._observations()

    def step_async(self, actions) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        rewards = np.where(self._actions == self.side, -1.0, 0.0).astype(np.float32)
        for i, action in enumerate(self._actions):
            self.taken[i].append(int(action))
        self.t += 1
        dones = self.t >= self.length
        self.t[dones] = 0
        self.side[dones] = self.rng.choice([0, 4], size=int(dones.sum()))
        return self._observations(), rewards, dones, [{} for _ in range(self.num_envs)]

    def close(self) -> None:
        pass

    def get_attr(self, attr_name, indices=None):
        return [None] * self.num_envs

    def set_attr(self, attr_name, value, indices=None) -> None:
        pass

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [None] * self.num_envs

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * self.num_envs


@pytest.mark.parametrize("samples_per_hold", [1, 3])
def test_each_sample_is_followed_by_its_action_held_and_labelled_by_whether_any_of_those_steps_hurt(samples_per_hold):
    venv = ScriptedVecEnv(num_envs=3, length=30)
    config = HeldQConfig(num_envs=3, horizon=7, action_repeat=2, explore_decisions=3, samples_per_hold=samples_per_hold)
    collector = _Collector(venv, config, np.random.default_rng(1), greedy=None)
    collector.run(venv.reset(), 3 * 300)
    samples = collector.arrays()
    assert len(samples["action"]) > 30 and 0 < samples["hurt"].mean() < 1
    for state, action in zip(samples["state"], samples["action"], strict=True):
        step_of_episode, env, start = (int(v) for v in state)
        length = min(config.horizon, venv.length - step_of_episode)  # a hold ends with its episode
        assert venv.taken[env][start : start + length] == [action] * length
    # a hold hurts exactly when it holds the hidden side's action, which the frames show
    side = np.where(samples["frames"].reshape(len(samples["action"]), -1).max(1) == 255, 0, 4)
    np.testing.assert_array_equal(samples["hurt"], samples["action"] == side)


def test_commitments_draw_from_their_actions_only_and_can_open_every_episode():
    venv = ScriptedVecEnv(num_envs=3, length=30)
    config = HeldQConfig(
        num_envs=3, horizon=7, action_repeat=2, explore_decisions=3, commit_actions=(0, 4), open_with_commitment=1.0
    )
    collector = _Collector(venv, config, np.random.default_rng(1), greedy=None)
    collector.run(venv.reset(), 3 * 300)
    samples = collector.arrays()
    assert set(samples["action"].tolist()) == {0, 4}
    opened = {(int(env), int(start)) for step, env, start in samples["state"] if step == 0}
    episodes = {(env, start) for env in range(3) for start in range(0, len(venv.taken[env]) - 7, venv.length)}
    assert episodes <= opened  # every episode that had room for a hold opened with one

    usual = HeldQConfig(num_envs=3, horizon=7, action_repeat=2, explore_decisions=3)
    venv = ScriptedVecEnv(num_envs=3, length=30)
    collector = _Collector(venv, usual, np.random.default_rng(1), greedy=None)
    collector.run(venv.reset(), 3 * 300)
    usual_samples = collector.arrays()
    assert set(usual_samples["action"].tolist()) == {0, 1, 2, 3, 4}
    assert (usual_samples["state"][:, 0] == 0).sum() < len(opened)
    with pytest.raises(ValueError, match="commit_actions"):
        beyond = HeldQConfig(num_envs=3, commit_actions=(5,))
        _Collector(ScriptedVecEnv(num_envs=3), beyond, np.random.default_rng(0), None)


def test_with_policy_iteration_a_sample_takes_its_action_for_one_decision_then_follows_the_greedy_policy():
    venv = ScriptedVecEnv(num_envs=3, length=30)
    config = HeldQConfig(num_envs=3, horizon=7, action_repeat=2, explore_decisions=3, samples_per_hold=3)

    def greedy(observations):  # a stand-in greedy policy: always action 2, which never hurts
        return np.full(len(observations["state"]), 2, dtype=np.int64)

    collector = _Collector(venv, config, np.random.default_rng(1), greedy, follow=True, round_number=5)
    collector.run(venv.reset(), 3 * 300)
    samples = collector.arrays()
    assert len(samples["action"]) > 30 and set(samples["round"]) == {5}
    first_actions = []
    for state, action in zip(samples["state"], samples["action"], strict=True):
        step_of_episode, env, start = (int(v) for v in state)
        length = min(config.horizon, venv.length - step_of_episode)
        taken = venv.taken[env][start : start + length]
        first_actions.append(action)
        assert taken[: config.action_repeat] == [action] * min(config.action_repeat, length)
        assert set(taken[config.action_repeat :]) <= {2}  # then the greedy policy's actions
    assert set(first_actions) == {0, 1, 2, 3, 4}  # a commitment's first action is drawn at random
    side = np.where(samples["frames"].reshape(len(samples["action"]), -1).max(1) == 255, 0, 4)
    np.testing.assert_array_equal(samples["hurt"], samples["action"] == side)  # only the first decision can hurt


def _camera_round(greedy, follow: bool, skip_frames: bool, round_number: int) -> tuple[dict[str, np.ndarray], int]:
    """One collection round on two one-ball camera envs (ground-truth reward: quick and
    detector-free): its samples and how many camera frames the envs rendered."""
    venv = make_policy_vec_env(ONE_BALL, BODY, 2, 7, reward="ground_truth_hits")
    rendered = []
    for env in venv.envs:
        camera = env.unwrapped._camera
        render = camera.render
        camera.render = lambda data, render=render: rendered.append(1) or render(data)
    config = HeldQConfig(num_envs=2, horizon=9, action_repeat=3, explore_decisions=4, samples_per_hold=2)
    collector = _Collector(venv, config, np.random.default_rng(4), greedy, follow, round_number)
    collector.skips_frames &= skip_frames
    collector.run(venv.reset(), 2 * 400)
    venv.close()
    return collector.arrays(), len(rendered)


@pytest.mark.parametrize("round_kind", ["first", "greedy", "policy iteration"])
def test_unread_camera_frames_are_left_unrendered_and_the_samples_stay_the_same(round_kind):
    torch.manual_seed(0)
    network = make_network("cnn", (6, 16, 16), len(BODY.state_labels), 5, HeldQConfig().widths).eval()
    greedy = None if round_kind == "first" else (lambda observations: greedy_actions(network, observations, 0.05))
    follow = round_kind == "policy iteration"
    every_frame, rendered_all = _camera_round(greedy, follow, skip_frames=False, round_number=2)
    only_read, rendered_read = _camera_round(greedy, follow, skip_frames=True, round_number=2)
    assert len(every_frame["action"]) > 20
    for key in SAMPLE_KEYS:
        np.testing.assert_array_equal(only_read[key], every_frame[key], err_msg=key)
    assert rendered_read < 0.8 * rendered_all  # frames were skipped, and no sample saw a skipped one


class _LooksAtFrames(torch.nn.Module):
    """A stand-in network whose safety logits swing with the mean pixel of each frame, so
    that its choice changes whenever what it sees changes."""

    def forward(self, observations, state=None, resets=None):
        frames = observations["frames"][0].float()
        previous, current = frames[:, :3].mean((1, 2, 3)), frames[:, 3:].mean((1, 2, 3))
        actions = torch.arange(5, dtype=torch.float32)
        return torch.sin(300 * current[:, None] + 700 * previous[:, None] + actions)[None], None


@pytest.mark.parametrize("blindfolded", [False, True])
def test_grading_renders_only_the_frames_the_policy_reads_and_grades_the_same(blindfolded, monkeypatch):
    network = _LooksAtFrames()
    protocol = EvaluationConfig(seeds=1, simulations=3, num_envs=2, seed=5)
    rendered = []
    render = CameraRenderer.render
    monkeypatch.setattr(CameraRenderer, "render", lambda self, data: rendered.append(1) or render(self, data))

    def grade() -> tuple[list[int], np.ndarray, int]:
        """The actions that moved a robot (not those asked for envs whose episode had ended),
        the damage of each episode, and the frames rendered."""
        rendered.clear()
        agent = HeldQAgent(network, "heldq", HeldQConfig(action_repeat=3))
        agent = BlindfoldedAgent(agent) if blindfolded else agent
        asked, act = [], agent.act
        agent.act = lambda observations, starts: asked.append(act(observations, starts).copy()) or asked[-1]
        result = evaluate_agent(agent, lambda camera: make_policy_env(ONE_BALL, BODY, camera), protocol)
        steps, calls, taken = result.steps[0], iter(asked), []
        for first in range(0, len(steps), protocol.num_envs):
            lengths = steps[first : first + protocol.num_envs]
            for step in range(max(lengths)):
                actions = next(calls)
                taken += [int(actions[i]) for i, length in enumerate(lengths) if step < length]
        return taken, result.damage, len(rendered)

    only_read_actions, only_read_damage, only_read = grade()
    monkeypatch.setattr(evaluation, "frames_read_next", lambda agent: True)
    every_actions, every_damage, every_frame = grade()
    assert blindfolded or len(set(every_actions)) > 1  # the seeing policy's choice follows its frames
    assert only_read_actions == every_actions
    np.testing.assert_array_equal(only_read_damage, every_damage)
    assert only_read < (0.1 if blindfolded else 0.8) * every_frame


def test_policy_iteration_fits_the_samples_of_its_last_rounds_only():
    rounds = np.array([0, 1, 2, 3, 4, 4, 5])  # the rounds the samples so far came from

    def fitted(round_number: int) -> list[int]:
        so_far = rounds <= round_number
        samples = {"action": np.flatnonzero(so_far), "round": rounds[so_far]}
        return fitted_samples(samples, HeldQConfig(improve_from_round=3, improve_window=2), round_number)["action"]

    assert fitted(2).tolist() == [0, 1, 2]  # before policy iteration: every sample
    assert fitted(3).tolist() == [3]  # not the plain rounds' samples
    assert fitted(4).tolist() == [3, 4, 5]
    assert fitted(5).tolist() == [4, 5, 6]
    with pytest.raises(ValueError, match="improve_from_round"):
        HeldQConfig(improve_from_round=1)


@pytest.mark.parametrize("frame_shift", [0, 2])
def test_heldq_learns_from_what_it_sees_which_held_action_hurts(tmp_path, frame_shift):
    torch.manual_seed(0)
    config = HeldQConfig(env_steps=4 * 1200, rounds=2, num_envs=4, horizon=6, action_repeat=2, epochs=15, seed=2,
                         frame_shift=frame_shift)  # fmt: skip
    network = train_heldq(ScriptedVecEnv(num_envs=4, seed=5), config, tmp_path)
    probe = ScriptedVecEnv(num_envs=2)
    probe.side[:] = [0, 4]
    safety = safety_logits(network, probe.reset())
    assert safety[0, 0] < safety[0, 4] and safety[1, 4] < safety[1, 0]  # the side it sees is the one that hurts
    assert safety.argmax(-1).tolist()[0] != 0 and safety.argmax(-1).tolist()[1] != 4
    samples = read_samples(tmp_path / "samples.npz")
    assert samples["action"].size > 50 and set(samples["env"]) == {0, 1, 2, 3}
    with open(tmp_path / "progress.csv", newline="") as handle:
        last = list(csv.DictReader(handle))[-1]
    assert float(last["heldout_accuracy"]) > 0.9  # on env 3's samples, which it never trained on


def test_heldq_trains_on_pain_without_ground_truth_resumes_and_refuses_other_settings(tmp_path):
    detector = _detector(threshold=1.0)
    config = HeldQConfig(env_steps=480, rounds=2, num_envs=2, horizon=8, action_repeat=2, epochs=2, seed=3)
    plain = trained_blind_to_ground_truth(train_heldq, config, detector, tmp_path)
    assert heldq_finished(config, tmp_path / "plain")
    assert (tmp_path / "plain" / "progress.csv").read_text().count("\n") == 3  # header and two rounds
    resumed = train_heldq(_reinforce_venv(detector, False), config, tmp_path / "plain")  # finished: no update
    for a, b in zip(_parameters(plain), _parameters(resumed), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="other settings"):
        train_heldq(_reinforce_venv(detector, False), HeldQConfig(env_steps=960, num_envs=2), tmp_path / "plain")
    checkpoint = tmp_path / "plain" / "checkpoint.pt"
    assert is_heldq_checkpoint(checkpoint)
    rl_config = RLConfig(task=ONE_BALL)
    agent = load_agent("heldq_cnn", checkpoint, rl_config, BODY)
    assert isinstance(agent, HeldQAgent) and agent.needs_camera


class _Stop(Exception):
    pass


def _stop_after_first_round(done: int, total: int) -> None:
    raise _Stop


def test_an_interrupted_heldq_run_resumes_after_its_last_round(tmp_path):
    detector = _detector(threshold=1.0)
    config = HeldQConfig(env_steps=480, rounds=2, num_envs=2, horizon=8, action_repeat=2, epochs=1)
    with pytest.raises(_Stop):
        train_heldq(_reinforce_venv(detector, False), config, tmp_path, _stop_after_first_round)
    first = read_samples(tmp_path / "samples.npz")
    assert not heldq_finished(config, tmp_path)
    train_heldq(_reinforce_venv(detector, False), config, tmp_path)
    both = read_samples(tmp_path / "samples.npz")
    assert heldq_finished(config, tmp_path)
    assert both["action"].size > first["action"].size
    np.testing.assert_array_equal(both["frames"][: first["action"].size], first["frames"])
    assert [line.split(",")[0] for line in (tmp_path / "progress.csv").read_text().splitlines()] == ["round", "1", "2"]


def test_a_run_stopped_between_writing_a_rounds_samples_and_its_checkpoint_collects_that_round_once(tmp_path):
    config = HeldQConfig(env_steps=2 * 240, rounds=2, num_envs=2, horizon=4, action_repeat=2, epochs=1)
    with pytest.raises(_Stop):
        train_heldq(ScriptedVecEnv(num_envs=2), config, tmp_path, _stop_after_first_round)
    written = read_samples(tmp_path / "samples.npz")  # as if round 2's samples were written, then the run stopped
    orphans = {key: value[:5] for key, value in written.items()}
    orphans["round"] = np.full(5, 2)
    np.savez(tmp_path / "samples.npz", **{k: np.concatenate((written[k], orphans[k])) for k in SAMPLE_KEYS})
    train_heldq(ScriptedVecEnv(num_envs=2), config, tmp_path)
    resumed = read_samples(tmp_path / "samples.npz")
    np.testing.assert_array_equal(resumed["frames"][: len(written["action"])], written["frames"])
    second = resumed["round"] == 2
    assert 0 < second.sum() == len(resumed["action"]) - len(written["action"])  # round 2 collected once, anew
    assert not np.array_equal(resumed["state"][second][:5], orphans["state"])


def test_heldq_reads_no_detector_on_ground_truth_and_no_fear():
    config = RLConfig(fear=FearConfig(anticipator="runs/x/stateful.pt"), learners=("heldq_cnn", "heldq_ground_truth"))
    assert not _feels_fear(config, "heldq_cnn") and not _feels_fear(config, "heldq_ground_truth")
    detector = _detector(threshold=1.0)
    assert _learner_settings(config, "heldq_ground_truth", detector)["reward"] == "ground_truth_hits"
    assert _learner_settings(config, "heldq_cnn", detector)["detector"] == detector.fingerprint()


def test_random_shifts_move_each_samples_image_within_the_shift_and_all_its_channels_alike():
    frames = np.zeros((200, 6, 9, 9), dtype=np.uint8)
    frames[:, :, 4, 4] = np.arange(1, 7, dtype=np.uint8)  # one lit pixel per channel, in the middle
    generator = torch.Generator().manual_seed(0)
    assert shifted_frames(frames, 0, generator) is frames
    moved = shifted_frames(frames, 2, generator)
    assert moved.shape == frames.shape and moved.dtype == np.uint8
    offsets = set()
    for sample in moved:
        lit = np.argwhere(sample[0] > 0)
        assert len(lit) == 1  # moved, not smeared: the edges repeated are dark
        row, column = lit[0]
        assert abs(row - 4) <= 2 and abs(column - 4) <= 2
        assert (sample[:, row, column] == np.arange(1, 7)).all() and sample.sum() == 21  # every channel alike
        offsets.add((row - 4, column - 4))
    assert len(offsets) == 25  # every offset of -2..2 along both axes is drawn
    edge = np.zeros((1, 1, 5, 5), dtype=np.uint8)
    edge[..., 0] = 200  # a bright left column
    lefts = [shifted_frames(edge, 1, generator)[0, 0, :, :2] for _ in range(50)]
    assert any((left == 200).all() for left in lefts)  # shifted right: the edge column is repeated


def test_heldq_settings_are_checked():
    with pytest.raises(ValueError, match="horizon"):
        HeldQConfig(horizon=0)
    for shift in (-1, 1.5, True):
        with pytest.raises(ValueError, match="frame_shift"):
            HeldQConfig(frame_shift=shift)
    with pytest.raises(ValueError, match="epsilon"):
        HeldQConfig(epsilon=1.5)
    with pytest.raises(ValueError, match="action_repeat"):
        HeldQConfig(action_repeat=0)
    with pytest.raises(ValueError, match="commit_actions"):
        HeldQConfig(commit_actions=(0, 0))
    with pytest.raises(ValueError, match="open_with_commitment"):
        HeldQConfig(open_with_commitment=1.5)
    for balls in ((0,), (2, True), (1.5,)):
        with pytest.raises(ValueError, match="curriculum_balls must be ball counts"):
            HeldQConfig(rounds=3, curriculum_balls=balls)
    with pytest.raises(ValueError, match="leave at least the last round"):
        HeldQConfig(rounds=2, curriculum_balls=(1, 2))


class _ClosingVecEnv(ScriptedVecEnv):
    """A scripted env that remembers whether it was closed."""

    closed = False

    def close(self) -> None:
        self.closed = True


def test_a_curriculum_collects_its_rounds_on_envs_with_its_balls_then_on_the_task(tmp_path):
    config = HeldQConfig(env_steps=3 * 240, rounds=3, num_envs=2, horizon=4, action_repeat=2, epochs=1,
                         curriculum_balls=(1, 1))  # fmt: skip
    task_env, built = _ClosingVecEnv(num_envs=2, seed=1), {}

    def with_balls(balls: int) -> VecEnv:
        built[balls] = _ClosingVecEnv(num_envs=2, seed=2)
        return built[balls]

    with pytest.raises(ValueError, match="needs venv_with_balls"):
        train_heldq(task_env, config, tmp_path / "refused")
    train_heldq(task_env, config, tmp_path / "run", venv_with_balls=with_balls)
    assert list(built) == [1]  # rounds 1 and 2 share one env with the curriculum's ball count
    assert [len(taken) for taken in built[1].taken] == [240, 240]  # two rounds of 120 steps per env
    assert [len(taken) for taken in task_env.taken] == [120, 120]  # the last round on the task's env
    assert built[1].closed and not task_env.closed  # the caller closes its own env
    assert sorted(set(read_samples(tmp_path / "run" / "samples.npz")["round"])) == [1, 2, 3]


def test_without_a_curriculum_no_other_env_is_built_and_passing_a_builder_changes_nothing(tmp_path):
    config = HeldQConfig(env_steps=2 * 240, rounds=2, num_envs=2, horizon=4, action_repeat=2, epochs=1)
    unused = lambda balls: pytest.fail("no curriculum round builds an env")  # noqa: E731
    first = train_heldq(ScriptedVecEnv(num_envs=2, seed=1), config, tmp_path / "a", venv_with_balls=unused)
    second = train_heldq(ScriptedVecEnv(num_envs=2, seed=1), config, tmp_path / "b")
    for a, b in zip(_parameters(first), _parameters(second), strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_rl_stage_builds_a_curriculum_rounds_envs_with_its_balls(tmp_path, monkeypatch):
    import robopain.study.rl as study_rl
    from robopain.study.rl import train_learner

    balls_built = []
    building = study_rl.make_policy_vec_env

    def recording(task, *args, **kwargs):
        balls_built.append(task.num_balls)
        return building(task, *args, **kwargs)

    monkeypatch.setattr(study_rl, "make_policy_vec_env", recording)
    heldq = HeldQConfig(env_steps=2 * 120, rounds=2, num_envs=2, horizon=4, action_repeat=2, epochs=1,
                        curriculum_balls=(2,))  # fmt: skip
    config = RLConfig(task=ONE_BALL, learners=("heldq_cnn",), heldq=heldq)
    train_learner(config, "heldq_cnn", _detector(threshold=1.0), tmp_path)
    assert balls_built == [1, 2]  # the task's env, then round 1's with the curriculum's two balls
    assert heldq_finished(heldq, tmp_path)


def test_the_rl_stage_trains_grades_and_reloads_both_held_action_q_learners(tmp_path):
    import json

    from robopain.rl.evaluation import EvaluationConfig
    from robopain.study.rl import run_rl

    pain = _detector(threshold=1.0)
    detector = pain.save(tmp_path / "detector.pt")
    config = RLConfig(
        task=ONE_BALL,
        learners=("heldq_cnn", "heldq_ground_truth"),
        heldq=HeldQConfig(env_steps=240, rounds=1, num_envs=2, horizon=8, action_repeat=2, epochs=1),
        evaluation=EvaluationConfig(seeds=1, simulations=2, num_envs=2),
        baselines=("4",),
        oracle=False,
    )
    first = run_rl(config, detector, tmp_path / "rl")
    learners = tmp_path / "rl" / "learners"
    assert json.loads((learners / "heldq_ground_truth" / "learner.json").read_text())["reward"] == "ground_truth_hits"
    assert json.loads((learners / "heldq_cnn" / "learner.json").read_text())["detector"] == pain.fingerprint()
    again = run_rl(config, detector, tmp_path / "rl", train=False)  # graded from the finished learners
    for name in config.learners:
        np.testing.assert_array_equal(first.evaluations[name].hits, again.evaluations[name].hits)


class _FixedHurt(torch.nn.Module):
    """A stand-in network whose P(hurt) of each action is ``hurt`` (rows: the batch)."""

    def __init__(self, hurt: np.ndarray) -> None:
        super().__init__()
        self.hurt = torch.as_tensor(hurt, dtype=torch.float32)

    def forward(self, observations, state=None, resets=None):
        return torch.logit(1 - self.hurt)[None], None


def test_the_greedy_policy_keeps_its_last_action_unless_another_is_safer_by_the_margin():
    hurt = np.array([[0.30, 0.9, 0.9, 0.9, 0.25], [0.30, 0.9, 0.9, 0.9, 0.10], [0.30, 0.9, 0.9, 0.9, 0.25]])
    last = np.zeros((3, 5), np.float32)
    last[0, 0] = last[1, 0] = 1.0  # the third row starts an episode: no last action
    observations = {"last_action": last}
    network = _FixedHurt(hurt)
    assert greedy_actions(network, observations, switch_margin=0.0).tolist() == [4, 4, 4]
    assert greedy_actions(network, observations, switch_margin=0.1).tolist() == [0, 4, 4]


def test_the_greedy_policy_chooses_among_its_policy_actions_only():
    hurt = np.array([[0.30, 0.05, 0.9, 0.9, 0.25], [0.30, 0.05, 0.9, 0.9, 0.25], [0.30, 0.05, 0.9, 0.9, 0.25]])
    last = np.zeros((3, 5), np.float32)
    last[0, 0] = 1.0  # keeps full right within the margin
    last[1, 1] = 1.0  # its last action is not one of the policy's: it must change
    network = _FixedHurt(hurt)
    observations = {"last_action": last}
    assert greedy_actions(network, observations, 0.1).tolist() == [1, 1, 1]
    assert greedy_actions(network, observations, 0.1, actions=(0, 4)).tolist() == [0, 4, 4]
    with pytest.raises(ValueError, match="beyond the 5"):
        greedy_actions(network, observations, 0.1, actions=(0, 5))
    with pytest.raises(ValueError, match="distinct action indices"):
        HeldQConfig(policy_actions=(4, 4))


@pytest.mark.parametrize("task", ["thesis", "tracking"])
def test_each_held_action_q_profile_trains_held_action_q_on_the_task_it_is_named_for(task):
    from robopain.study.rl import RL_PROFILES

    config = RL_PROFILES.load(f"heldq-{task}", None, [])
    assert config.task.task == task and config.learners == ("heldq_cnn",) and config.blindfold
    assert config.heldq.env_steps <= 1_000_000 and config.evaluation.seeds * config.evaluation.simulations == 500
    assert config.heldq.switch_margin == 0.0  # free play without a margin, as the kept policies were trained


def test_the_small_default_trains_held_action_q_as_validated_beside_the_thesis_policy_gradient():
    from robopain.study.rl import DEFAULT_HELDQ, RL_PROFILES

    config = RL_PROFILES.load("default", None, [])
    assert config.learners == ("reinforce_convirnn", "heldq_cnn") and config.heldq == DEFAULT_HELDQ
    chosen = (DEFAULT_HELDQ.env_steps, DEFAULT_HELDQ.rounds, DEFAULT_HELDQ.switch_margin, DEFAULT_HELDQ.frame_shift)
    assert chosen == (90_000, 3, 0.45, 4)
    assert config.task.task == "tracking"


def test_a_longer_run_continues_a_finished_shorter_one_and_a_shorter_one_is_refused(tmp_path):
    detector = _detector(threshold=1.0)
    short = HeldQConfig(env_steps=240, rounds=1, num_envs=2, horizon=8, action_repeat=2, epochs=1)
    longer = HeldQConfig(**{**short.__dict__, "env_steps": 480, "rounds": 2})
    train_heldq(_reinforce_venv(detector, False), short, tmp_path)
    first = read_samples(tmp_path / "samples.npz")["action"].size
    assert heldq_finished(short, tmp_path) and not heldq_finished(longer, tmp_path)
    train_heldq(_reinforce_venv(detector, False), longer, tmp_path)
    assert heldq_finished(longer, tmp_path) and read_samples(tmp_path / "samples.npz")["action"].size > first
    with pytest.raises(ValueError, match="more rounds"):
        train_heldq(_reinforce_venv(detector, False), short, tmp_path)
    other_round_length = HeldQConfig(**{**short.__dict__, "env_steps": 720, "rounds": 2})
    with pytest.raises(ValueError, match="other settings"):
        train_heldq(_reinforce_venv(detector, False), other_round_length, tmp_path)
    improving_from_two = HeldQConfig(**{**longer.__dict__, "env_steps": 720, "rounds": 3, "improve_from_round": 2})
    with pytest.raises(ValueError, match="other settings"):  # its second round would have been another one
        train_heldq(_reinforce_venv(detector, False), improving_from_two, tmp_path)
    improving = HeldQConfig(**{**improving_from_two.__dict__, "improve_from_round": 3})
    train_heldq(_reinforce_venv(detector, False), improving, tmp_path)  # plain rounds 1-2, then policy iteration
    rounds = read_samples(tmp_path / "samples.npz")["round"]
    assert heldq_finished(improving, tmp_path) and set(rounds) == {1, 2, 3}


def test_a_sample_file_from_before_rounds_were_recorded_reads_as_round_zero(tmp_path):
    old = {"frames": np.zeros((2, 6, 4, 4), np.uint8), "state": np.zeros((2, 3), np.float32),
           "last_action": np.zeros((2, 5), np.float32), "action": np.array([0, 4]), "hurt": np.array([True, False]),
           "env": np.array([0, 1])}  # fmt: skip
    np.savez(tmp_path / "samples.npz", **old)
    assert read_samples(tmp_path / "samples.npz")["round"].tolist() == [0, 0]


def test_a_progress_log_of_fewer_columns_gets_todays_header_and_keeps_its_rows(tmp_path):
    from robopain.rl.held_q import PROGRESS_COLUMNS, _log, _upgrade_progress

    path = tmp_path / "progress.csv"
    path.write_text(",".join(PROGRESS_COLUMNS[:7]) + "\n1,100,8,0.5000,0.6000,0.6100,0.7000\n")
    samples = {"hurt": np.array([True, False, False]), "action": np.zeros(3)}
    _upgrade_progress(path)
    _log(path, {"rounds": 2, "env_steps": 200}, samples, 0.5, (0.55, 0.75), (10.0, 2.0))
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == list(PROGRESS_COLUMNS)
    assert rows[0]["heldout_accuracy"] == "0.7000" and rows[0]["collect_seconds"] == ""
    assert rows[1]["round"] == "2" and rows[1]["collect_seconds"] == "10.0000"
    path.write_text("step,reward\n1,2\n")
    config = HeldQConfig(env_steps=240, rounds=1, num_envs=2, horizon=8, action_repeat=2, epochs=1)
    with pytest.raises(ValueError, match="not a held-action Q progress log"):
        train_heldq(ScriptedVecEnv(num_envs=2), config, tmp_path)
    assert path.read_text() == "step,reward\n1,2\n" and not (tmp_path / "checkpoint.pt").exists()  # refused first


def test_a_learner_record_leaves_the_policy_iteration_settings_to_the_checkpoint(tmp_path):
    import json

    from robopain.rl.held_q import IMPROVEMENT_SETTINGS
    from robopain.study.rl import learner_record

    plain = {"learner": "heldq_cnn", "settings": {"horizon": 64}}
    (tmp_path / "learner.json").write_text(json.dumps(plain))
    improving = {"learner": "heldq_cnn", "settings": {"horizon": 64, "improve_from_round": 7}}
    assert learner_record(tmp_path, improving, "heldq_cnn", IMPROVEMENT_SETTINGS) == tmp_path / "learner.json"
    with pytest.raises(ValueError, match="other settings"):
        learner_record(tmp_path, improving, "heldq_cnn")
    with pytest.raises(ValueError, match="other settings"):  # every other setting is still checked
        learner_record(tmp_path, {**improving, "settings": {"horizon": 48}}, "heldq_cnn", IMPROVEMENT_SETTINGS)


def test_a_learner_record_written_before_a_setting_existed_resumes_at_that_settings_default(tmp_path):
    import json

    from robopain.study.rl import learner_record

    defaults = {"settings": {"horizon": 48, "frame_stack": 2}}
    (tmp_path / "learner.json").write_text(json.dumps({"learner": "heldq_cnn", "settings": {"horizon": 64}}))
    today = {"learner": "heldq_cnn", "settings": {"horizon": 64, "frame_stack": 2}}
    assert learner_record(tmp_path, today, "heldq_cnn", defaults=defaults) == tmp_path / "learner.json"
    with pytest.raises(ValueError, match="other settings"):  # the record's run trained at the default
        learner_record(tmp_path, {**today, "settings": {"horizon": 64, "frame_stack": 4}}, "heldq_cnn", (), defaults)
    with pytest.raises(ValueError, match="other settings"):  # without defaults, a missing setting differs
        learner_record(tmp_path, today, "heldq_cnn")
    bar = tmp_path / "bar"  # any table of the record: the Rotating Bar's records keep theirs under "ppo"
    bar.mkdir()
    (bar / "learner.json").write_text(json.dumps({"learner": "task_pain", "ppo": {"n_steps": 64}}))
    bar_today = {"learner": "task_pain", "ppo": {"n_steps": 64, "action_repeat": 1}}
    assert learner_record(bar, bar_today, "task_pain", defaults={"ppo": {"action_repeat": 1}}) == bar / "learner.json"


def test_a_policy_trained_on_the_imu_detectors_pain_loads_for_grading_on_either_body(tmp_path):
    """The policy reads the env's ``state`` observation, not the detector's IMU window."""
    imu_body = DodgeBallBody(imu=True)
    assert imu_body.observed_state_labels == BODY.observed_state_labels
    assert len(imu_body.state_labels) > len(imu_body.observed_state_labels)
    env = make_policy_env(ONE_BALL, imu_body, camera=True)
    assert env.observation_space["state"].shape == (len(imu_body.observed_state_labels),)
    env.close()
    config = HeldQConfig(num_envs=2)
    network = make_heldq_network(config, (6, ONE_BALL.image_size, ONE_BALL.image_size), 15, 5)
    saved = {"heldq": as_json_data(config), "network": network.state_dict(), "counters": {"rounds": 1, "env_steps": 1}}
    torch.save(saved, tmp_path / "checkpoint.pt")
    for body in (imu_body, BODY):
        agent = load_agent("heldq_cnn", tmp_path / "checkpoint.pt", RLConfig(task=ONE_BALL), body)
        assert isinstance(agent, HeldQAgent)
