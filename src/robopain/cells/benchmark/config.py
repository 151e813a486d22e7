"""Configuration of the sequence benchmark; profiles live in ``profiles/*.toml``."""

from __future__ import annotations

from dataclasses import dataclass

from robopain.cells import VECTOR_CELLS
from robopain.cells.benchmark.tasks import TASKS
from robopain.cells.svdrnn import TIE_BROADENING
from robopain.config import Profiles
from robopain.devices import check_device_setting, check_gpu_share


@dataclass(frozen=True)
class RNNBenchConfig:
    """The grid of cells x tasks x seeds and how each run trains (thesis section 2.3)."""

    cells: tuple[str, ...] = tuple(VECTOR_CELLS)
    """Cells to compare (names of robopain.cells.VECTOR_CELLS)."""
    tasks: tuple[str, ...] = ("add",)
    """Tasks: add, multiply, xor, seq_mnist, perm_seq_mnist."""
    seeds: int = 10
    """Seeds per cell and task (0 .. seeds-1)."""
    epochs: int = 10
    """Training epochs per run."""
    steps: int = 50
    """Sequence length T of the synthetic tasks (MNIST is always 784)."""
    train_size: int = 10000
    """Training sequences of a synthetic task."""
    validation_size: int = 1000
    """Validation sequences of a synthetic task."""
    mnist_size: int | None = None
    """Use only the first N training (and N/10 validation) MNIST images; None: all."""
    batch_size: int = 128
    """Minibatch size."""
    hidden_size: int = 50
    """Units in each of the recurrent layers."""
    layers: int = 2
    """Recurrent layers before the task head."""
    learning_rate: float = 1e-4
    """Adam learning rate."""
    mnist_dir: str | None = None
    """Directory with the MNIST IDX files; None: the mdsdata package."""
    verify_mnist: bool = True
    """Check the MNIST files' canonical MD5 checksums."""
    svdrnn_tie_broadening: float = TIE_BROADENING
    """SVDRNN's ``tie_broadening`` (:func:`robopain.cells.svdrnn.square_svd`): the width of
    its SVD backward pass's broadening, relative to the largest squared singular value;
    0: autograd through the decomposition (non-finite where singular values tie). Part
    of the hash of SVDRNN's runs only."""
    checkpoint_every_batches: int = 0
    """Also save a run's checkpoint within an epoch, after every this many batches (0: after
    each epoch only); an interrupted run resumes from the last one. Not part of a run's hash."""
    checkpoint_steps: int = 0
    """Activation checkpointing of every layer, in chunks of this many steps
    (:attr:`robopain.cells.base.RecurrentCell.checkpoint_steps`; 0: none): far less memory
    for long sequences (SVDRNN on MNIST) at about one more forward pass of time; not part
    of a run's hash."""
    device: str = "auto"
    """Where each run trains: ``auto`` (CUDA when present, else the CPU), ``cpu``, ``cuda`` or
    ``cuda:N`` (:mod:`robopain.devices`). Not part of a run's hash: a run finished on one
    device is reused on another."""
    gpus_per_run: float = 1.0
    """On Ray, the share of a GPU each run asks for when it trains on CUDA (0.25: four runs
    share one GPU); not part of a run's hash."""

    def __post_init__(self) -> None:
        for cell in self.cells:
            if cell not in VECTOR_CELLS:
                raise ValueError(f"cells: unknown cell {cell!r}; choose from {', '.join(VECTOR_CELLS)}")
        for task in self.tasks:
            if task not in TASKS:
                raise ValueError(f"tasks: unknown task {task!r}; choose from {', '.join(TASKS)}")
        if not self.cells or not self.tasks:
            raise ValueError("cells and tasks must not be empty")
        for name in ("seeds", "epochs", "train_size", "validation_size", "batch_size", "hidden_size", "layers"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.steps < 2:
            raise ValueError(f"steps must be >= 2, got {self.steps}")
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")
        check_device_setting(self.device)
        if self.checkpoint_every_batches < 0:
            raise ValueError(
                f"checkpoint_every_batches must be >= 0 (0: per epoch), got {self.checkpoint_every_batches}"
            )
        if self.checkpoint_steps < 0:
            raise ValueError(f"checkpoint_steps must be >= 0 (0: no checkpointing), got {self.checkpoint_steps}")
        if not self.svdrnn_tie_broadening >= 0:
            raise ValueError(f"svdrnn_tie_broadening must be >= 0 (0: exact), got {self.svdrnn_tie_broadening}")
        check_gpu_share(self.gpus_per_run, "gpus_per_run")
        if self.mnist_size is not None and self.mnist_size < 1:
            raise ValueError(f"mnist_size must be >= 1 or None, got {self.mnist_size}")


BENCH_PROFILES = Profiles(
    RNNBenchConfig, {"smoke": "smoke.toml", "paper": "paper.toml"}, package="robopain.cells.benchmark"
)
"""The sequence benchmark's profiles (``cells/benchmark/profiles``); None: the defaults."""
