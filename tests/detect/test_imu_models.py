"""Dynamics models of an IMU body: the step's measured motor torques as inputs, the last step's window unread."""

from __future__ import annotations

from dataclasses import asdict, replace

import numpy as np
import pytest
import torch

from robopain.bodies import DodgeBallBody
from robopain.data.transitions import collect_transitions
from robopain.detect.calibration import calibrate_from_safe, safe_trajectories
from robopain.detect.detector import DetectorSettings, PerturbationDetector
from robopain.detect.dynamics import (
    DynamicsModel,
    ModelSpec,
    TrainConfig,
    load_model,
    measured_inputs,
    save_model,
    train_model,
    window_entries,
)
from robopain.detect.noise import NoiseConfig
from robopain.rl.rewards import IntrinsicReward
from robopain.rl.tasks import TaskConfig, make_policy_env
from robopain.sim.imu import is_window_label
from robopain.study.detect import DetectConfig, ModelGridConfig, train_models
from tests.fixtures import SMALL_COLLECT

SPEC = ModelSpec((32, 32, 32, 32, 32), "tanh", 0.1)
IMU_BODY = replace(SMALL_COLLECT.env, imu=True)


@pytest.fixture(scope="module")
def imu_data(tmp_path_factory):
    config = replace(SMALL_COLLECT, env=IMU_BODY)
    return collect_transitions(config, tmp_path_factory.mktemp("imu") / "safe.h5")


def test_the_measured_entries_are_the_torques_of_every_sub_step():
    labels = DodgeBallBody(imu=True).state_labels
    measured = measured_inputs(labels)
    assert len(measured) == 2 * 5 and all(labels[i].startswith("torque_wheel_") for i in measured)
    assert measured_inputs(DodgeBallBody().state_labels) == ()


def test_a_model_with_measured_inputs_reads_them_and_predicts_them_exactly(imu_data, tmp_path):
    train, validation = imu_data.splits["train"], imu_data.splits["validation"]
    measured = measured_inputs(imu_data.state_labels)
    trained = train_model(SPEC, train, validation, 5, TrainConfig(epochs=2), measured=measured)
    model = trained.model
    assert model.feature_size == model.state_size + 5 + len(measured)
    state, action = torch.as_tensor(validation.state[:64]), torch.as_tensor(validation.action[:64])
    next_state = torch.as_tensor(validation.next_state[:64])
    predicted = model(state, action, next_state=next_state)
    torch.testing.assert_close(predicted[:, list(measured)], next_state[:, list(measured)], atol=1e-5, rtol=0)
    others = [i for i in range(model.state_size) if i not in measured]
    assert not torch.allclose(predicted[:, others], next_state[:, others])
    changed = next_state.clone()
    changed[:, list(measured)] += 5 * model.state_std[list(measured)].float()
    assert not torch.allclose(model(state, action, next_state=changed)[:, others], predicted[:, others])  # an input
    with pytest.raises(ValueError, match="pass next_state"):
        model(state, action)
    again = load_model(save_model(trained, tmp_path / "m.pt")).model
    assert again.measured == measured
    torch.testing.assert_close(again(state, action, next_state=next_state), predicted)
    with pytest.raises(ValueError, match="measured"):
        DynamicsModel(4, 5, SPEC, measured=(4,))


@pytest.mark.parametrize(("window_unread", "correlations"), [(False, False), (True, False), (False, True)])
def test_a_detector_on_measured_inputs_calibrates_and_streams_like_the_batch(imu_data, window_unread, correlations):
    train = imu_data.splits["train"]
    measured = measured_inputs(imu_data.state_labels)
    unread = window_entries(imu_data.state_labels) if window_unread else ()
    trained = train_model(
        SPEC, train, imu_data.splits["validation"], 5, TrainConfig(epochs=2), measured=measured, unread=unread
    )
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(belief="point"))
    detector.fit_noise(train, NoiseConfig(epochs=1, correlations=correlations))
    if correlations:  # the measured torques have no residual of their own: left out
        assert detector.correlation.entries == tuple(i for i in range(trained.model.state_size) if i not in measured)
    trajectories = safe_trajectories(imu_data.splits["test"])
    calibrate_from_safe(detector, trajectories, 0.01)
    states, actions = trajectories[0]
    batch = detector.score_trajectory(states, actions)
    detector.reset()
    streamed = [detector.step(states[t], int(actions[t]), states[t + 1])[0] for t in range(len(actions))]
    np.testing.assert_allclose(streamed, batch, rtol=1e-5)
    assert np.isfinite(detector.threshold)


@pytest.mark.parametrize("window_unread", [False, True])
def test_the_pain_reward_reads_the_imu_through_the_policy_view(imu_data, window_unread):
    train = imu_data.splits["train"]
    unread = window_entries(imu_data.state_labels) if window_unread else ()
    trained = train_model(SPEC, train, imu_data.splits["validation"], 5, TrainConfig(epochs=1),
                          measured=measured_inputs(imu_data.state_labels), unread=unread)  # fmt: skip
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(belief="point"))
    detector.metadata = {"env": asdict(IMU_BODY)}
    detector.fit_noise(train, NoiseConfig(epochs=1))
    calibrate_from_safe(detector, safe_trajectories(imu_data.splits["test"]), 0.01)
    env = IntrinsicReward(make_policy_env(TaskConfig(num_balls=1), detector.env_config(), camera=False), detector)
    observation, _ = env.reset(seed=0)
    assert observation["imu"].shape == (5, 8)
    info = {}
    for _ in range(5):
        observation, reward, _, _, info = env.step(2)
    assert np.isfinite(info["pain_score"]) and np.isfinite(reward)


def test_the_window_entries_are_every_reading_of_the_step_and_nothing_of_the_state():
    body = DodgeBallBody(imu=True)
    labels = body.state_labels
    window = window_entries(labels)
    assert len(window) == 5 * 8 and window == tuple(range(len(DodgeBallBody().state_labels), len(labels)))
    assert set(measured_inputs(labels)) <= set(window)
    assert all(is_window_label(labels[i]) for i in window)
    assert window_entries(DodgeBallBody().state_labels) == ()


def test_a_model_that_leaves_the_window_unread_predicts_the_next_one_from_the_state_alone(imu_data, tmp_path):
    train, validation = imu_data.splits["train"], imu_data.splits["validation"]
    measured, unread = measured_inputs(imu_data.state_labels), window_entries(imu_data.state_labels)
    trained = train_model(SPEC, train, validation, 5, TrainConfig(epochs=2), measured=measured, unread=unread)
    model = trained.model
    assert model.feature_size == model.state_size - len(unread) + 5 + len(measured)
    state, action = torch.as_tensor(validation.state[:64]), torch.as_tensor(validation.action[:64])
    next_state = torch.as_tensor(validation.next_state[:64])
    predicted = model(state, action, next_state=next_state)
    # the last window is not read: changing it changes no prediction, of the window or of the state
    changed = state.clone()
    changed[:, list(unread)] += 5 * model.state_std[list(unread)].float()
    torch.testing.assert_close(model(changed, action, next_state=next_state), predicted)
    # ... and the next window is predicted as readings, not as changes from the last one
    window = list(unread)
    target = model.standardised_delta(changed, next_state)
    torch.testing.assert_close(target[:, window], model.standardised_delta(state, next_state)[:, window])
    reads = [i for i in range(model.state_size) if i not in set(unread)]
    assert not torch.allclose(target[:, reads[:3]], model.standardised_delta(state + 1, next_state)[:, reads[:3]])
    torch.testing.assert_close(predicted[:, list(measured)], next_state[:, list(measured)], atol=1e-5, rtol=0)
    again = load_model(save_model(trained, tmp_path / "m.pt")).model
    assert again.unread == unread and again.measured == measured
    torch.testing.assert_close(again(state, action, next_state=next_state), predicted)
    with pytest.raises(ValueError, match="unread"):
        DynamicsModel(4, 5, SPEC, unread=(4,))
    with pytest.raises(ValueError, match="unread must leave"):
        DynamicsModel(2, 5, SPEC, unread=(0, 1))


def test_the_detect_stage_leaves_the_window_unread_when_asked_and_retrains_when_the_setting_changes(imu_data, tmp_path):
    def models(window_inputs: bool) -> list:
        grid = ModelGridConfig(widths=((16,) * 5,), train=TrainConfig(epochs=1), window_inputs=window_inputs)
        return [trained.model for members in train_models(DetectConfig(models=grid), imu_data, tmp_path).values()
                for trained in members]  # fmt: skip

    assert [m.unread for m in models(False)] == [window_entries(imu_data.state_labels)]
    assert [m.unread for m in models(True)] == [()]  # not the unread model reused
