"""The body's own noise: a heteroscedastic model of what the dynamics model cannot predict.

Monte-Carlo dropout measures the *model's* uncertainty (epistemic). Most of the
residual on safe data is the robot's own randomness - wheel-speed noise, slip,
caster chatter - which grows with the commanded speed and vanishes at rest
(aleatoric). :class:`NoiseModel` predicts its variance per state dimension from
``(s_t, a_t)``: a small MLP trained with the Gaussian negative log-likelihood
``log n + r**2 / n`` on the squared residuals ``r**2`` of the (frozen, dropout-off)
dynamics model on safe training transitions (Kendall & Gal, 2017). Units: the
dynamics model's standardised change, so ``n`` is comparable to the belief's
variance ``v`` in :mod:`robopain.detect.detector`. For an ensemble belief the
noise model is fitted to the first member's residuals (slightly larger than those of
the members' mean: conservative). Fitting it to the mean's residuals was measured on
the 15-D ensemble run: 1 false positive and 4 misses against 0 and 4, so it stays.

The noise of one entry is not independent of the others': a wheel's slip moves the
chassis' velocity, its accelerometer's readings over the step and its turn rate
together, and a model's error in one step's acceleration repeats in every sub-step of
an IMU window. :class:`ResidualCorrelation` (``NoiseConfig.correlations``) measures how
the normalised residuals vary together on safe data; the score is then their
Mahalanobis distance, which counts such a shared error once and ranks highest a residual
that breaks the relations the body's own noise keeps, as a push from outside does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import torch
from torch import Tensor, nn

from robopain.data.transitions import TransitionSplit
from robopain.detect.dynamics import DynamicsModel, action_tensor

LOG_VARIANCE_RANGE = (-12.0, 6.0)  # clamp of the predicted log variance (standardised units)
EIGENVALUE_FLOOR = 1e-6
"""Smallest eigenvalue of a residual second-moment matrix, as a fraction of their mean, before
it is inverted (:meth:`ResidualCorrelation.fit`): a relation that safe data never broke still
gives a finite distance."""


@dataclass(frozen=True)
class NoiseConfig:
    """How the noise model is trained."""

    hidden: int = 64
    """Width of the two hidden tanh layers."""
    epochs: int = 15
    """Passes over the training split."""
    batch_size: int = 512
    learning_rate: float = 1e-3
    seed: int = 0
    split: Literal["train", "validation"] = "train"
    """The split of the safe transitions whose residuals it is fitted to: ``train``, those the
    dynamics model was trained on, or ``validation``, held out from its weights (their
    residuals are as large as on new data, where the training split's are smaller)."""
    correlations: bool = False
    """Also fit how the normalised residuals of the state's entries vary together on that split
    (:class:`ResidualCorrelation`), and score their Mahalanobis distance instead of their mean
    square."""
    correlation_rows: int = 50_000
    """At most this many transitions of the split (drawn with ``seed``) estimate the correlations."""

    def __post_init__(self) -> None:
        if min(self.hidden, self.epochs, self.batch_size, self.correlation_rows) < 1:
            raise ValueError("noise.hidden, noise.epochs, noise.batch_size and noise.correlation_rows must be >= 1")
        if not isinstance(self.correlations, bool):
            raise ValueError(f"noise.correlations must be true or false, got {self.correlations!r}")
        if self.split not in ("train", "validation"):
            raise ValueError(f"noise.split must be 'train' or 'validation', got {self.split!r}")
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"noise.learning_rate must be a finite number > 0, got {self.learning_rate}")


class NoiseModel(nn.Module):
    """``(s_t, a_t) -> n(s_t, a_t)``, variance of each standardised state change ``(B, S)``.

    Its input is the dynamics model's feature vector (``feature_size`` values).
    """

    def __init__(self, state_size: int, feature_size: int, hidden: int = 64) -> None:
        super().__init__()
        self.state_size, self.feature_size, self.hidden = state_size, feature_size, hidden
        self.net = nn.Sequential(
            nn.Linear(feature_size, hidden),
            nn.Tanh(),
            nn.Linear(hidden, hidden),
            nn.Tanh(),
            nn.Linear(hidden, state_size),
        )

    def log_variance(self, features: Tensor) -> Tensor:
        return self.net(features).clamp(*LOG_VARIANCE_RANGE)

    def forward(self, features: Tensor) -> Tensor:
        """Variance ``(B, S)`` from the dynamics model's input features ``(B, S + A)``."""
        return self.log_variance(features).exp()


def fit_noise_model(dynamics: DynamicsModel, train: TransitionSplit, config: NoiseConfig) -> NoiseModel:
    """Train a :class:`NoiseModel` on the residuals of ``dynamics`` over safe ``train`` transitions."""
    torch.manual_seed(config.seed)
    generator = torch.Generator().manual_seed(config.seed)
    state = torch.as_tensor(train.state, dtype=torch.float32)
    action = action_tensor(train.action)
    next_state = torch.as_tensor(train.next_state, dtype=torch.float32)
    with torch.no_grad():
        features = dynamics.features(state, action, next_state)
        target = dynamics.standardised_delta(state, next_state)
        predicted = dynamics.predict_standardised(state, action, stochastic=False, next_state=next_state)[0]
        squared = (target - predicted) ** 2
    model = NoiseModel(dynamics.state_size, dynamics.feature_size, config.hidden)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    for _ in range(config.epochs):
        for rows in torch.randperm(len(action), generator=generator).split(config.batch_size):
            log_variance = model.log_variance(features[rows])
            loss = (log_variance + squared[rows] * torch.exp(-log_variance)).mean()
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
    return model.eval()


class ResidualCorrelation:
    """How the normalised residuals of some state entries vary together on safe data.

    ``entries``: the state indices it covers, ``E`` of them (those with a residual of their
    own: not the measured actuation a model reads, whose residual is zero); ``precision``:
    the inverse of their second-moment matrix ``E[z z^T]`` on safe transitions,
    ``float64 (E, E)``. :meth:`mean_square` is the Mahalanobis distance ``z^T P z / E`` of
    each transition, about 1 on safe data as the plain mean of ``z**2`` is.
    """

    def __init__(self, entries: tuple[int, ...], precision: Tensor) -> None:
        precision = torch.as_tensor(precision, dtype=torch.float64)
        self.entries = tuple(int(i) for i in entries)
        if not self.entries or precision.shape != (len(self.entries), len(self.entries)):
            raise ValueError(
                f"a residual correlation needs >= 1 entry and an (E, E) precision matrix; got {len(self.entries)} "
                f"entries and shape {tuple(precision.shape)}"
            )
        if not (torch.isfinite(precision).all() and torch.allclose(precision, precision.T)):
            raise ValueError("a residual correlation's precision matrix must be finite and symmetric")
        self.precision = precision

    @classmethod
    def fit(cls, residuals: Tensor, entries: tuple[int, ...]) -> ResidualCorrelation:
        """From normalised residuals ``(N, S)`` of safe transitions, over ``entries`` of them;
        eigenvalues below :data:`EIGENVALUE_FLOOR` of their mean are raised to it."""
        z = torch.as_tensor(residuals, dtype=torch.float64)[:, list(entries)]
        if len(z) < 2 * z.shape[1]:
            raise ValueError(
                f"fitting the residual correlation of {z.shape[1]} entries needs >= {2 * z.shape[1]} safe "
                f"transitions, got {len(z)}; collect more safe data or set noise.correlations=false"
            )
        if not torch.isfinite(z).all():
            raise ValueError("the safe residuals hold NaN or infinite values; the noise model is broken")
        eigenvalues, vectors = torch.linalg.eigh(z.T @ z / len(z))
        floor = EIGENVALUE_FLOOR * max(float(eigenvalues.mean()), torch.finfo(torch.float64).tiny)
        precision = (vectors / eigenvalues.clamp(min=floor)) @ vectors.T
        return cls(entries, (precision + precision.T) / 2)

    def mean_square(self, residuals: Tensor) -> Tensor:
        """``z^T P z / E`` of normalised residuals ``(B, S)``: ``float64 (B,)``."""
        z = residuals.to(torch.float64)[:, list(self.entries)]
        return torch.einsum("bi,ij,bj->b", z, self.precision, z) / len(self.entries)

    def as_dict(self) -> dict:
        """What :meth:`from_dict` reads (saved in a detector file)."""
        return {"entries": list(self.entries), "precision": self.precision.clone()}

    @classmethod
    def from_dict(cls, entry: dict) -> ResidualCorrelation:
        return cls(tuple(entry["entries"]), entry["precision"])
