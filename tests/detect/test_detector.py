"""Beliefs, scores, streaming, calibration and persistence of the perturbation detector."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from robopain.detect.belief import EnsembleBelief, MCDropoutBelief, PointBelief
from robopain.detect.calibration import calibrate_from_safe, gumbel_threshold, safe_trajectories, thesis_threshold
from robopain.detect.detector import DetectorSettings, PerturbationDetector, RunningScore
from robopain.detect.noise import NoiseConfig


def _transitions(data, split="test", rows=200):
    s = data.splits[split]
    return s.state[:rows], s.action[:rows], s.next_state[:rows]


def test_mc_dropout_is_one_batched_forward_not_one_call_per_pass(trained):
    calls = {0: [], 1: []}

    def record(index):
        return lambda module, args, out: calls[index].append(out.shape)

    hooks = [trained.model.hidden[index].register_forward_hook(record(index)) for index in calls]
    belief = MCDropoutBelief(trained.model, passes=64)
    size = trained.model.state_size
    mean, variance = belief(torch.zeros(10, size), torch.zeros(10, dtype=torch.int64))
    for hook in hooks:
        hook.remove()
    width = trained.model.hidden[0].out_features
    assert calls[0] == [(10, width)]  # before the first dropout mask every pass computes the same
    assert len(calls[1]) == 1 and calls[1][0][:2] == (64, 10)
    assert mean.shape == variance.shape == (10, size) and variance.min() > 0


def test_mc_dropout_moments_match_the_passes(trained):
    torch.manual_seed(0)
    state, action = torch.randn(4, trained.model.state_size), torch.tensor([0, 1, 2, 3])
    belief = MCDropoutBelief(trained.model, passes=32)
    torch.manual_seed(7)
    mean, variance = belief(state, action)
    torch.manual_seed(7)
    passes = trained.model.to_state(state, trained.model.predict_standardised(state, action, 32, stochastic=True))
    assert torch.allclose(mean, passes.mean(0), atol=1e-5)
    assert torch.allclose(variance, passes.var(0, correction=0), rtol=1e-3, atol=1e-9)


def test_ensemble_moments_are_over_members(safe_data, trained):
    from robopain.detect.dynamics import ModelSpec, TrainConfig, train_model

    other = train_model(
        ModelSpec((16, 16, 16, 16, 16)), safe_data.splits["train"], safe_data.splits["validation"], 5, TrainConfig(1)
    )
    belief = EnsembleBelief([trained.model, other.model])
    state, action = torch.randn(3, trained.model.state_size), torch.tensor([0, 2, 4])
    predictions = torch.stack([trained.model(state, action), other.model(state, action)])
    mean, variance = belief(state, action)
    assert torch.allclose(mean, predictions.mean(0)) and torch.allclose(variance, predictions.var(0, correction=0))
    with pytest.raises(ValueError, match=">= 2 models"):
        EnsembleBelief([trained.model])


def test_thesis_score_is_eqs_3_3_and_3_4(safe_data, trained):
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(score="thesis", passes=16))
    state, action, next_state = _transitions(safe_data, rows=5)
    torch.manual_seed(1)
    scores = detector.raw_scores(state, action, next_state)
    torch.manual_seed(1)
    mean, variance = detector.belief(torch.as_tensor(state), torch.as_tensor(action))
    scale = trained.model.delta_std.double()
    delta = (mean.double() - torch.as_tensor(next_state).double()) / scale
    tau = torch.exp(delta.abs() - 2 * variance.double() / scale**2)
    np.testing.assert_allclose(scores, tau.norm(dim=1).numpy(), rtol=1e-6)


@pytest.mark.parametrize("split", ["train", "validation"])
def test_normalised_score_needs_the_noise_model_and_is_about_one_on_safe_data(safe_data, trained, split):
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(passes=16))
    with pytest.raises(RuntimeError, match="fit_noise"):
        detector.raw_scores(*_transitions(safe_data))
    detector.fit_noise(safe_data.splits[split], NoiseConfig(epochs=3, split=split))
    scores = detector.raw_scores(*_transitions(safe_data, rows=2000))
    assert 0.5 < np.median(scores) < 1.5


def test_the_noise_model_is_fitted_to_the_training_or_the_held_out_split_only():
    assert NoiseConfig(split="validation").split == "validation"
    with pytest.raises(ValueError, match="'train' or 'validation'"):
        NoiseConfig(split="test")  # the test split calibrates the threshold


def test_a_saved_detector_keeps_its_noise_settings_and_refits_with_them(tmp_path, safe_data, trained):
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(belief="point"))
    settings = NoiseConfig(hidden=8, epochs=1, seed=3)
    detector.fit_noise(safe_data.splits["train"], settings)
    detector.set_threshold(3.0)
    loaded = PerturbationDetector.load(detector.save(tmp_path / "detector.pt"))
    assert loaded.noise_config == settings
    loaded.fit_noise(safe_data.splits["validation"])  # another world's safe data, say: the same settings
    assert loaded.noise_model.hidden == 8 and loaded.noise_config == settings
    fresh = PerturbationDetector.from_models([trained.model], DetectorSettings(belief="point"))
    fresh.fit_noise(safe_data.splits["train"])
    assert fresh.noise_config == NoiseConfig()


def test_a_kick_scores_far_above_the_body_noise(safe_data, trained):
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(passes=16))
    detector.fit_noise(safe_data.splits["train"], NoiseConfig(epochs=3))
    state, action, next_state = _transitions(safe_data, rows=50)
    kicked = next_state.copy()
    kicked[:, 8] -= 0.5  # a 0.5 m/s push along -y, as a ball would give
    quiet, kick = detector.raw_scores(state, action, next_state), detector.raw_scores(state, action, kicked)
    assert kick.min() > quiet.max() and np.median(kick) > 5 * np.median(quiet)


def test_streaming_steps_equal_the_batched_trajectory_score(safe_data, trained):
    # a deterministic belief (an ensemble), so one-at-a-time and batched calls see the same beliefs
    detector = PerturbationDetector(EnsembleBelief([trained.model, trained.model]), DetectorSettings(smoothing=0.5))
    detector.fit_noise(safe_data.splits["train"], NoiseConfig(epochs=2))
    detector.set_threshold(1.5)
    states, actions = safe_trajectories(safe_data.splits["test"])[0]
    states, actions = states[:21], actions[:20]
    batched = detector.score_trajectory(states, actions)
    for _ in range(2):  # reset() starts the running score afresh
        detector.reset()
        streamed = [detector.step(states[t], int(actions[t]), states[t + 1]) for t in range(20)]
        np.testing.assert_allclose([score for score, _ in streamed], batched, rtol=1e-6)
        assert [flag for _, flag in streamed] == list(batched > 1.5)
    with pytest.raises(ValueError, match="expected state"):
        detector.raw_scores(states[:3], actions[:2], states[1:4])
    broken = states[1:4].copy()
    broken[1, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        detector.raw_scores(states[:3], actions[:3], broken)


def test_smoothing_is_an_exponential_moving_average(trained):
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(smoothing=0.25))
    np.testing.assert_allclose(detector.smooth(np.array([4.0, 0.0, 0.0])), [4.0, 3.0, 2.25])
    thesis = PerturbationDetector.from_models([trained.model], DetectorSettings(score="thesis", smoothing=0.25))
    np.testing.assert_array_equal(thesis.smooth(np.array([4.0, 0.0])), [4.0, 0.0])  # eqs 3.3-3.4 have no smoothing


def test_save_and_load_give_the_same_scores(tmp_path, safe_data, trained):
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(passes=8))
    detector.fit_noise(safe_data.splits["train"], NoiseConfig(epochs=1))
    detector.set_threshold(2.5, {"method": "test"})
    loaded = PerturbationDetector.load(detector.save(tmp_path / "detector.pt"))
    assert loaded.threshold == 2.5 and loaded.threshold_info == {"method": "test"}
    transitions = _transitions(safe_data, rows=20)
    torch.manual_seed(0)
    a = detector.raw_scores(*transitions)
    torch.manual_seed(0)
    np.testing.assert_allclose(loaded.raw_scores(*transitions), a)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        PerturbationDetector.load(tmp_path / "missing.pt")


def test_gumbel_threshold_has_its_stated_false_alarm_rate():
    rng = np.random.default_rng(0)
    maxima = np.exp(rng.gumbel(0.5, 0.2, size=20_000))
    info = gumbel_threshold(maxima[:2000], false_alarm_rate=0.01, log=True)
    exceed = np.mean(maxima[2000:] > info["threshold"])
    assert 0.006 < exceed < 0.015
    with pytest.raises(ValueError, match=">= 5 safe trajectories"):
        gumbel_threshold(maxima[:3], 0.01)
    with pytest.raises(ValueError, match="false_alarm_rate"):
        gumbel_threshold(maxima, 0.0)


def test_calibration_from_safe_data_sets_the_threshold(safe_data, trained):
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(passes=8))
    detector.fit_noise(safe_data.splits["train"], NoiseConfig(epochs=1))
    info = calibrate_from_safe(detector, safe_trajectories(safe_data.splits["test"]), 0.001)
    assert detector.threshold == info["threshold"] > info["largest_safe_maximum"] * 0.5
    assert detector.threshold_info["method"].startswith("gumbel")


def test_thesis_rule_is_just_above_the_largest_collision_free_score():
    info = thesis_threshold(np.array([1.0, 7.5, 3.0]))
    assert info["threshold"] > 7.5 and math.isclose(info["threshold"], 7.5)
    with pytest.raises(ValueError, match="collision-free"):
        thesis_threshold(np.array([]))


def test_continuous_actions_work_end_to_end(tmp_path):
    """Any env with a state vector and an action: here a noisy 4-D point pushed by a 2-D force."""
    from robopain.data.transitions import TransitionSplit
    from robopain.detect.dynamics import ModelSpec, TrainConfig, train_model

    rng = np.random.default_rng(0)

    def split(n, episode_length=50):
        state = rng.normal(size=(n, 4)).astype(np.float32)
        action = rng.uniform(-1, 1, size=(n, 2)).astype(np.float32)
        next_state = state.copy()
        next_state[:, :2] += 0.1 * action + 0.01 * rng.normal(size=(n, 2))
        next_state[:, 2:] += 0.01 * rng.normal(size=(n, 2))
        return TransitionSplit(state, action, next_state.astype(np.float32), np.arange(n) // episode_length)

    train, validation = split(4000), split(500)
    trained = train_model(ModelSpec((32, 32, 32, 32, 32), "tanh", 0.1), train, validation, 0, TrainConfig(epochs=8))
    assert not trained.model.discrete and trained.model.action_size == 2
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(passes=16))
    detector.fit_noise(train, NoiseConfig(epochs=4))
    test = split(200)
    kicked = test.next_state.copy()
    kicked[:, 2] += 0.3  # an unexplained push on an unactuated coordinate
    quiet = detector.raw_scores(test.state, test.action, test.next_state)
    assert np.median(detector.raw_scores(test.state, test.action, kicked)) > 5 * np.median(quiet)
    loaded = PerturbationDetector.load(detector.save(tmp_path / "continuous.pt"))
    score, _ = loaded.step(test.state[0], test.action[0], test.next_state[0])
    assert np.isfinite(score)


def test_a_point_belief_is_the_dropout_off_prediction_with_no_variance(tmp_path, safe_data, trained):
    state, action, _ = (torch.as_tensor(x) for x in _transitions(safe_data, rows=30))
    mean, variance = PointBelief([trained.model])(state, action)
    torch.testing.assert_close(mean, trained.model(state, action, stochastic=False))
    assert torch.equal(variance, torch.zeros_like(mean))
    pair_mean, _ = PointBelief([trained.model, trained.model])(state, action)
    torch.testing.assert_close(pair_mean, mean)
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(belief="point"))
    assert isinstance(detector.belief, PointBelief)
    detector.fit_noise(safe_data.splits["train"], NoiseConfig(epochs=2))
    transitions = _transitions(safe_data, rows=50)
    scores = detector.raw_scores(*transitions)
    np.testing.assert_array_equal(detector.raw_scores(*transitions), scores)  # deterministic: no passes
    loaded = PerturbationDetector.load(detector.save(tmp_path / "point.pt"))
    assert loaded.settings.belief == "point" and isinstance(loaded.belief, PointBelief)
    np.testing.assert_allclose(loaded.raw_scores(*transitions), scores)
    with pytest.raises(ValueError, match="belief must be one of"):
        DetectorSettings(belief="dropout")


def test_the_detect_config_takes_the_belief_kind_and_names_a_bad_one():
    from robopain.config import ConfigError
    from robopain.study.detect import DETECT_PROFILES

    assert DETECT_PROFILES.load(None, None, []).belief == "point"
    assert DETECT_PROFILES.load(None, None, ["belief=sampled"]).belief == "sampled"
    with pytest.raises((ConfigError, ValueError), match="belief"):
        DETECT_PROFILES.load(None, None, ["belief=dropout"])


def test_the_residual_correlation_is_the_mahalanobis_distance_of_safe_residuals():
    from robopain.detect.noise import ResidualCorrelation

    rng = np.random.default_rng(0)
    shared = rng.standard_normal((20_000, 1))
    z = np.concatenate([shared + 0.1 * rng.standard_normal((20_000, 2)), rng.standard_normal((20_000, 1))], axis=1)
    correlation = ResidualCorrelation.fit([torch.as_tensor(z)], (0, 1, 2))
    assert correlation.steps == 1
    assert abs(float(correlation.mean_square(torch.as_tensor(z)).mean()) - 1) < 1e-6  # its own data: E / E
    moment = z.T @ z / len(z)
    probe = torch.tensor([[1.0, 1.0, 0.0], [1.0, -1.0, 0.0]], dtype=torch.float64)
    expected = np.einsum("bi,ij,bj->b", probe.numpy(), np.linalg.inv(moment), probe.numpy()) / 3
    np.testing.assert_allclose(correlation.mean_square(probe).numpy(), expected, rtol=1e-6)
    along, against = correlation.mean_square(probe)
    assert against > 50 * along  # breaking a relation the noise keeps: far above moving along it
    only = ResidualCorrelation.fit([torch.as_tensor(z)], (2,))  # an entry left out is not read
    np.testing.assert_allclose(only.mean_square(probe).numpy(), [0.0, 0.0])
    constant = np.concatenate([z, np.zeros((len(z), 1))], axis=1)  # a relation never broken: finite
    assert torch.isfinite(ResidualCorrelation.fit([torch.as_tensor(constant)], (0, 1, 2, 3)).precisions[0]).all()
    with pytest.raises(ValueError, match="needs >= 6 windows"):
        ResidualCorrelation.fit([torch.as_tensor(z[:5])], (0, 1, 2))
    with pytest.raises(ValueError, match="must be true or false"):
        NoiseConfig(correlations="yes")
    with pytest.raises(ValueError, match="set noise.correlations=true"):
        NoiseConfig(correlation_steps=3)


def test_residuals_over_several_steps_are_scored_as_one_window_within_each_episode():
    from robopain.detect.noise import ResidualCorrelation

    rng = np.random.default_rng(1)
    episodes = []
    for _ in range(200):  # a residual that carries over from one step to the next (AR(1), 0.9)
        z = np.zeros((60, 2))
        for t in range(60):
            z[t] = (0.9 * z[t - 1] if t else 0) + np.sqrt(1 - 0.81) * rng.standard_normal(2)
        episodes.append(torch.as_tensor(z))
    correlation = ResidualCorrelation.fit(episodes, (0, 1), steps=3)
    assert correlation.steps == 3 and [p.shape for p in correlation.precisions] == [(2, 2), (4, 4), (6, 6)]
    windows = torch.cat([torch.cat([e[t - 2 : t + 1].reshape(1, -1) for t in range(2, 60)]) for e in episodes])
    expected = torch.einsum("bi,ij,bj->b", windows, torch.linalg.inv(windows.T @ windows / len(windows)), windows) / 6
    scores = torch.cat([correlation.episode_mean_squares(e)[2:] for e in episodes])
    torch.testing.assert_close(scores, expected, rtol=1e-6, atol=1e-9)
    first = episodes[0]
    torch.testing.assert_close(correlation.episode_mean_squares(first)[:1], correlation.mean_square(first[:1]))
    recent, streamed = None, []
    for t in range(len(first)):  # one step at a time gives the episode's scores
        score, recent = correlation.continue_episode(recent, first[t])
        streamed.append(score)
        assert len(recent) == min(t + 1, 2)
    np.testing.assert_allclose(streamed, correlation.episode_mean_squares(first).numpy(), rtol=1e-9)
    jump = torch.zeros(60, 2, dtype=torch.float64)
    jump[30] = torch.tensor([1.5, 0.0], dtype=torch.float64)  # a step that breaks the carry-over
    steady = torch.zeros(60, 2, dtype=torch.float64)
    steady[28:31] = torch.tensor([1.5, 0.0], dtype=torch.float64)  # the same size, carried over: the noise's way
    assert correlation.episode_mean_squares(jump)[30] > 3 * correlation.episode_mean_squares(steady)[30]
    with pytest.raises(ValueError, match="an \\(n E, n E\\) precision"):
        ResidualCorrelation((0, 1), correlation.precisions[1:])


@pytest.mark.parametrize("steps", [1, 4])
def test_a_detector_with_correlations_scores_about_one_on_safe_data_and_keeps_them(tmp_path, safe_data, trained, steps):
    detector = PerturbationDetector.from_models([trained.model], DetectorSettings(belief="point"))
    config = NoiseConfig(epochs=2, correlations=True, correlation_rows=3000, correlation_steps=steps)
    detector.fit_noise(safe_data.splits["train"], config)
    size = trained.model.state_size
    assert detector.correlation.entries == tuple(range(size)) and detector.correlation.steps == steps
    assert detector.remembers_residuals == (steps > 1)
    state, action, next_state = _transitions(safe_data, rows=2000)
    scores = detector.raw_scores(state, action, next_state)
    assert 0.5 < np.median(scores) < 1.5
    kicked = next_state.copy()
    kicked[:, 8] -= 0.5
    assert detector.raw_scores(state, action, kicked).min() > scores.max()
    trajectories = safe_trajectories(safe_data.splits["test"])
    in_episodes = np.concatenate(detector.score_trajectories(trajectories))
    assert 0.5 < np.median(in_episodes) < 1.5
    independent = PerturbationDetector.from_models([trained.model], DetectorSettings(belief="point"))
    independent.fit_noise(safe_data.splits["train"], NoiseConfig(epochs=2))
    assert independent.correlation is None and independent.fingerprint() != detector.fingerprint()
    assert not np.allclose(independent.raw_scores(state, action, next_state), scores)
    detector.set_threshold(3.0)
    loaded = PerturbationDetector.load(detector.save(tmp_path / "detector.pt"))
    np.testing.assert_allclose(loaded.raw_scores(state, action, next_state), scores)
    np.testing.assert_allclose(np.concatenate(loaded.score_trajectories(trajectories)), in_episodes)
    assert loaded.fingerprint() == detector.fingerprint()
    payload = torch.load(tmp_path / "detector.pt", weights_only=True)
    for name, correlation in (
        ("outside", {"entries": [0, 999], "precisions": [torch.eye(2, dtype=torch.float64)]}),
        ("nan", {"entries": [0, 1], "precisions": [torch.full((2, 2), math.nan, dtype=torch.float64)]}),
        ("shape", {"entries": [0, 1, 2], "precisions": [torch.eye(2, dtype=torch.float64)]}),
        ("none", {"entries": [0, 1], "precisions": []}),
    ):
        torch.save({**payload, "noise_model": {**payload["noise_model"], "correlation": correlation}}, tmp_path / name)
        with pytest.raises(ValueError, match="not a valid detector file"):
            PerturbationDetector.load(tmp_path / name)
    loaded.fit_noise(safe_data.splits["validation"])  # refitting with the saved settings refits them too
    refitted = loaded.correlation
    assert refitted.steps == steps and not torch.equal(refitted.precisions[0], detector.correlation.precisions[0])
    states, actions = trajectories[0]
    for _ in range(2):  # reset() starts the episode's memory afresh
        detector.reset()
        streamed = [detector.step(states[t], int(actions[t]), states[t + 1])[0] for t in range(10)]
        np.testing.assert_allclose(streamed, detector.score_trajectory(states[:11], actions[:10]), rtol=1e-6)
    episodes = [RunningScore(), RunningScore()]  # two episodes side by side, as a vector env steps them
    (a, b), (c, d) = trajectories[:2]
    side_by_side = [
        detector.running_scores(np.stack([a[t], c[t]]), [b[t], d[t]], np.stack([a[t + 1], c[t + 1]]), episodes)
        for t in range(8)
    ]
    expected = np.stack([detector.score_trajectory(a[:9], b[:8]), detector.score_trajectory(c[:9], d[:8])], 1)
    np.testing.assert_allclose(np.array(side_by_side), expected, rtol=1e-6)
    with pytest.raises(ValueError, match="episode memories"):
        detector.running_scores(a[:2], b[:2], a[1:3], episodes[:1])
