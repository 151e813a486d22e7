"""The chapter-2 sequence tasks."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from robopain.cells.benchmark.tasks import TASKS, make_split, mnist_permutation
from tests.cells.test_mnist import write_small_mnist


@pytest.mark.parametrize("task", ["add", "multiply", "xor"])
def test_synthetic_tasks_mark_two_positions_and_compute_the_target(task):
    x, y = make_split(task, "train", 500, seed=3, steps=50)
    assert x.shape == (500, 50, 2) and x.dtype == torch.float32
    markers = x[:, :, 1]
    assert torch.all(markers.sum(dim=1) == 2)
    marked = x[:, :, 0][markers == 1].reshape(500, 2)
    if task == "add":
        torch.testing.assert_close(y[:, 0], marked.sum(dim=1))
    elif task == "multiply":
        torch.testing.assert_close(y[:, 0], marked.prod(dim=1))
    else:
        assert set(x[:, :, 0].unique().tolist()) == {0.0, 1.0}
        torch.testing.assert_close(y, (marked[:, 0] != marked[:, 1]).long())
        assert 0.35 < y.float().mean() < 0.65


def test_synthetic_tasks_are_deterministic_per_seed_and_split():
    a = make_split("add", "train", 64, seed=1)
    b = make_split("add", "train", 64, seed=1)
    c = make_split("add", "validation", 64, seed=1)
    d = make_split("add", "train", 64, seed=2)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    assert not torch.equal(a[0], c[0]) and not torch.equal(a[0], d[0])


def test_marked_positions_spread_over_the_whole_sequence():
    x, _ = make_split("add", "train", 4000, seed=0, steps=50)
    positions = torch.nonzero(x[:, :, 1])[:, 1]
    counts = torch.bincount(positions, minlength=50)
    assert counts.min() > 0.5 * counts.float().mean()


def test_sequential_mnist_reads_pixels_in_order_and_permuted_uses_one_fixed_permutation(tmp_path):
    arrays = write_small_mnist(tmp_path, train=60, test=20)
    x, y = make_split("seq_mnist", "test", None, seed=0, mnist_dir=tmp_path, verify_mnist=False)
    assert x.shape == (20, 784, 1) and y.dtype == torch.int64
    np.testing.assert_allclose(x[3, :, 0].numpy(), arrays["test_images"][3].reshape(-1) / 255.0, rtol=1e-6)
    xp, _ = make_split("perm_seq_mnist", "test", None, seed=7, mnist_dir=tmp_path, verify_mnist=False)
    permutation = mnist_permutation(784, 7)
    torch.testing.assert_close(xp[:, :, 0], x[:, permutation, 0])
    assert not np.array_equal(permutation, mnist_permutation(784, 8))
    train, _ = make_split("seq_mnist", "train", None, seed=0, mnist_dir=tmp_path, verify_mnist=False)
    validation, _ = make_split("seq_mnist", "validation", None, seed=0, mnist_dir=tmp_path, verify_mnist=False)
    assert len(train) + len(validation) == 60 and len(validation) == 6


def test_bad_task_split_or_size_are_refused():
    with pytest.raises(ValueError, match="unknown task 'copy'"):
        make_split("copy", "train", 10, seed=0)
    with pytest.raises(ValueError, match="split"):
        make_split("add", "holdout", 10, seed=0)
    with pytest.raises(ValueError, match="size >= 1"):
        make_split("add", "train", None, seed=0)
    assert set(TASKS) == {"add", "multiply", "xor", "seq_mnist", "perm_seq_mnist"}
