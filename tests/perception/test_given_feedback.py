"""Dynamics models given the next step's actuator feedback (``ModelSpec.given_next``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from robopain.data.bar_body import BarBodyConfig
from robopain.data.transitions import SafeEnvConfig
from robopain.perception.belief import EnsembleBelief
from robopain.perception.detector import DetectorSettings, PerturbationDetector
from robopain.perception.dynamics import DynamicsModel, ModelSpec, TrainConfig, load_model, save_model, train_model
from robopain.perception.noise import NoiseConfig
from robopain.pipeline.detect import load_detect_config

WHEELS = (13, 14)  # the wheel-encoder speeds of the 15-D Dodge Ball state


@pytest.fixture(scope="module")
def given_and_plain(safe_data):
    def train(given, seed=0):
        spec = ModelSpec((32, 32, 32, 32, 32), "tanh", 0.1, given_next=given)
        splits = safe_data.splits
        config = TrainConfig(epochs=8, learning_rate=3e-3, seed=seed)
        return train_model(spec, splits["train"], splits["validation"], 5, config)

    return train(WHEELS), train(()), train(WHEELS, seed=1)


def _rows(data, split="test", rows=300):
    s = data.splits[split]
    return s.state[:rows], s.action[:rows], s.next_state[:rows]


def test_a_model_given_the_wheel_speeds_reads_them_and_predicts_the_rest(safe_data, given_and_plain):
    given = given_and_plain[0].model
    assert given.output.out_features == 13 and given.hidden[0].in_features == 15 + 5 + 2
    state, action, next_state = (torch.as_tensor(x) for x in _rows(safe_data, rows=4))
    with pytest.raises(ValueError, match="pass next_state"):
        given(state, action)
    target = given.standardised_delta(state, next_state)
    torch.testing.assert_close(given.to_state(state, target), next_state[:, :13])
    other_wheels = next_state.clone()
    other_wheels[:, 13:] += 0.1
    assert not torch.equal(given(state, action, next_state=next_state), given(state, action, next_state=other_wheels))
    with pytest.raises(ValueError, match="given_next"):
        ModelSpec(given_next=(3, 3))
    with pytest.raises(ValueError, match="15-D state"):
        DynamicsModel(15, 5, ModelSpec(given_next=(15,)))


def test_the_measured_wheel_speeds_make_the_body_more_predictable(safe_data, given_and_plain):
    """The physics behind the option: much of what a plain model cannot foresee is the wheel noise
    (on the full default data the body's validation MSE falls 2.6x; on this small set, less)."""
    given, plain = given_and_plain[0].model, given_and_plain[1].model
    state, action, next_state = (torch.as_tensor(x) for x in _rows(safe_data, "validation", rows=None))
    with torch.no_grad():
        errors = [(m(state, action, next_state=next_state)[:, :13] - next_state[:, :13]) / m.delta_std[:13]
                  for m in (given, plain)]  # fmt: skip
    given_mse, plain_mse = (e.square().mean().item() for e in errors)
    assert given_mse < 0.9 * plain_mse


def test_the_detector_scores_with_a_given_model_and_survives_save_and_load(tmp_path, safe_data, given_and_plain):
    trained = given_and_plain[0]
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(passes=8))
    detector.fit_noise(safe_data.splits["train"], NoiseConfig(epochs=2))
    detector.set_threshold(3.0)
    state, action, next_state = _rows(safe_data)
    quiet = detector.raw_scores(state, action, next_state)
    assert quiet.shape == (300,) and 0.3 < np.median(quiet) < 2
    kicked = next_state.copy()
    kicked[:, 8] -= 0.5  # a 0.5 m/s push along -y
    assert detector.raw_scores(state, action, kicked).min() > quiet.max()
    loaded = PerturbationDetector.load(detector.save(tmp_path / "detector.pt"))
    torch.manual_seed(0)
    expected = detector.raw_scores(state[:20], action[:20], next_state[:20])
    torch.manual_seed(0)
    np.testing.assert_allclose(loaded.raw_scores(state[:20], action[:20], next_state[:20]), expected)
    assert loaded.belief.models()[0].spec.given_next == WHEELS
    path = save_model(trained, tmp_path / "model.pt")
    assert load_model(path).model.spec == trained.model.spec


def test_an_ensemble_of_given_models_scores_and_refuses_mixed_members(safe_data, given_and_plain):
    given, plain, given_again = (t.model for t in given_and_plain)
    detector = PerturbationDetector(EnsembleBelief([given, given_again]))
    detector.fit_noise(safe_data.splits["train"], NoiseConfig(epochs=1))
    assert np.isfinite(detector.raw_scores(*_rows(safe_data, rows=10))).all()
    with pytest.raises(ValueError, match="given_next"):
        EnsembleBelief([given, plain])


def test_the_detect_config_gives_the_wheel_encoders_only_where_the_state_has_them():
    assert load_detect_config(None, None, []).given_next() == ()  # off by default
    on = load_detect_config(None, None, ["models.given_feedback=true"])
    assert on.given_next() == WHEELS and all(s.given_next == WHEELS for s in on.model_specs())
    assert on.ensemble_spec().given_next == WHEELS and on.model_specs()[0].name.endswith("_given13-14")
    thesis_state = load_detect_config(None, None, ["models.given_feedback=true", "collect.env.wheel_encoders=false"])
    assert thesis_state.given_next() == ()
    assert SafeEnvConfig().feedback_labels == ("wheel_left_speed", "wheel_right_speed")
    assert BarBodyConfig().feedback_labels == ()
