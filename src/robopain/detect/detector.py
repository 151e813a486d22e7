"""PerturbationDetector: flags transitions the robot's belief about its body cannot explain.

For each transition ``(s_t, a_t, s_{t+1})`` a belief (Monte-Carlo dropout over a
dynamics model, or an ensemble; :mod:`robopain.detect.belief`) gives the mean
``E`` and variance ``V`` of the predicted next state. With ``c`` the typical
one-step change of each state dimension (the model's ``delta_std``), the residual
is ``delta = (E - s_{t+1}) / c`` and the variance ``v = V / c**2`` (dimensionless).
Two scores:

* ``"thesis"`` (eqs 3.3-3.4): ``tau_i = exp(|delta_i| - 2 v_i)``, score ``||tau||_2``
  (computed in log space, so huge perturbations give large finite scores).
* ``"normalised"``: ``z_i**2 = delta_i**2 / (v_i + n_i(s_t, a_t))``, where ``n_i`` is the
  body's own noise (a heteroscedastic model fitted on safe data by
  :meth:`PerturbationDetector.fit_noise`, :mod:`robopain.detect.noise`); the step
  score is ``d_t = sqrt(mean_i z_i**2)`` (about 1 on safe data), smoothed over time
  by ``e_t = alpha * d_t + (1 - alpha) * e_{t-1}`` (``alpha = 1``: no smoothing). With
  the residuals' correlations fitted too (``NoiseConfig.correlations``,
  :class:`~robopain.detect.noise.ResidualCorrelation`), ``d_t = sqrt(z^T P z / E)``, the
  Mahalanobis distance over the ``E`` entries that have a residual, or over the residuals
  of the episode's last few steps together (``NoiseConfig.correlation_steps``).

A running score carries memory from one step of an episode to the next (the smoothed
score, the recent residuals): :class:`RunningScore` holds one episode's.

A transition is flagged when its score exceeds the detector's threshold. Two ways
to choose it (:mod:`robopain.detect.calibration`): the thesis' rule (just above
the largest score on collision-free evaluation trajectories, which needs ground
truth) and ours, from safe trajectories only.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from torch import Tensor

from robopain.atomic import write_bytes_atomic
from robopain.bodies import Body, body_from_metadata
from robopain.data.transitions import TransitionSplit
from robopain.detect.belief import Belief, EnsembleBelief, MCDropoutBelief, PointBelief
from robopain.detect.dynamics import (
    DynamicsModel,
    action_tensor,
    model_entry,
    model_from_entry,
    read_checkpoint,
)
from robopain.detect.noise import NoiseConfig, NoiseModel, ResidualCorrelation, fit_noise_model

ScoreKind = Literal["thesis", "normalised"]
SCORE_KINDS: tuple[ScoreKind, ...] = ("thesis", "normalised")
BeliefKind = Literal["sampled", "point"]
BELIEF_KINDS: tuple[BeliefKind, ...] = ("sampled", "point")
FORMAT = "robopain.detector/1"


@dataclass(frozen=True)
class DetectorSettings:
    """How a detector scores transitions."""

    score: ScoreKind = "normalised"
    """``thesis`` (eqs 3.3-3.4) or ``normalised`` (variance-normalised, smoothed)."""
    passes: int = 64
    """Stochastic forward passes of a Monte-Carlo-dropout belief."""
    smoothing: float = 1.0
    """``alpha`` of the exponential smoothing of the normalised score (1: none; a hit is
    a one-step spike, so smoothing lowers it as much as the noise - see the README)."""
    batch_size: int = 512
    """Transitions per batched belief call when scoring many at once."""
    belief: BeliefKind = "sampled"
    """``sampled``: Monte-Carlo dropout over one model, the spread of an ensemble over
    several (eqs 3.1-3.2); ``point``: the models' dropout-off prediction with no
    variance of its own (:class:`robopain.detect.belief.PointBelief`)."""

    def __post_init__(self) -> None:
        if self.score not in SCORE_KINDS:
            raise ValueError(f"score must be one of {SCORE_KINDS}, got {self.score!r}")
        if self.belief not in BELIEF_KINDS:
            raise ValueError(f"belief must be one of {BELIEF_KINDS}, got {self.belief!r}")
        if self.passes < 2:
            raise ValueError(f"passes must be >= 2, got {self.passes}")
        if not 0 < self.smoothing <= 1:
            raise ValueError(f"smoothing must be in (0, 1], got {self.smoothing}")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")


@dataclass
class RunningScore:
    """What the running score of one episode carries to its next step: the smoothed score and the
    recent steps' residuals over the correlation's entries (``float64 (H, E)``); both None at the
    episode's start."""

    smoothed: float | None = None
    recent: Tensor | None = None


class PerturbationDetector:
    """Scores transitions against a belief; streaming (:meth:`step`) or batched (:meth:`score_trajectory`)."""

    def __init__(self, belief: Belief, settings: DetectorSettings | None = None) -> None:
        self.belief = belief
        self.settings = settings or DetectorSettings()
        self.noise_model: NoiseModel | None = None  # n_i(s, a), see fit_noise
        #: How the noise model was fitted (saved with it; None: unknown, from an older file)
        self.noise_config: NoiseConfig | None = None
        #: How the normalised residuals vary together on safe data (None: scored as independent)
        self.correlation: ResidualCorrelation | None = None
        self.threshold: float = math.inf
        self.threshold_info: dict[str, Any] = {}
        #: What the detector was built for, e.g. ``{"body": "dodgeball", "env": <DodgeBallBody
        #: as a dict>}`` (saved with it; a detector saved without ``body`` is Dodge Ball's).
        self.metadata: dict[str, Any] = {}
        self._running = RunningScore()

    @classmethod
    def from_models(cls, models: list[DynamicsModel], settings: DetectorSettings | None = None):
        """MC dropout over one model or an ensemble over several (``belief="sampled"``), or their
        point prediction (``belief="point"``)."""
        settings = settings or DetectorSettings()
        if settings.belief == "point":
            belief = PointBelief(models)
        elif len(models) == 1:
            belief = MCDropoutBelief(models[0], settings.passes)
        else:
            belief = EnsembleBelief(models)
        return cls(belief, settings)

    # --- scoring -------------------------------------------------------------------
    def _standardised(self, state: Tensor, action: Tensor, next_state: Tensor) -> tuple[Tensor, Tensor]:
        """Residual ``delta`` and belief variance ``v``, both ``float64 (B, S)``, dimensionless."""
        mean, variance = self.belief(state, action, next_state)
        scale = self.belief.scale.to(torch.float64)
        delta = (mean.to(torch.float64) - next_state.to(torch.float64)) / scale
        return delta, variance.to(torch.float64) / scale**2

    @torch.no_grad()
    def _noise(self, state: Tensor, action: Tensor, next_state: Tensor) -> Tensor:
        if self.noise_model is None:
            raise RuntimeError(
                "the normalised score needs the body's noise model: call fit_noise(safe_train_split) first"
            )
        features = self.belief.models()[0].features(state, action, next_state)
        return self.noise_model(features).to(torch.float64)

    def normalised_residuals(self, state: Tensor, action: Tensor, next_state: Tensor) -> Tensor:
        """``z = delta / sqrt(v + n)`` of each entry, ``float64 (B, S)``: the residual in units of
        the belief's and the body's noise together (needs the noise model)."""
        delta, variance = self._standardised(state, action, next_state)
        return delta / (variance + self._noise(state, action, next_state)).sqrt()

    def _residuals(self, state: Tensor, action: Tensor, next_state: Tensor) -> Tensor:
        """:meth:`normalised_residuals` of many transitions, ``batch_size`` at a time."""
        size = self.settings.batch_size
        parts = [
            self.normalised_residuals(state[i : i + size], action[i : i + size], next_state[i : i + size])
            for i in range(0, len(action), size)
        ]
        return torch.cat(parts) if parts else torch.zeros(0, self.belief.state_size, dtype=torch.float64)

    @property
    def remembers_residuals(self) -> bool:
        """Whether a step's score also reads the residuals of the steps before it in its episode."""
        return self.settings.score != "thesis" and self.correlation is not None and self.correlation.steps > 1

    def raw_scores(self, state, action, next_state) -> np.ndarray:
        """Unsmoothed per-transition scores ``float64 (B,)`` of batched arrays ``(B, S), (B,), (B, S)``,
        each transition scored alone (as the first of its episode: with residual correlations over
        several steps, :meth:`score_trajectories` and :meth:`running_scores` score it in its episode)."""
        state, action, next_state = _as_tensors(state, action, next_state)
        if self.settings.score == "normalised":
            z = self._residuals(state, action, next_state)
            mean_square = (z**2).mean(-1) if self.correlation is None else self.correlation.mean_square(z)
            return mean_square.sqrt().numpy()
        out = []
        for start in range(0, len(action), self.settings.batch_size):
            rows = slice(start, start + self.settings.batch_size)
            delta, variance = self._standardised(state[rows], action[rows], next_state[rows])
            log_norm = 0.5 * torch.logsumexp(2 * (delta.abs() - 2 * variance), dim=-1)
            out.append(torch.exp(log_norm.clamp(max=700.0)))
        return torch.cat(out).numpy() if out else np.zeros(0)

    def running_scores(self, state, action, next_state, episodes: Sequence[RunningScore]) -> np.ndarray:
        """Running scores ``float64 (B,)`` of ``B`` transitions, each the next step of its own episode,
        whose memory ``episodes[i]`` it updates (a fresh :class:`RunningScore` at an episode's start);
        the streaming path of :meth:`step` and of a vector env's reward."""
        count = len(np.asarray(action))
        if len(episodes) != count:
            raise ValueError(f"{count} transitions but {len(episodes)} episode memories")
        if self.remembers_residuals:
            residuals = self._residuals(*_as_tensors(state, action, next_state))
            raw = np.empty(len(episodes))
            for i, episode in enumerate(episodes):
                mean_square, episode.recent = self.correlation.continue_episode(episode.recent, residuals[i])
                raw[i] = math.sqrt(mean_square)
        else:
            raw = self.raw_scores(state, action, next_state)
        for i, episode in enumerate(episodes):
            raw[i] = episode.smoothed = float(self.smooth(raw[i : i + 1], episode.smoothed)[0])
        return raw

    @property
    def smooths(self) -> bool:
        """Whether the running score differs from the raw one (normalised score with smoothing < 1)."""
        return self.settings.score != "thesis" and self.settings.smoothing != 1

    def smooth(self, raw: np.ndarray, previous: float | None = None) -> np.ndarray:
        """The running score of one trajectory's raw scores (identity for the thesis score)."""
        if not self.smooths:
            return np.asarray(raw, dtype=np.float64)
        alpha = self.settings.smoothing
        out = np.empty(len(raw))
        value = previous
        for t, x in enumerate(raw):
            value = x if value is None else alpha * x + (1 - alpha) * value
            out[t] = value
        return out

    def score_trajectory(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Running scores ``(T,)`` of one trajectory: ``states (T+1, S)``, ``actions (T,)``."""
        return self.score_trajectories([(states, actions)])[0]

    def score_trajectories(self, trajectories: list[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
        """:meth:`score_trajectory` of many trajectories with one batched belief pass."""
        if not trajectories:
            return []
        states = np.concatenate([np.asarray(s[:-1], dtype=np.float32) for s, _ in trajectories])
        next_states = np.concatenate([np.asarray(s[1:], dtype=np.float32) for s, _ in trajectories])
        actions = np.concatenate([np.asarray(a) for _, a in trajectories])
        bounds = np.cumsum([0] + [len(a) for _, a in trajectories])
        episodes = list(zip(bounds[:-1], bounds[1:], strict=True))
        if self.remembers_residuals:
            residuals = self._residuals(*_as_tensors(states, actions, next_states))
            raw = [self.correlation.episode_mean_squares(residuals[a:b]).sqrt().numpy() for a, b in episodes]
        else:
            scores = self.raw_scores(states, actions, next_states)
            raw = [scores[a:b] for a, b in episodes]
        return [self.smooth(r) for r in raw]

    # --- streaming -----------------------------------------------------------------
    def reset(self) -> None:
        """Forget the running score (call at every episode start)."""
        self._running = RunningScore()

    def step(self, state, action, next_state) -> tuple[float, bool]:
        """Score one transition of the current episode: ``(running score, flagged)``."""
        batch = (np.asarray(state)[None], np.asarray(action)[None], np.asarray(next_state)[None])
        score = float(self.running_scores(*batch, [self._running])[0])
        return score, score > self.threshold

    def env_config(self) -> Body:
        """The body the detector was calibrated on (:func:`robopain.bodies.body_from_metadata`:
        Dodge Ball's defaults for a detector saved without it)."""
        return body_from_metadata(self.metadata)

    # --- calibration helpers ---------------------------------------------------------
    def fit_noise(self, train: TransitionSplit, config: NoiseConfig | None = None) -> NoiseModel:
        """Fit the body's noise model ``n_i(s, a)`` on safe transitions (normalised score): the
        training split, or a split held out from the dynamics model (:class:`NoiseConfig`'s ``split``).
        ``config`` None: the settings the current noise model was fitted with, else the defaults.
        With ``config.correlations`` the residuals' correlations are fitted on the same split
        afterwards (:meth:`fit_correlation`), else the detector scores the entries as independent."""
        self.noise_config = config or self.noise_config or NoiseConfig()
        self.correlation = None
        self.noise_model = fit_noise_model(self.belief.models()[0], train, self.noise_config)
        if self.noise_config.correlations:
            self.fit_correlation(train)
        return self.noise_model

    @torch.no_grad()
    def fit_correlation(self, safe: TransitionSplit) -> ResidualCorrelation:
        """Fit :attr:`correlation` on the normalised residuals of whole safe episodes (drawn with the
        noise settings' seed until they hold ``correlation_rows`` transitions), over every entry but
        the measured actuation the models read (their residual is zero), for windows of up to
        ``correlation_steps`` steps."""
        config = self.noise_config or NoiseConfig()
        every, episodes, total = safe.trajectories(), [], 0
        for index in np.random.default_rng(config.seed).permutation(len(every)):
            if total >= config.correlation_rows:
                break
            episodes.append(every[index])
            total += every[index].stop - every[index].start
        rows = np.concatenate([np.arange(e.start, e.stop) for e in episodes]) if episodes else np.zeros(0, int)
        residuals = self._residuals(*_as_tensors(safe.state[rows], safe.action[rows], safe.next_state[rows]))
        bounds = np.cumsum([0] + [e.stop - e.start for e in episodes])
        measured = set(self.belief.models()[0].measured)
        entries = tuple(i for i in range(self.belief.state_size) if i not in measured)
        per_episode = [residuals[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        self.correlation = ResidualCorrelation.fit(per_episode, entries, config.correlation_steps)
        return self.correlation

    def set_threshold(self, threshold: float, info: dict[str, Any] | None = None) -> None:
        """Flag scores above ``threshold``; ``info`` records how it was chosen."""
        if not (math.isfinite(threshold) and threshold > 0):
            raise ValueError(f"threshold must be a finite number > 0, got {threshold}")
        self.threshold = float(threshold)
        self.threshold_info = dict(info or {})

    @property
    def calibrated(self) -> bool:
        """Whether a threshold was set (:meth:`set_threshold`): an uncalibrated detector flags nothing."""
        return math.isfinite(self.threshold)

    # --- persistence -----------------------------------------------------------------
    def fingerprint(self) -> str:
        """SHA-256 of everything that decides the flags (weights, noise model, settings, threshold)."""
        digest = hashlib.sha256(json.dumps([asdict(self.settings), self.threshold], sort_keys=True).encode())
        modules = [*self.belief.models(), *([self.noise_model] if self.noise_model is not None else [])]
        for module in modules:
            for name, tensor in module.state_dict().items():
                digest.update(name.encode())
                digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
        if self.correlation is not None:
            digest.update(json.dumps(self.correlation.entries).encode())
            for precision in self.correlation.precisions:
                digest.update(precision.contiguous().numpy().tobytes())
        return digest.hexdigest()

    def save(self, path: str | Path) -> Path:
        """Write the detector (models, noise model, settings, threshold) atomically."""
        noise = self.noise_model
        payload = {
            "format": FORMAT,
            "settings": asdict(self.settings),
            "models": [model_entry(m) for m in self.belief.models()],
            "noise_model": None
            if noise is None
            else {
                "hidden": noise.hidden,
                "state_dict": noise.state_dict(),
                "config": None if self.noise_config is None else asdict(self.noise_config),
                "correlation": None if self.correlation is None else self.correlation.as_dict(),
            },
            "threshold": self.threshold,
            "threshold_info": self.threshold_info,
            "metadata": self.metadata,
        }
        return write_bytes_atomic(path, lambda handle: torch.save(payload, handle))

    @classmethod
    def load(cls, path: str | Path) -> PerturbationDetector:
        """Read a detector written by :meth:`save`; a file that does not hold one (damaged,
        other keys, invalid settings, weights of the wrong shapes, a threshold that is neither
        a finite number > 0 nor ``inf``, the threshold of a detector never calibrated) is a
        ValueError naming it. :attr:`calibrated` says whether it has a threshold."""
        hint = "calibrate it again (robopain detect run)"
        payload = read_checkpoint(path, FORMAT, "detector", hint)
        try:
            models = [model_from_entry(entry) for entry in payload["models"]]
            if not models:
                raise ValueError("it holds no dynamics model")
            detector = cls.from_models(models, DetectorSettings(**payload["settings"]))
            if payload["noise_model"] is not None:
                noise = NoiseModel(models[0].state_size, models[0].feature_size, payload["noise_model"]["hidden"])
                noise.load_state_dict(payload["noise_model"]["state_dict"])
                detector.noise_model = noise.eval()
                fitted = payload["noise_model"].get("config")  # absent in files from before it was saved
                detector.noise_config = None if fitted is None else NoiseConfig(**fitted)
                correlation = payload["noise_model"].get("correlation")  # absent in files from before it existed
                if correlation is not None:
                    detector.correlation = ResidualCorrelation.from_dict(correlation)
                    entries = detector.correlation.entries
                    if not 0 <= min(entries) <= max(entries) < models[0].state_size:
                        raise ValueError("its residual correlation covers entries its models do not have")
            elif detector.settings.score == "normalised":
                raise ValueError("its normalised score has no noise model")
            threshold = payload["threshold"]
            if threshold == math.inf:  # saved before calibration: flags nothing until calibrated
                detector.threshold_info = dict(payload["threshold_info"])
            else:
                detector.set_threshold(threshold, payload["threshold_info"])
            metadata = payload.get("metadata", {})
            if not isinstance(metadata, dict):
                raise ValueError(f"its metadata is {type(metadata).__name__}, not a dict")
            detector.metadata = metadata
        except (KeyError, TypeError, ValueError, RuntimeError) as error:  # RuntimeError: load_state_dict
            what = f"missing key {error}" if isinstance(error, KeyError) else str(error).splitlines()[0]
            raise ValueError(f"{path} is not a valid detector file ({what}); {hint}") from error
        finite = all(torch.isfinite(t).all() for m in detector.belief.models() for t in m.state_dict().values())
        if not finite:
            raise ValueError(f"{path} is not a valid detector file (its weights hold NaN or infinite values); {hint}")
        return detector


def _as_tensors(state, action, next_state) -> tuple[Tensor, Tensor, Tensor]:
    state = torch.as_tensor(np.asarray(state, dtype=np.float32))
    next_state = torch.as_tensor(np.asarray(next_state, dtype=np.float32))
    action = action_tensor(action)
    if state.ndim != 2 or state.shape != next_state.shape or action.shape[:1] != state.shape[:1]:
        raise ValueError(
            f"expected state (B, S), action (B,) or (B, A), next_state (B, S); got {tuple(state.shape)}, "
            f"{tuple(action.shape)}, {tuple(next_state.shape)}"
        )
    if not (torch.isfinite(state).all() and torch.isfinite(next_state).all()):
        raise ValueError("state and next_state must be finite: they hold NaN or infinite values (unstable physics?)")
    return state, action, next_state
