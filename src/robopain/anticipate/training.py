"""Training the collision anticipator on detector-labelled videos (thesis 4.3).

Labels: frame ``t`` of a video is positive when the perturbation detector's flag
rises later in the episode (within ``horizon`` frames;
:func:`~robopain.anticipate.anticipator.future_collision_labels`). Nothing here
reads ground truth - :class:`~robopain.anticipate.videos.Video` does not carry it.

* ``stateful``: batches of whole videos (padded to the longest, padding masked out),
  run frame by frame from a zero state, cross entropy on every frame,
  backpropagation through all steps (no truncation; gradients unclipped by
  default, as the thesis).
* ``window``: every epoch samples ``window_frames`` frames of each training video;
  each sample is the window of frames ending there, run from a zero state.

Adam; after every epoch the per-frame loss and accuracy on the validation videos
(against the detector's labels) are recorded, and the weights of the epoch with the
best validation accuracy are kept.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from robopain.anticipate.anticipator import (
    AnticipatorSpec,
    CollisionAnticipator,
    Mode,
    flag_onsets,
    future_collision_labels,
)
from robopain.anticipate.videos import Video
from robopain.data.transitions import Progress
from robopain.devices import module_device, resolve_device


@dataclass(frozen=True)
class AnticipationTrainConfig:
    """How an anticipator is trained."""

    epochs: int = 8
    """Passes over the training videos."""
    batch_videos: int = 2
    """Videos per batch (stateful) / videos whose sampled windows form a batch (window).
    Small batches: the anticipator needs many updates more than large ones (README)."""
    learning_rate: float = 2e-3
    """Adam's step size."""
    horizon: int | None = None
    """Label horizon in frames (None: a collision anywhere later in the episode)."""
    window: int = 5
    """Frames of the sliding-window baseline (Sur & Ben Amor: 5)."""
    window_frames: int = 24
    """Window mode: frames sampled per training video per epoch."""
    grad_clip: float = 0.0
    """Clip the gradient norm to this (0: no clipping, as the thesis)."""
    seed: int = 0
    """Seed of the initialisation, batch order, window samples and dropout."""

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_videos", "window", "window_frames"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.learning_rate <= 0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")
        if self.horizon is not None and self.horizon < 1:
            raise ValueError(f"horizon must be >= 1 or None, got {self.horizon}")
        if self.grad_clip < 0:
            raise ValueError(f"grad_clip must be >= 0, got {self.grad_clip}")


@dataclass
class TrainedAnticipator:
    model: CollisionAnticipator
    history: list[dict[str, float]] = field(default_factory=list)
    best_epoch: int = 0
    seconds: float = 0.0

    def info(self, config: AnticipationTrainConfig) -> dict[str, Any]:
        return {
            "history": self.history,
            "best_epoch": self.best_epoch,
            "seconds": self.seconds,
            "train": asdict(config),
        }


def detector_labels(video: Video, horizon: int | None = None) -> np.ndarray:
    """Self-supervised labels of one video: bool ``(T,)``, a detector flag rising later."""
    return future_collision_labels(flag_onsets(video.flag), horizon)


def _padded_frames(videos: list[Video]) -> torch.Tensor:
    """Frames ``uint8 (T, B, H, W, 3)`` of a batch, zeros after each video's end (T: the longest)."""
    frames = np.zeros((max(len(v) for v in videos), len(videos), *videos[0].frames.shape[1:]), dtype=np.uint8)
    for b, video in enumerate(videos):
        frames[: len(video), b] = video.frames
    return torch.from_numpy(frames)


def _padded_labels(videos: list[Video], horizon: int | None) -> tuple[torch.Tensor, torch.Tensor]:
    """Detector labels ``int64 (T, B)`` and the mask of real frames ``bool (T, B)`` of a batch."""
    labels = np.zeros((max(len(v) for v in videos), len(videos)), dtype=np.int64)
    mask = np.zeros(labels.shape, dtype=bool)
    for b, video in enumerate(videos):
        labels[: len(video), b] = detector_labels(video, horizon)
        mask[: len(video), b] = True
    return torch.from_numpy(labels), torch.from_numpy(mask)


def _window_batch(videos: list[Video], config: AnticipationTrainConfig, rng: np.random.Generator):
    """Sampled frame indices per video, their labels; as (video, steps, labels) triples."""
    out = []
    for video in videos:
        steps = np.sort(rng.choice(len(video), size=min(config.window_frames, len(video)), replace=False))
        out.append((video, steps, detector_labels(video, config.horizon)[steps]))
    return out


def _window_loss(model: CollisionAnticipator, batch) -> torch.Tensor:
    losses, count, device = [], 0, module_device(model)
    for video, steps, labels in batch:
        frames = torch.from_numpy(video.frames)[:, None].to(device)
        logits = model.window_logits(frames, torch.from_numpy(steps))[:, 0]
        losses.append(F.cross_entropy(logits, torch.from_numpy(labels).long().to(device), reduction="sum"))
        count += len(steps)
    return torch.stack(losses).sum() / count


@torch.no_grad()
def predict_videos(model: CollisionAnticipator, videos: list[Video], batch_videos: int = 8) -> list[np.ndarray]:
    """``P(collision)`` of every frame of every video (``float (T,)`` each), in ``model.mode``,
    computed on the model's device."""
    was_training = model.training
    model.eval()
    out: list[np.ndarray] = []
    device = module_device(model)
    try:
        for start in range(0, len(videos), batch_videos):
            chunk = videos[start : start + batch_videos]
            frames = _padded_frames(chunk).to(device)
            logits = model(frames)[0] if model.mode == "stateful" else model.window_logits(frames)
            probability = torch.softmax(logits, -1)[..., 1].cpu().numpy()
            out += [probability[: len(v), b] for b, v in enumerate(chunk)]
    finally:
        model.train(was_training)
    return out


def _validate(model: CollisionAnticipator, videos: list[Video], horizon: int | None) -> tuple[float, float]:
    """Per-frame cross entropy and accuracy against the detector's labels."""
    probabilities = np.concatenate(predict_videos(model, videos))
    labels = np.concatenate([detector_labels(v, horizon) for v in videos])
    p = np.clip(np.where(labels, probabilities, 1 - probabilities), 1e-7, 1)
    return float(-np.log(p).mean()), float(np.mean((probabilities > 0.5) == labels))


def train_anticipator(
    train: list[Video],
    validation: list[Video],
    spec: AnticipatorSpec,
    mode: Mode,
    config: AnticipationTrainConfig,
    progress: Progress | None = None,
    device: str = "auto",
) -> TrainedAnticipator:
    """Train one anticipator (``mode`` stateful or window) on detector-labelled videos, on
    ``device`` (:mod:`robopain.devices`); the trained model comes back on the CPU."""
    if not train or not validation:
        raise ValueError("training needs at least one training and one validation video")
    on = resolve_device(device)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    model = CollisionAnticipator(spec, mode, config.window).to(on)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    result = TrainedAnticipator(model)
    best_accuracy, best_state = -1.0, None
    start = time.perf_counter()
    for epoch in range(1, config.epochs + 1):
        model.train()
        order = rng.permutation(len(train))
        batches = [order[i : i + config.batch_videos] for i in range(0, len(order), config.batch_videos)]
        total, frames_seen = 0.0, 0
        for indices in batches:
            videos = [train[i] for i in indices]
            if mode == "stateful":
                frames = _padded_frames(videos).to(on)
                labels, mask = (t.to(on) for t in _padded_labels(videos, config.horizon))
                logits, _ = model(frames)
                loss = F.cross_entropy(logits[mask], labels[mask])
                count = int(mask.sum())
            else:
                batch = _window_batch(videos, config, rng)
                loss = _window_loss(model, batch)
                count = sum(len(steps) for _, steps, _ in batch)
            optimiser.zero_grad()
            loss.backward()
            if config.grad_clip:
                torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
            optimiser.step()
            total += loss.item() * count
            frames_seen += count
        validation_loss, validation_accuracy = _validate(model, validation, config.horizon)
        result.history.append(
            {
                "epoch": epoch,
                "train_loss": total / frames_seen,
                "validation_loss": validation_loss,
                "validation_accuracy": validation_accuracy,
                "seconds": time.perf_counter() - start,
            }
        )
        if validation_accuracy > best_accuracy:
            best_accuracy, result.best_epoch = validation_accuracy, epoch
            best_state = {k: v.clone() for k, v in model.state_dict().items()}
        if progress:
            progress(f"train {mode} anticipator", epoch, config.epochs)
    model.load_state_dict(best_state)
    model.to("cpu").eval()
    result.seconds = time.perf_counter() - start
    return result
