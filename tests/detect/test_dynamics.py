"""The deep dynamics model: architecture, standardisation, dropout that stays on, training, checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from robopain.data.transitions import TransitionSplit
from robopain.detect.dynamics import (
    DynamicsModel,
    ModelSpec,
    TrainConfig,
    fine_tune_model,
    load_model,
    paper_grid,
    save_model,
    train_model,
    validation_loss,
)
from tests.fixtures import same_weights


def test_the_paper_grid_is_the_thesis_18_models():
    grid = paper_grid()
    assert len(grid) == 18 and len({spec.name for spec in grid}) == 18
    assert {spec.widths for spec in grid} == {(60, 40, 30, 20, 20), (120, 80, 60, 40, 40), (30, 20, 15, 10, 10)}
    assert {spec.dropout for spec in grid} == {0.6, 0.45, 0.3}


def test_architecture_five_hidden_layers_and_xavier_init():
    model = DynamicsModel(13, 5, ModelSpec())
    assert [layer.out_features for layer in model.hidden] == [60, 40, 30, 20, 20]
    assert model.hidden[0].in_features == 13 + 5 and model.output.out_features == 13
    big = DynamicsModel(13, 5, ModelSpec((400, 400, 400, 400, 400)))
    std = big.hidden[1].weight.std().item()
    assert std == pytest.approx((2 / (400 + 400)) ** 0.5, rel=0.05)  # Xavier normal
    assert all(torch.all(layer.bias == 0) for layer in big.hidden)


def test_standardisation_comes_from_the_training_split(safe_data):
    train = safe_data.splits["train"]
    model = DynamicsModel(train.state.shape[1], 5, ModelSpec())
    model.fit_standardisation(train)
    assert torch.allclose(model.state_mean, torch.as_tensor(train.state, dtype=torch.float64).mean(0).float())
    state = torch.as_tensor(train.state[:4])
    target = model.standardised_delta(state, torch.as_tensor(train.next_state[:4]))
    assert torch.allclose(model.to_state(state, target), torch.as_tensor(train.next_state[:4]), atol=1e-5)


def test_dropout_stays_on_in_eval_mode_only_when_asked(trained):
    model = trained.model.eval()
    state, action = torch.zeros(3, model.state_size), torch.tensor([0, 2, 4])
    state[:, 3] = 1.0
    deterministic = [model(state, action) for _ in range(2)]
    assert torch.equal(*deterministic)
    passes = model.predict_standardised(state, action, passes=8, stochastic=True)
    assert passes.shape == (8, 3, model.state_size)
    assert passes.var(0).min() > 0  # every pass drew its own masks, even after model.eval()


def test_training_lowers_the_validation_loss_and_keeps_the_best_epoch(safe_data, trained):
    untrained = DynamicsModel(trained.model.state_size, 5, trained.model.spec)
    untrained.fit_standardisation(safe_data.splits["train"])
    before = validation_loss(untrained, safe_data.splits["validation"])
    assert trained.best_validation_loss < before
    assert trained.best_validation_loss == min(trained.history["validation_loss"])
    assert validation_loss(trained.model, safe_data.splits["validation"]) == pytest.approx(trained.best_validation_loss)


def test_same_seed_same_model(safe_data):
    spec, config = ModelSpec((8, 8, 8, 8, 8)), TrainConfig(epochs=1, seed=5)
    a, b = (train_model(spec, safe_data.splits["train"], safe_data.splits["validation"], 5, config) for _ in range(2))
    assert a.history == b.history
    assert same_weights(a.model, b.model)


@pytest.mark.skipif(torch.cuda.is_available(), reason="on a CUDA machine auto trains on the GPU")
def test_auto_trains_on_the_cpu_here_exactly_as_cpu_does(safe_data):
    spec, config = ModelSpec((8, 8, 8, 8, 8)), TrainConfig(epochs=1, seed=5)
    splits = safe_data.splits
    auto, cpu = (train_model(spec, splits["train"], splits["validation"], 5, config, device=d) for d in ("auto", "cpu"))
    assert auto.history == cpu.history and same_weights(auto.model, cpu.model)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_a_model_trained_on_cuda_comes_back_on_the_cpu_and_learns_as_there(safe_data):
    spec, config = ModelSpec((8, 8, 8, 8, 8)), TrainConfig(epochs=2, seed=5)
    splits = safe_data.splits
    gpu, cpu = (train_model(spec, splits["train"], splits["validation"], 5, config, device=d) for d in ("cuda", "cpu"))
    assert next(gpu.model.parameters()).device.type == "cpu"
    assert gpu.history["train_loss"] == pytest.approx(cpu.history["train_loss"], rel=0.1)  # other dropout masks


def test_checkpoint_round_trip_and_bad_files(tmp_path, trained):
    path = save_model(trained, tmp_path / "model.pt", source="data-v1")
    loaded = load_model(path)
    assert loaded.source == "data-v1" and loaded.model.spec == trained.model.spec
    state, action = torch.zeros(2, trained.model.state_size), torch.tensor([1, 3])
    assert torch.equal(loaded.model(state, action), trained.model(state, action))
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_model(tmp_path / "missing.pt")
    (tmp_path / "bad.pt").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a readable"):
        load_model(tmp_path / "bad.pt")


@pytest.mark.parametrize(
    "kwargs, message",
    [({"widths": ()}, "widths"), ({"activation": "relu"}, "activation"), ({"dropout": 1.0}, "dropout")],
)
def test_invalid_specs_are_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ModelSpec(**kwargs)


def _another_world(split: TransitionSplit) -> TransitionSplit:
    """The same transitions in a world whose every step drifts the first state entry by 0.05."""
    drifted = split.next_state.copy()
    drifted[:, 0] += 0.05
    return TransitionSplit(split.state, split.action, drifted, split.episode)


def test_fine_tuning_learns_another_world_from_the_old_weights_and_leaves_the_model_as_it_was(safe_data, trained):
    train, validation = (_another_world(safe_data.splits[name]) for name in ("train", "validation"))
    weights = {k: v.clone() for k, v in trained.model.state_dict().items()}
    tuned = fine_tune_model(trained.model, train, validation, TrainConfig(epochs=3, learning_rate=1e-3, seed=1))
    start = tuned.history["start_validation_loss"][0]
    assert start == pytest.approx(validation_loss(trained.model, validation))
    assert tuned.best_validation_loss < 0.5 * start  # the drift was learned
    assert validation_loss(tuned.model, validation) == pytest.approx(tuned.best_validation_loss)
    for name in ("state_mean", "state_std", "delta_mean", "delta_std"):  # the units stay the model's
        assert torch.equal(getattr(tuned.model, name), getattr(trained.model, name))
    assert all(torch.equal(v, weights[k]) for k, v in trained.model.state_dict().items())  # untouched


def test_fine_tuning_keeps_the_starting_weights_when_no_epoch_beats_them(safe_data, trained):
    splits = safe_data.splits
    tuned = fine_tune_model(  # a step size that can only make things worse
        trained.model, splits["train"], splits["validation"], TrainConfig(epochs=2, learning_rate=1.0, seed=1)
    )
    assert tuned.best_epoch == -1 and min(tuned.history["validation_loss"]) > tuned.best_validation_loss
    assert same_weights(tuned.model, trained.model)


def test_fine_tuning_refuses_another_bodys_transitions(safe_data, trained):
    split = safe_data.splits["validation"]
    wider = TransitionSplit(
        np.pad(split.state, ((0, 0), (0, 2))), split.action, np.pad(split.next_state, ((0, 0), (0, 2))), split.episode
    )
    with pytest.raises(ValueError, match="-D states, the model"):
        fine_tune_model(trained.model, wider, wider, TrainConfig(epochs=1))
