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
    correlation_steps: int = 1
    """How many consecutive steps of an episode are scored together (with ``correlations``): the
    Mahalanobis distance of the last ``correlation_steps`` steps' residuals, as many as the
    episode has had at its start (:class:`ResidualCorrelation`). 1: each step alone."""
    correlation_rows: int = 50_000
    """The correlations are estimated on whole episodes of the split, drawn with ``seed`` until
    they hold this many transitions (all of them where the split is smaller)."""

    def __post_init__(self) -> None:
        if min(self.hidden, self.epochs, self.batch_size, self.correlation_rows) < 1:
            raise ValueError("noise.hidden, noise.epochs, noise.batch_size and noise.correlation_rows must be >= 1")
        if not isinstance(self.correlations, bool):
            raise ValueError(f"noise.correlations must be true or false, got {self.correlations!r}")
        if self.correlation_steps < 1:
            raise ValueError(f"noise.correlation_steps must be >= 1, got {self.correlation_steps}")
        if self.correlation_steps > 1 and not self.correlations:
            raise ValueError(
                "noise.correlation_steps > 1 scores the residuals' correlations: set noise.correlations=true"
            )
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
    """How the normalised residuals of some state entries vary together on safe data, within a
    step and over the last few steps of an episode.

    ``entries``: the state indices it covers, ``E`` of them (those with a residual of their
    own: not the measured actuation a model reads, whose residual is zero). ``precisions``:
    for ``n = 1 .. steps``, the inverse of the second-moment matrix ``E[w w^T]`` of the
    residuals ``w`` of ``n`` consecutive steps of a safe episode (oldest first, ``float64
    (n E, n E)``). The score of a step is the Mahalanobis distance ``w^T P_n w / (n E)`` of the
    window ending at it, ``n`` the smaller of ``steps`` and the steps its episode has had: about
    1 on safe data, as the plain mean of ``z**2`` is. Over several steps it also accounts for how
    the body's noise carries from one step to the next (the caster's rocking), and adds up the
    evidence of a contact that lasts (a ball resting on the robot or rolling along it).
    """

    def __init__(self, entries: tuple[int, ...], precisions: tuple[Tensor, ...] | list[Tensor]) -> None:
        self.entries = tuple(int(i) for i in entries)
        self.precisions = tuple(torch.as_tensor(p, dtype=torch.float64) for p in precisions)
        size = len(self.entries)
        shapes = [tuple(p.shape) for p in self.precisions]
        if not size or not shapes or shapes != [(n * size, n * size) for n in range(1, len(shapes) + 1)]:
            raise ValueError(
                f"a residual correlation needs >= 1 entry and, for n = 1 .. steps, an (n E, n E) precision "
                f"matrix; got {size} entries and shapes {shapes}"
            )
        if not all(torch.isfinite(p).all() and torch.allclose(p, p.T) for p in self.precisions):
            raise ValueError("a residual correlation's precision matrices must be finite and symmetric")
        self._index = torch.tensor(self.entries, dtype=torch.long)  # the entries, to index residuals with

    @property
    def steps(self) -> int:
        """How many consecutive steps are scored together."""
        return len(self.precisions)

    @classmethod
    def fit(cls, episodes: list[Tensor], entries: tuple[int, ...], steps: int = 1) -> ResidualCorrelation:
        """From the normalised residuals ``(T_i, S)`` of safe episodes, over ``entries`` of them, for
        windows of 1 to ``steps`` consecutive steps within an episode; eigenvalues below
        :data:`EIGENVALUE_FLOOR` of their mean are raised to it."""
        if steps < 1:
            raise ValueError(f"steps must be >= 1, got {steps}")
        rows = [torch.as_tensor(z, dtype=torch.float64)[:, list(entries)] for z in episodes]
        if not all(torch.isfinite(z).all() for z in rows):
            raise ValueError("the safe residuals hold NaN or infinite values; the noise model is broken")
        precisions = []
        for n in range(1, steps + 1):
            windows = [_windows(z, n) for z in rows if len(z) >= n]
            count = sum(len(w) for w in windows)
            size = n * len(entries)
            if count < 2 * size:
                raise ValueError(
                    f"fitting the residual correlation of {len(entries)} entries over {n} steps needs >= {2 * size} "
                    f"windows of safe transitions, got {count}; collect more safe data or lower noise.correlation_steps"
                )
            moment = sum(w.T @ w for w in windows) / count
            eigenvalues, vectors = torch.linalg.eigh(moment)
            floor = EIGENVALUE_FLOOR * max(float(eigenvalues.mean()), torch.finfo(torch.float64).tiny)
            precision = (vectors / eigenvalues.clamp(min=floor)) @ vectors.T
            precisions.append((precision + precision.T) / 2)
        return cls(entries, precisions)

    def _quadratic(self, windows: Tensor) -> Tensor:
        n = windows.shape[-1] // len(self.entries)
        return torch.einsum("bi,ij,bj->b", windows, self.precisions[n - 1], windows) / windows.shape[-1]

    def mean_square(self, residuals: Tensor) -> Tensor:
        """``z^T P_1 z / E`` of normalised residuals ``(B, S)``, each step alone (as if it were its
        episode's first): ``float64 (B,)``."""
        return self._quadratic(residuals.to(torch.float64)[:, self._index])

    def episode_mean_squares(self, residuals: Tensor) -> Tensor:
        """The windowed distance of every step of one episode from its start, residuals ``(T, S)``
        in time order: ``float64 (T,)``."""
        z = residuals.to(torch.float64)[:, self._index]
        out = torch.empty(len(z), dtype=torch.float64)
        first = min(self.steps - 1, len(z))
        for t in range(first):  # the episode's first steps: windows as long as it has had
            out[t] = self._quadratic(z[: t + 1].reshape(1, -1))[0]
        if len(z) >= self.steps:
            out[self.steps - 1 :] = self._quadratic(_windows(z, self.steps))
        return out

    def continue_episode(self, recent: Tensor | None, residual: Tensor) -> tuple[float, Tensor | None]:
        """The windowed distance of one more step of an episode whose last ``steps - 1`` (or fewer)
        steps' residuals over the entries were ``recent`` (``(H, E)``, None at its start), from its
        normalised residual ``(S,)``; and the ``recent`` to pass with its next step."""
        z = residual.to(torch.float64)[self._index][None]
        window = z if recent is None else torch.cat((recent, z))[-self.steps :]
        mean_square = float(self._quadratic(window.reshape(1, -1))[0])
        return mean_square, (window[1 - self.steps :] if self.steps > 1 else None)

    def as_dict(self) -> dict:
        """What :meth:`from_dict` reads (saved in a detector file)."""
        return {"entries": list(self.entries), "precisions": [p.clone() for p in self.precisions]}

    @classmethod
    def from_dict(cls, entry: dict) -> ResidualCorrelation:
        """From :meth:`as_dict` (or a one-step correlation saved with a single ``precision``)."""
        return cls(tuple(entry["entries"]), entry["precisions"] if "precisions" in entry else [entry["precision"]])


def _windows(z: Tensor, steps: int) -> Tensor:
    """Every window of ``steps`` consecutive rows of ``z (T, E)``, each flattened oldest first:
    ``(T - steps + 1, steps E)``."""
    return z.unfold(0, steps, 1).transpose(1, 2).reshape(len(z) - steps + 1, steps * z.shape[1])
