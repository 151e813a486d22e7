"""The collision anticipator: labels, both modes, streaming, training, saving, speed."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from robopain.anticipate.anticipator import (
    AnticipatorSpec,
    CollisionAnticipator,
    StreamingAnticipator,
    flag_onsets,
    future_collision_labels,
    load_anticipator,
    save_anticipator,
)
from robopain.anticipate.speed import compare_modes, format_comparison
from robopain.anticipate.training import AnticipationTrainConfig, predict_videos, train_anticipator
from robopain.anticipate.videos import Video

TINY = AnticipatorSpec(channels=(2, 3), image_size=8)


def _frames(steps: int, batch: int = 1, seed: int = 0) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (steps, batch, 8, 8, 3), generator=generator, dtype=torch.uint8)


def test_labels_mark_frames_before_a_later_event():
    events = np.array([0, 0, 0, 1, 0, 0, 1, 0], dtype=bool)
    assert future_collision_labels(events).tolist() == [1, 1, 1, 1, 1, 1, 0, 0]
    assert future_collision_labels(events, horizon=2).tolist() == [0, 1, 1, 0, 1, 1, 0, 0]
    assert future_collision_labels(events, horizon=100).tolist() == future_collision_labels(events).tolist()
    assert flag_onsets(np.array([0, 1, 1, 0, 1], dtype=bool)).tolist() == [0, 1, 0, 0, 1]
    with pytest.raises(ValueError, match="horizon"):
        future_collision_labels(events, horizon=0)


def test_the_three_layer_default_halves_the_maps_each_layer():
    model = CollisionAnticipator()
    assert model.spec.map_sizes() == [32, 16, 8] and len(model.encoder.cells) == 3
    logits, states = model(torch.zeros(2, 1, 64, 64, 3, dtype=torch.uint8))
    assert logits.shape == (2, 1, 2) and states[-1][0].shape == (1, 16, 8, 8)
    with pytest.raises(ValueError, match="expected uint8 frames"):
        model(torch.zeros(2, 1, 32, 32, 3, dtype=torch.uint8))
    with pytest.raises(ValueError, match="got float32"):
        StreamingAnticipator(model).step(np.zeros((64, 64, 3), dtype=np.float32))


def test_window_logits_run_each_window_from_a_zero_state():
    torch.manual_seed(0)
    model = CollisionAnticipator(TINY, "window", window=3).eval()
    frames = _frames(6)
    logits = model.window_logits(frames)
    with torch.no_grad():
        for t in range(6):
            index = torch.tensor([max(0, t + k) for k in (-2, -1, 0)])
            expected, _ = model(frames[index])
            torch.testing.assert_close(logits[t], expected[-1])


@pytest.mark.parametrize("mode", ["stateful", "window"])
def test_streaming_equals_the_batched_run(mode):
    torch.manual_seed(1)
    model = CollisionAnticipator(TINY, mode, window=4).eval()
    frames = _frames(9)
    with torch.no_grad():
        batched = model(frames)[0] if mode == "stateful" else model.window_logits(frames)
    stream = StreamingAnticipator(model)
    for _ in range(2):  # reset() starts the episode over
        stream.reset()
        streamed = [stream.step(frame.numpy()) for frame in frames[:, 0]]
        np.testing.assert_allclose(streamed, torch.softmax(batched[:, 0], -1)[:, 1].numpy(), rtol=1e-5, atol=1e-6)


def test_stateful_memory_reaches_back_across_calls():
    """The same frame gives another answer after a different past: the state is carried."""
    torch.manual_seed(2)
    stream = StreamingAnticipator(CollisionAnticipator(TINY).eval())
    answers = []
    for seed in (3, 4):
        stream.reset()
        for frame in _frames(5, seed=seed)[:, 0]:
            stream.step(frame.numpy())
        answers.append(stream.step(np.zeros((8, 8, 3), dtype=np.uint8)))
    assert answers[0] != answers[1]
    assert [h.shape for h, _ in stream.state_maps()] == [(2, 4, 4), (3, 2, 2)]


def _synthetic_videos(count: int, seed: int) -> list[Video]:
    """A dot moves toward the camera's left or right half; videos whose dot is on the left
    end with the detector's flag (a 'hit'). Learnable only from the dot's position."""
    rng = np.random.default_rng(seed)
    videos = []
    for index in range(count):
        length, hit = int(rng.integers(10, 16)), bool(index % 2)
        frames = np.zeros((length, 8, 8, 3), dtype=np.uint8)
        column = 1 if hit else 6
        for t in range(length):
            frames[t, min(t // 2, 7), column] = 255
        flag = np.zeros(length, dtype=bool)
        flag[-2] = hit
        videos.append(
            Video(index, index, frames, np.zeros((length, 3), np.float32), np.full(length, 2, np.int8),
                  flag.astype(np.float32), flag)
        )  # fmt: skip
    return videos


@pytest.mark.parametrize("mode", ["stateful", "window"])
def test_training_learns_a_visual_cue_and_keeps_the_best_epoch(mode):
    train, validation = _synthetic_videos(16, 0), _synthetic_videos(6, 1)
    config = AnticipationTrainConfig(epochs=25, batch_videos=4, learning_rate=3e-2, window=3, window_frames=8)
    trained = train_anticipator(train, validation, TINY, mode, config)
    assert len(trained.history) == 25 and trained.history[-1]["train_loss"] < trained.history[0]["train_loss"]
    best = max(h["validation_accuracy"] for h in trained.history)
    assert trained.history[trained.best_epoch - 1]["validation_accuracy"] == best
    assert best > 0.9
    probabilities = predict_videos(trained.model, validation)
    assert [len(p) for p in probabilities] == [len(v) for v in validation]


def _history_without_time(trained) -> list[dict]:
    return [{k: v for k, v in h.items() if k != "seconds"} for h in trained.history]


@pytest.mark.skipif(torch.cuda.is_available(), reason="on a CUDA machine auto trains on the GPU")
@pytest.mark.parametrize("mode", ["stateful", "window"])
def test_auto_trains_on_the_cpu_here_exactly_as_cpu_does(mode):
    train, validation = _synthetic_videos(4, 0), _synthetic_videos(2, 1)
    config = AnticipationTrainConfig(epochs=2, batch_videos=2, window=3, window_frames=4)
    auto, cpu = (train_anticipator(train, validation, TINY, mode, config, device=d) for d in ("auto", "cpu"))
    assert _history_without_time(auto) == _history_without_time(cpu)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
@pytest.mark.parametrize("mode", ["stateful", "window"])
def test_an_anticipator_trained_on_cuda_comes_back_on_the_cpu(mode):
    train, validation = _synthetic_videos(4, 0), _synthetic_videos(2, 1)
    config = AnticipationTrainConfig(epochs=2, batch_videos=2, window=3, window_frames=4)
    trained = train_anticipator(train, validation, TINY, mode, config, device="cuda")
    assert next(trained.model.parameters()).device.type == "cpu"
    assert [len(p) for p in predict_videos(trained.model, validation)] == [len(v) for v in validation]


def test_training_config_rejects_bad_values():
    with pytest.raises(ValueError, match="epochs"):
        AnticipationTrainConfig(epochs=0)
    with pytest.raises(ValueError, match="horizon"):
        AnticipationTrainConfig(horizon=0)
    with pytest.raises(ValueError, match="channels"):
        AnticipatorSpec(channels=())
    with pytest.raises(ValueError, match="mode"):
        CollisionAnticipator(TINY, "lookahead")


def test_save_and_load_round_trip(tmp_path):
    model = CollisionAnticipator(TINY, "window", window=4)
    path = save_anticipator(model, tmp_path / "a.pt", {"best_epoch": 3})
    loaded, info = load_anticipator(path)
    assert loaded.mode == "window" and loaded.window == 4 and loaded.spec == TINY and info == {"best_epoch": 3}
    assert all(torch.equal(loaded.state_dict()[k], v) for k, v in model.state_dict().items())
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(ValueError, match="not a readable anticipator"):
        load_anticipator(tmp_path / "junk.pt")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_anticipator(tmp_path / "missing.pt")


def test_benchmark_reports_speed_and_memory_of_both_modes():
    previous = torch.get_num_threads()
    report = compare_modes(TINY, window=3, steps=5, threads=1)
    assert torch.get_num_threads() == previous
    for mode in ("stateful", "window"):
        result = report["results"][mode]
        assert result["steps_per_s"] > 0 and result["peak_bytes"] > result["weights_bytes"] > 0
    state = sum(2 * c * s * s * 4 for c, s in zip(TINY.channels, TINY.map_sizes(), strict=True))  # h and c, float32
    assert report["results"]["stateful"]["carried_bytes"] == state
    assert report["results"]["window"]["carried_bytes"] == 3 * 8 * 8 * 3  # three uint8 frames
    assert report["results"]["stateful"]["peak_live_bytes"] >= state
    assert "stateful / window speed" in format_comparison(report)


def _certain(probability_of_collision: float) -> CollisionAnticipator:
    """An anticipator whose answer is fixed: zero head weights, biases giving the probability."""
    model = CollisionAnticipator(TINY).eval()
    with torch.no_grad():
        model.head.weight.zero_()
        model.head.bias.copy_(
            torch.tensor([0.0, float(np.log(probability_of_collision / (1 - probability_of_collision)))])
        )
    return model


def test_avoidance_policy_waits_for_the_start_frame_then_dodges_or_stays():
    from robopain.anticipate.evaluation import DODGE_ACTIONS, AvoidancePolicy
    from robopain.sim.policies import STOP_ACTION

    frame = {"image": np.zeros((8, 8, 3), dtype=np.uint8)}
    rng = np.random.default_rng(0)
    worried = AvoidancePolicy(_certain(0.9), start_frame=3)
    actions = [worried(frame, rng) for _ in range(6)]
    assert actions[:3] == [STOP_ACTION] * 3 and len(set(actions[3:])) == 1 and actions[3] in DODGE_ACTIONS
    calm = AvoidancePolicy(_certain(0.1), start_frame=0)
    assert {calm(frame, rng) for _ in range(5)} == {STOP_ACTION} and calm.direction is None
    worried.reset()
    assert worried.direction is None and worried.frame == 0


@pytest.mark.parametrize("commit", [False, True])
def test_a_committed_dodge_continues_after_the_alarm_ends(commit):
    from robopain.anticipate.evaluation import AvoidancePolicy
    from robopain.sim.policies import STOP_ACTION

    policy = AvoidancePolicy(_certain(0.5), start_frame=0, commit=commit)
    answers = iter([0.9, 0.1, 0.1])
    policy.stream.step = lambda image: next(answers)
    actions = [policy({"image": None}, np.random.default_rng(0)) for _ in range(3)]
    assert actions == [policy.direction] * 3 if commit else actions == [policy.direction, STOP_ACTION, STOP_ACTION]


def test_the_one_ball_table_grades_each_policy_against_standing_still_and_the_best_blind_policy():
    from robopain.anticipate.evaluation import AvoidanceResult, summarise_avoidance

    hits = {
        "stationary": np.array([[1, 1], [0, 1]]),  # 0.75 per simulation
        "full left": np.array([[0, 1], [0, 0]]),  # 0.25: the best policy that does not look
        "stateful": np.array([[0, 0], [0, 1]]),  # 0.25, and it looked
    }
    rows = {r["policy"]: r for r in summarise_avoidance(AvoidanceResult(hits, {"stateful": np.ones((2, 2), bool)}))}
    assert rows["stationary"]["x best blind policy"] == 3.0
    assert rows["stateful"]["x best blind policy"] == 1.0
    assert rows["stateful"]["reduction vs stationary %"] == pytest.approx(100 * (1 - 0.25 / 0.75))
