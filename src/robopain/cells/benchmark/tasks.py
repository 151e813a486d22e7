"""The five sequence tasks of thesis chapter 2 (section 2.3), as tensors.

Synthetic tasks (add, multiply, xor) are generated deterministically from a seed
and a split; the MNIST tasks read the original files (:mod:`robopain.cells.benchmark.mnist`).
Every example is ``x: float32 (T, input_size)``; the target is read from the last
step only (no auxiliary losses), as in the thesis.

* ``add`` / ``multiply``: ``x_t = (value, marker)``, values uniform in [0, 1], two
  distinct random steps marked 1; the target is the sum / product of the two marked
  values (regression, MSE).
* ``xor``: ``x_t = (bit, marker)``; the target is the XOR of the two marked bits
  (2 classes, cross-entropy).
* ``seq_mnist``: one pixel per step (784 steps, scaled to [0, 1]), top-left to
  bottom-right; the target is the digit (10 classes).
* ``perm_seq_mnist``: the same with the pixels reordered by one fixed random
  permutation per seed.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from robopain.cells.benchmark.mnist import load_mnist

Split = Literal["train", "validation", "test"]
SPLIT_IDS: dict[str, int] = {"train": 0, "validation": 1, "test": 2}
MNIST_VALIDATION_SIZE = 5000  # taken from the end of the official training set


@dataclass(frozen=True)
class TaskSpec:
    name: str
    input_size: int
    output_size: int
    kind: Literal["regression", "classification"]


TASKS: dict[str, TaskSpec] = {
    "add": TaskSpec("add", 2, 1, "regression"),
    "multiply": TaskSpec("multiply", 2, 1, "regression"),
    "xor": TaskSpec("xor", 2, 2, "classification"),
    "seq_mnist": TaskSpec("seq_mnist", 1, 10, "classification"),
    "perm_seq_mnist": TaskSpec("perm_seq_mnist", 1, 10, "classification"),
}


def task_spec(name: str) -> TaskSpec:
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}") from None


def make_split(
    task: str,
    split: Split,
    size: int | None,
    seed: int,
    steps: int = 50,
    mnist_dir: str | Path | None = None,
    verify_mnist: bool = True,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(x, y)`` for one split: ``x`` is ``(N, T, input_size)``; ``y`` is ``(N, 1)``
    float for regression or ``(N,)`` int64 class labels.

    ``size`` examples (synthetic tasks: required; MNIST: the first ``size`` of the
    split, all if None). ``steps`` is T for the synthetic tasks.
    """
    spec = task_spec(task)
    if split not in SPLIT_IDS:
        raise ValueError(f"split must be one of {', '.join(SPLIT_IDS)}, got {split!r}")
    if spec.name in ("add", "multiply", "xor"):
        if size is None or size < 1:
            raise ValueError(f"synthetic task {task!r} needs size >= 1, got {size!r}")
        if steps < 2:
            raise ValueError(f"steps must be >= 2 (two marked positions), got {steps}")
        return _marked_pair_task(spec.name, size, steps, np.random.default_rng([seed, SPLIT_IDS[split]]))
    return _mnist_task(spec.name, split, size, seed, mnist_dir, verify_mnist)


def _marked_pair_task(name: str, size: int, steps: int, rng: np.random.Generator):
    if name == "xor":
        values = rng.integers(0, 2, size=(size, steps)).astype(np.float32)
    else:
        values = rng.uniform(0.0, 1.0, size=(size, steps)).astype(np.float32)
    # two distinct marked positions per sequence
    first = rng.integers(0, steps, size=size)
    second = (first + rng.integers(1, steps, size=size)) % steps
    markers = np.zeros((size, steps), dtype=np.float32)
    rows = np.arange(size)
    markers[rows, first] = 1.0
    markers[rows, second] = 1.0
    a, b = values[rows, first], values[rows, second]
    x = torch.from_numpy(np.stack([values, markers], axis=-1))
    if name == "add":
        return x, torch.from_numpy((a + b)[:, None].astype(np.float32))
    if name == "multiply":
        return x, torch.from_numpy((a * b)[:, None].astype(np.float32))
    return x, torch.from_numpy(np.logical_xor(a > 0.5, b > 0.5).astype(np.int64))


@functools.lru_cache(maxsize=2)
def _cached_mnist(mnist_dir: str | None, verify: bool):
    """One read, check and decompression of the IDX files per process, not one per run."""
    return load_mnist(mnist_dir, verify=verify)


def _mnist_task(name, split, size, seed, mnist_dir, verify):
    mnist = _cached_mnist(None if mnist_dir is None else str(mnist_dir), verify)
    if split == "test":
        images, labels = mnist.test_images, mnist.test_labels
    else:
        cut = len(mnist.train_images) - min(MNIST_VALIDATION_SIZE, len(mnist.train_images) // 10)
        part = slice(None, cut) if split == "train" else slice(cut, None)
        images, labels = mnist.train_images[part], mnist.train_labels[part]
    if size is not None:
        images, labels = images[:size], labels[:size]
    pixels = images.reshape(len(images), -1).astype(np.float32) / 255.0
    if name == "perm_seq_mnist":
        pixels = pixels[:, mnist_permutation(pixels.shape[1], seed)]
    return torch.from_numpy(pixels[:, :, None]), torch.from_numpy(labels.astype(np.int64))


def mnist_permutation(length: int, seed: int) -> np.ndarray:
    """The fixed pixel permutation of permuted sequential MNIST for ``seed``."""
    return np.random.default_rng([seed, 784]).permutation(length)
