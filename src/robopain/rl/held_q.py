"""Held-action Q: which action, held from now on, the robot expects to hurt it least, learned from its own pain.

An approximate policy iteration over *held actions* (the options "drive with action
``a`` for the next ``horizon`` control steps"), with Monte-Carlo targets:

    Q(s, a) = P(some control step hurts within ``horizon`` steps | the robot sees s, then holds a)

where "a step hurts" reads the training env's reward only: it is negative (the
perturbation detector's pain, :class:`robopain.rl.rewards.VecIntrinsicReward`; or,
for the ground-truth upper bound, the simulator's ``-1`` per hit). The policy acts
greedily on it: every ``action_repeat`` control steps it picks the action whose hold
it expects least painful (keeping its last action unless another is safer by
``switch_margin``) and re-decides at the next decision. This is a rollout policy in
Bertsekas' sense: with an exact Q it would do at least as well as every constant plan.

Training runs in ``rounds``. In each, the envs alternate between *free play* (a
random number of decisions, up to ``explore_decisions``, acting as the behaviour
policy: in the first round a random action per decision, kept with probability 1/2;
later the greedy policy with probability ``epsilon`` of a random action) and a
*commitment*: a uniformly drawn action held long enough that each of its first
``samples_per_hold`` decisions is followed by ``horizon`` steps of it (or by the
episode's end). Each of those decisions is one training sample, ``(observation,
action, whether any of the next horizon steps hurt)``; its label is exact for "hold a
from s" whatever the behaviour before it, so every round's samples stay valid. After each
round the network (the thesis' variant-1 CNN, :mod:`robopain.rl.networks`, one output
per action) is fitted by binary cross-entropy on all samples so far, its output the
log-odds of *not* being hurt; :class:`HeldQAgent` grades it. Collection renders only the
camera frames some decision will read (the two at each decision that reads its
observation: a sample, the greedy policy), through
:meth:`robopain.sim.camera_env.CameraEnv.want_camera_frame`; the samples are the same as
with every frame rendered, at about half the cost per step. Two options change what the
rounds see: ``curriculum_balls``, a curriculum over the number of balls (the first rounds'
episodes have fewer), and ``frame_stack``, frames further apart in time
(:mod:`robopain.rl.frame_stack`; every frame is then rendered).

Optionally, from round ``improve_from_round`` on, training turns into policy iteration:
a commitment holds its drawn action for one decision only and then follows the greedy
policy of the network fitted after the round before, so a label says whether a step
hurts within ``horizon`` steps of "take a now, then act as that policy does":

    Q_k(s, a) = P(some control step hurts within ``horizon`` steps | s, a for one decision, then pi_{k-1})

and each fit trains on the samples of the last ``improve_window`` rounds only (the
earlier ones describe other policies). Acting greedily on Q_k improves on pi_{k-1}
(the rollout argument again), while held actions alone can express no plan that
changes its mind.

Files in ``out_dir``: ``samples.npz`` (the samples so far, plain arrays), and
``checkpoint.pt`` (settings, network, optimiser and counters, written after every
round's fit; a rerun with the same settings resumes after the last finished round, and
one with more rounds of the same length continues a finished run, also into policy
iteration after the rounds it finished), and ``progress.csv``
(one row per round, :data:`PROGRESS_COLUMNS`).
"""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnv

from robopain.atomic import write_bytes_atomic, write_text_atomic
from robopain.checkpoint import read_torch_file
from robopain.config import as_json_data, build
from robopain.devices import module_device, resolve_device
from robopain.rl.action_repeat import RepeatedActions, require_action_repeat
from robopain.rl.frame_stack import FrameStacker, VecFrameStacker, stacked_frame_shape
from robopain.rl.networks import NetworkConfig, PolicyNetwork, make_network
from robopain.rl.threads import threads_beside_workers, torch_threads

HINT = "train one with robopain rl run (learner heldq_cnn)"
SAMPLE_KEYS = ("frames", "state", "last_action", "action", "hurt", "env", "round")
"""The arrays of ``samples.npz``: the policy observation at a sample's decision
(``frames uint8 (N, 6, H, W)``, ``state float32 (N, S)``, ``last_action float32 (N, 5)``),
the ``action int64 (N,)`` taken there, ``hurt bool (N,)``, the ``env int64 (N,)`` and the
``round int64 (N,)`` (from 1) it came from. A file written before rounds were recorded
reads as round 0 throughout."""
OBSERVATION_KEYS = ("frames", "state", "last_action")


@dataclass(frozen=True)
class HeldQConfig:
    """Held-action Q's settings (see the module docstring)."""

    env_steps: int = 300_000
    """Control steps of training, over all envs and rounds."""
    rounds: int = 3
    """Collect-then-fit rounds, each with ``env_steps / rounds`` steps. A run continues one
    of fewer rounds of the same steps per round and other settings (train longer by raising
    both ``rounds`` and ``env_steps``)."""
    num_envs: int = 8
    """Envs stepped together."""
    action_repeat: int = 4
    """Control steps per decision, when the policy acts."""
    horizon: int = 48
    """Control steps a commitment holds its action for (48 = 1.2 s: one ball's flight)."""
    samples_per_hold: int = 1
    """Samples per commitment: one at each of its first this many decisions, each labelled
    by the ``horizon`` steps that follow it (the commitment holds its action that long)."""
    explore_decisions: int = 8
    """Free play between two commitments lasts a uniform 0 to this many decisions."""
    epsilon: float = 0.1
    """After the first round, free play takes a random action with this probability."""
    improve_from_round: int = 0
    """Policy iteration from this round on (0: never; at least 2, since the first round has
    no policy to follow): commitments take their drawn action for one decision, then act
    greedily (see the module docstring)."""
    improve_window: int = 2
    """With policy iteration, each fit trains on the samples of the last this many rounds
    (rounds before ``improve_from_round`` excluded)."""
    improve_switch_margin: float = 0.3
    """With policy iteration, the ``switch_margin`` of the greedy policy that its rounds act
    with (in free play and after a commitment's first decision)."""
    switch_margin: float = 0.0
    """The greedy policy (in free play and when graded) keeps its last action unless another
    one's P(hurt) is lower by more than this (0: always the least painful action). A margin
    keeps estimates of near-equal actions from making the robot dither."""
    policy_actions: tuple[int, ...] = ()
    """The actions the greedy policy chooses among, in free play and when graded (empty:
    all). Commitments and free play's random actions still draw from every action, so the
    estimates of all of them go on being fitted."""
    commit_actions: tuple[int, ...] = ()
    """The actions a commitment draws from, uniformly (empty: all). Naming the policy's
    actions spends every commitment on an action the greedy policy can take."""
    open_with_commitment: float = 0.0
    """The probability that an episode opens with a commitment at its first decision; else
    (and always with 0) free play of the usual uniform length comes first, which opens with
    a commitment in only ``1 / (explore_decisions + 1)`` of the episodes. For tasks whose
    first decision matters most (the thesis task: every ball is fired at t = 0)."""
    curriculum_balls: tuple[int, ...] = ()
    """A curriculum over the number of balls: round ``k``'s episodes (``k`` from 1) have
    ``curriculum_balls[k - 1]`` balls, and the rounds after the last entry the task's own
    number (empty: the task's number throughout). ``(2, 4)`` on an eight-ball task trains
    round 1 on two balls, round 2 on four and the rest on eight. Every round's samples stay
    in the fit: each label is exact for "hold a from s" in the scene it came from. At least
    the last round is the task's own."""
    epochs: int = 8
    """Passes over all training samples so far after each round."""
    frame_shift: int = 0
    """Random-shift augmentation of the fit (DrQ: Kostrikov, Yarats & Fergus 2020): each
    training sample's frames move by a random whole-pixel offset of up to this many pixels
    along each image axis, both frames alike, the edge pixels repeated into the gap; 0:
    none. Held-out scores and the policy read the frames as they are."""
    frame_stack: int = 2
    """Camera frames the network sees: the current one and those before it, ``frame_stride``
    control steps apart (:mod:`robopain.rl.frame_stack`); 2 and 1: the policy observation's
    own previous and current frame. Another stack renders every step's frame."""
    frame_stride: int = 1
    """Control steps between two stacked frames."""
    holdout_envs: int = 1
    """The samples of the last this many envs are not trained on: ``progress.csv`` logs the
    network's loss and accuracy on them (0: train on every sample)."""
    batch_size: int = 128
    learning_rate: float = 5e-4
    widths: NetworkConfig = field(default_factory=NetworkConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        require_action_repeat(self.action_repeat)
        whole_numbers = ("env_steps", "rounds", "num_envs", "horizon", "samples_per_hold", "epochs", "batch_size",
                         "frame_stack", "frame_stride")  # fmt: skip
        for name in (*whole_numbers, "improve_window"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"heldq.{name} must be a whole number >= 1, got {value!r}")
        if not 0 <= self.holdout_envs < self.num_envs:
            raise ValueError(f"heldq.holdout_envs must lie in [0, num_envs), got {self.holdout_envs}")
        improve = self.improve_from_round
        if isinstance(improve, bool) or not isinstance(improve, int) or improve < 0 or improve == 1:
            raise ValueError(
                f"heldq.improve_from_round must be 0 (no policy iteration) or >= 2, got {self.improve_from_round}"
            )
        if isinstance(self.frame_shift, bool) or not isinstance(self.frame_shift, int) or self.frame_shift < 0:
            raise ValueError(f"heldq.frame_shift must be a whole number of pixels >= 0, got {self.frame_shift!r}")
        for name in ("policy_actions", "commit_actions"):
            actions = getattr(self, name)
            indices = all(isinstance(a, int) and not isinstance(a, bool) and a >= 0 for a in actions)
            if not indices or len(set(actions)) < len(actions):
                raise ValueError(f"heldq.{name} must be distinct action indices >= 0, got {list(actions)!r}")
        balls = self.curriculum_balls
        if not all(isinstance(b, int) and not isinstance(b, bool) and b >= 1 for b in balls):
            raise ValueError(f"heldq.curriculum_balls must be ball counts >= 1, got {list(balls)!r}")
        if len(balls) >= self.rounds:
            raise ValueError(
                f"heldq.curriculum_balls names {len(balls)} rounds of the {self.rounds} there are; "
                "leave at least the last round to the task itself (raise heldq.rounds or name fewer)"
            )
        if not 0.0 <= self.open_with_commitment <= 1.0:
            raise ValueError(f"heldq.open_with_commitment must lie in [0, 1], got {self.open_with_commitment}")
        if self.explore_decisions < 0:
            raise ValueError(f"heldq.explore_decisions must be >= 0, got {self.explore_decisions}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"heldq.epsilon must lie in [0, 1], got {self.epsilon}")
        for name in ("switch_margin", "improve_switch_margin"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"heldq.{name} must lie in [0, 1), got {getattr(self, name)}")
        if not self.learning_rate > 0:
            raise ValueError(f"heldq.learning_rate must be > 0, got {self.learning_rate}")

    @property
    def restacks_frames(self) -> bool:
        """Whether the network sees frames other than the policy observation's two (``frame_stack``)."""
        return (self.frame_stack, self.frame_stride) != (2, 1)


class _Collector:
    """One round of free play and commitments on ``venv`` (see the module docstring):
    ``greedy`` maps observations to the greedy policy's actions (None in the first round);
    with ``follow`` a commitment follows it after its first decision. Samples are marked
    with ``round_number``."""

    def __init__(
        self,
        venv: VecEnv,
        config: HeldQConfig,
        rng: np.random.Generator,
        greedy,
        follow: bool = False,
        round_number: int = 1,
    ) -> None:
        if follow and greedy is None:
            raise ValueError("a commitment can follow the greedy policy only once there is one (round >= 2)")
        self.venv, self.config, self.rng, self.greedy = venv, config, rng, greedy
        self.follow, self.round_number = follow, round_number
        self.num_actions = int(venv.action_space.n)
        self.commit_actions = np.asarray(config.commit_actions or range(self.num_actions), dtype=np.int64)
        if self.commit_actions.max() >= self.num_actions:
            raise ValueError(
                f"heldq.commit_actions {config.commit_actions} name actions beyond the {self.num_actions} there are"
            )
        n = venv.num_envs
        self.committed = np.zeros(n, dtype=bool)
        self.free_left = self._opening_decisions(n)
        self.since_decision = np.zeros(n, dtype=np.int64)
        self.held_steps = np.zeros(n, dtype=np.int64)
        self.actions = self.rng.integers(self.num_actions, size=n)
        self.pending: list[list[list]] = [[] for _ in range(n)]
        """Per env, the samples of its commitment still being labelled: ``[observation, action, steps left, hurt]``."""
        self.samples: dict[str, list] = {key: [] for key in SAMPLE_KEYS}
        self.skips_frames = not config.restacks_frames and _can_skip_frames(venv)  # a stack reads every frame
        self.frames_wanted = np.ones(n, dtype=bool)

    def _free_decisions(self, n: int) -> np.ndarray:
        return self.rng.integers(self.config.explore_decisions + 1, size=n)

    def _opening_decisions(self, n: int) -> np.ndarray:
        """Free play before the first commitment of ``n`` episodes about to begin."""
        free = self._free_decisions(n)
        if self.config.open_with_commitment == 0.0:  # no draw: the runs before this setting replay exactly
            return free
        return np.where(self.rng.random(n) < self.config.open_with_commitment, 0, free)

    def run(self, observations: dict[str, np.ndarray], steps: int) -> dict[str, np.ndarray]:
        """Step every env ``steps // num_envs`` times from ``observations``; returns the last ones."""
        count = max(steps // self.venv.num_envs, 1)
        with torch_threads(threads_beside_workers(self.venv)):  # the CPUs the env's workers leave
            for step in range(count):
                self._decide(observations)
                # the next round decides at once on the last observations: their two frames are rendered
                self._want_frames(self._frames_read_soon() if step < count - 2 else np.ones_like(self.frames_wanted))
                observations, rewards, dones, infos = self.venv.step(self.actions)
                self._record(np.asarray(rewards) < 0, np.asarray(dones, dtype=bool))
        return observations

    def _decide(self, observations: dict[str, np.ndarray]) -> None:
        repeat = self.config.action_repeat
        deciding = ~self.committed & (self.since_decision % repeat == 0)
        starting = deciding & (self.free_left == 0)
        playing = deciding & ~starting
        self.committed[starting], self.held_steps[starting] = True, 0
        self.actions[starting] = self.rng.choice(self.commit_actions, size=int(starting.sum()))
        if self.follow:  # after its first decision, a commitment acts as the greedy policy does
            following = self.committed & (self.held_steps > 0) & (self.held_steps % repeat == 0)
            if following.any():
                self.actions[following] = self.greedy({key: value[following] for key, value in observations.items()})
        sampling = self.committed & (self.held_steps % repeat == 0)
        sampling &= self.held_steps < self.config.samples_per_hold * repeat
        for i in np.flatnonzero(sampling):
            observation = {key: np.array(value[i]) for key, value in observations.items()}
            self.pending[i].append([observation, int(self.actions[i]), self.config.horizon, False])
        if playing.any():
            self.actions[playing] = self._behaviour(observations, playing)
            self.free_left[playing] -= 1

    def _frames_read_soon(self) -> np.ndarray:
        """Per env, whether the observation the coming step returns may be read, as the current
        frame of the decision after that step or as the previous frame of the one after it
        (called after :meth:`_decide`; in doubt, True). A reset's observation, which an episode's
        end brings, is always rendered, and the frame before it is never read."""
        repeat = self.config.action_repeat
        sampled_steps = self.config.samples_per_hold * repeat
        # uncommitted: a decision reads its observation unless it is a first round's free play
        decides = ((self.since_decision + 1) % repeat == 0) | ((self.since_decision + 2) % repeat == 0)
        free_reads = decides & ((self.greedy is not None) | (self.free_left <= 1))

        # committed: a sampled decision reads it, and so does a followed one, and the free play after the end
        def reads_at(held: np.ndarray) -> np.ndarray:
            on_decision = held % repeat == 0
            return on_decision & ((held < sampled_steps) | (self.follow & (held > 0)))

        steps_left = np.array([max((sample[2] for sample in pending), default=0) for pending in self.pending])
        ends_soon = steps_left <= 2
        committed_reads = reads_at(self.held_steps + 1) | reads_at(self.held_steps + 2) | ends_soon
        return np.where(self.committed, committed_reads, free_reads)

    def _want_frames(self, wanted: np.ndarray) -> None:
        """Tell the envs whose choice changed whether their next steps render their camera."""
        if not self.skips_frames:
            return
        for value in (True, False):
            changed = np.flatnonzero((wanted == value) & (self.frames_wanted != value))
            if len(changed):
                self.venv.env_method("want_camera_frame", value, indices=changed.tolist())
        self.frames_wanted = wanted.copy()

    def _behaviour(self, observations: dict[str, np.ndarray], playing: np.ndarray) -> np.ndarray:
        n = int(playing.sum())
        random_actions = self.rng.integers(self.num_actions, size=n)
        if self.greedy is None:  # the first round: a random action, kept with probability 1/2
            keep = self.rng.random(n) < 0.5
            return np.where(keep, self.actions[playing], random_actions)
        chosen = self.greedy({key: value[playing] for key, value in observations.items()})
        return np.where(self.rng.random(n) < self.config.epsilon, random_actions, chosen)

    def _record(self, hurt: np.ndarray, dones: np.ndarray) -> None:
        self.since_decision += 1
        self.held_steps[self.committed] += 1
        for i in np.flatnonzero(self.committed):
            still = []
            for sample in self.pending[i]:
                sample[2] -= 1
                sample[3] |= bool(hurt[i])
                if sample[2] > 0 and not dones[i]:
                    still.append(sample)
                else:
                    self._emit(sample, i)
            self.pending[i] = still
            if not still and (
                dones[i] or self.held_steps[i] >= self.config.samples_per_hold * self.config.action_repeat
            ):
                self.committed[i], self.since_decision[i] = False, 0
                self.free_left[i] = self._free_decisions(1)[0]
        ended_free = dones & ~self.committed
        self.since_decision[dones] = 0
        self.free_left[ended_free] = self._opening_decisions(int(ended_free.sum()))

    def _emit(self, sample: list, env: int) -> None:
        observation, action, _, hurt = sample
        for key in OBSERVATION_KEYS:
            self.samples[key].append(observation[key])
        self.samples["action"].append(action)
        self.samples["hurt"].append(hurt)
        self.samples["env"].append(env)
        self.samples["round"].append(self.round_number)

    def arrays(self) -> dict[str, np.ndarray]:
        dtypes = {"action": np.int64, "hurt": bool, "env": np.int64, "round": np.int64}
        return {key: np.asarray(values, dtype=dtypes.get(key)) for key, values in self.samples.items()}


def _can_skip_frames(venv: VecEnv) -> bool:
    """Whether ``venv``'s envs can leave unread camera frames unrendered
    (:meth:`robopain.sim.camera_env.CameraEnv.want_camera_frame`)."""
    try:
        venv.env_method("want_camera_frame", True)
    except AttributeError:
        return False
    return True


def read_samples(path: Path) -> dict[str, np.ndarray]:
    """``samples.npz`` (plain arrays only: ``allow_pickle=False``)."""
    with np.load(path, allow_pickle=False) as saved:
        missing = [key for key in SAMPLE_KEYS if key not in saved.files and key != "round"]
        if missing:
            raise ValueError(f"{path} is not a held-action Q sample file (missing {', '.join(missing)}); {HINT}")
        samples = {key: saved[key] for key in SAMPLE_KEYS if key in saved.files}
    samples.setdefault("round", np.zeros(len(samples["action"]), dtype=np.int64))
    return samples


def _of_finished_rounds(samples: dict[str, np.ndarray], rounds: int) -> dict[str, np.ndarray]:
    """``samples`` without those of rounds after the first ``rounds``: a run stopped after writing
    a round's samples but before its checkpoint collects that round again when it resumes.
    Samples of a file from before rounds were recorded (round 0) are all kept."""
    kept = samples["round"] <= rounds
    return samples if kept.all() else _selected(samples, kept)


def _selected(samples: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, np.ndarray]:
    """The samples where ``mask bool (N,)`` is True, every array alike."""
    return {key: value[mask] for key, value in samples.items()}


def _write_samples(path: Path, samples: dict[str, np.ndarray]) -> None:
    write_bytes_atomic(path, lambda handle: np.savez(handle, **samples))


def _concatenate(old: dict[str, np.ndarray] | None, new: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    if old is None or len(old["action"]) == 0:
        return new
    if len(new["action"]) == 0:
        return old
    return {key: np.concatenate((old[key], new[key])) for key in SAMPLE_KEYS}


def greedy_actions(
    network: PolicyNetwork,
    observations: dict[str, np.ndarray],
    switch_margin: float,
    actions: tuple[int, ...] = (),
) -> np.ndarray:
    """The greedy policy's actions ``int (B,)`` for observations ``(B, ...)``: of ``actions``
    (empty: all), the one least likely to hurt, unless the last action
    (``observations["last_action"]``, one-hot; none at an episode's start) is one of them and
    within ``switch_margin`` of it."""
    with torch.no_grad():
        hurt = torch.sigmoid(-safety_logits(network, observations)).cpu().numpy()
    if actions:
        if max(actions) >= hurt.shape[-1]:
            raise ValueError(f"heldq.policy_actions {list(actions)} name actions beyond the {hurt.shape[-1]} there are")
        hurt = np.where(np.isin(np.arange(hurt.shape[-1]), actions), hurt, np.inf)
    best = hurt.argmin(-1)
    last_action = np.asarray(observations["last_action"])
    has_last = last_action.max(-1) > 0
    last = last_action.argmax(-1)
    rows = np.arange(len(best))
    keep = has_last & (hurt[rows, last] - hurt[rows, best] <= switch_margin)
    return np.where(keep, last, best).astype(np.int64)


class HeldQAgent:
    """A held-action Q network as an evaluation agent (:class:`robopain.rl.agents.Agent`):
    :func:`greedy_actions` every ``config.action_repeat`` steps, held in between."""

    needs_camera = True

    def __init__(self, network: PolicyNetwork, name: str, config: HeldQConfig) -> None:
        self.network, self.name, self.config = network.eval(), name, config
        self._repeat = RepeatedActions(config.action_repeat)
        self._stacker = self._new_stacker()

    def _new_stacker(self) -> FrameStacker | None:
        """An empty stack of the frames the network sees (None: the observation's own two)."""
        config = self.config
        return FrameStacker(config.frame_stack, config.frame_stride) if config.restacks_frames else None

    def attach(self, envs) -> None:
        """A learned policy ignores its envs; a new batch starts its frame stack anew."""
        self._repeat.reset()
        self._stacker = self._new_stacker()

    def seed(self, seed: int) -> None:
        """The greedy policy is deterministic."""

    def act(self, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        if self._stacker is not None:  # every step's frame enters the stack
            observations = {**observations, "frames": self._stacker(observations["frames"], episode_starts)}
        return self._repeat.act(self._decide, observations, episode_starts)

    def frames_read_next(self) -> bool:
        """Whether the next observations' frames may be read: at the next decision, as its
        current frames, or at the one after the next step, as its previous ones; with a stack
        of other frames (``frame_stack``), always."""
        return self._stacker is not None or self._repeat.decides_within(2)

    def _decide(self, observations: dict[str, np.ndarray], episode_starts: np.ndarray) -> np.ndarray:
        return greedy_actions(self.network, observations, self.config.switch_margin, self.config.policy_actions)


def safety_logits(network: PolicyNetwork, observations: dict[str, np.ndarray]) -> torch.Tensor:
    """The network's output for a batch of observations ``(B, ...)``: ``(B, A)``, the
    log-odds of each held action *not* hurting (arg-max: the greedy action), on the network's device."""
    device = module_device(network)
    batch = {key: torch.as_tensor(np.asarray(value), device=device)[None] for key, value in observations.items()}
    return network(batch)[0][0]


def shifted_frames(frames: np.ndarray, shift: int, generator: torch.Generator) -> np.ndarray:
    """``frames (B, C, H, W)``, each sample's image moved by its own random offset of
    ``-shift..shift`` pixels along each axis (all its channels alike), the edge pixels
    repeated into the gap; the same shape and dtype."""
    if shift == 0:
        return frames
    count, channels, height, width = frames.shape
    padded = np.pad(frames, ((0, 0), (0, 0), (shift, shift), (shift, shift)), mode="edge")
    offsets = torch.randint(0, 2 * shift + 1, (count, 2), generator=generator).numpy()
    rows = (offsets[:, 0, None] + np.arange(height))[:, None, :, None]
    columns = (offsets[:, 1, None] + np.arange(width))[:, None, None, :]
    return padded[np.arange(count)[:, None, None, None], np.arange(channels)[None, :, None, None], rows, columns]


def _held_logits(
    network: PolicyNetwork,
    samples: dict[str, np.ndarray],
    index: np.ndarray,
    augment: Callable[[np.ndarray], np.ndarray] | None = None,
) -> torch.Tensor:
    """The safety logit of each sample's held action, ``(len(index),)`` on the network's device;
    ``augment`` maps the batch's frames first."""
    device = module_device(network)
    batch = {key: samples[key][index] for key in OBSERVATION_KEYS}
    if augment is not None:
        batch["frames"] = augment(batch["frames"])
    batch = {key: torch.as_tensor(value, device=device)[None] for key, value in batch.items()}
    held = torch.as_tensor(samples["action"][index], device=device)[:, None]
    return network(batch)[0][0].gather(1, held)[:, 0]


def _safe(samples: dict[str, np.ndarray], index: np.ndarray, device: torch.device) -> torch.Tensor:
    return torch.as_tensor(~samples["hurt"][index], dtype=torch.float32, device=device)


def fit(network: PolicyNetwork, optimiser, samples: dict[str, np.ndarray], config: HeldQConfig, generator) -> float:
    """``config.epochs`` passes of binary cross-entropy on ``samples`` (frames shifted by up
    to ``config.frame_shift`` pixels); returns the last epoch's mean loss."""
    augment = partial(shifted_frames, shift=config.frame_shift, generator=generator)  # no draws at 0
    device = module_device(network)
    network.train()
    count = len(samples["action"])
    loss_total, seen = 0.0, 0
    for _ in range(config.epochs):
        order = torch.randperm(count, generator=generator).numpy()
        loss_total, seen = 0.0, 0
        for start in range(0, count, config.batch_size):
            index = order[start : start + config.batch_size]
            loss = torch.nn.functional.binary_cross_entropy_with_logits(
                _held_logits(network, samples, index, augment), _safe(samples, index, device)
            )
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            loss_total, seen = loss_total + float(loss.detach()) * len(index), seen + len(index)
    network.eval()
    return loss_total / max(seen, 1)


@torch.no_grad()
def score(network: PolicyNetwork, samples: dict[str, np.ndarray], batch_size: int = 512) -> tuple[float, float]:
    """Mean binary cross-entropy and accuracy (hurt when P(hurt) > 0.5) of ``network`` on
    ``samples`` (NaN for none)."""
    count = len(samples["action"])
    if count == 0:
        return float("nan"), float("nan")
    loss, correct, device = 0.0, 0, module_device(network)
    for start in range(0, count, batch_size):
        index = np.arange(start, min(start + batch_size, count))
        logits, safe = _held_logits(network, samples, index), _safe(samples, index, device)
        loss += float(torch.nn.functional.binary_cross_entropy_with_logits(logits, safe, reduction="sum"))
        correct += int(((logits > 0).float() == safe).sum())
    return loss / count, correct / count


def improving(config: HeldQConfig, round_number: int) -> bool:
    """Whether round ``round_number`` (from 1) of ``config`` is one of policy iteration."""
    return 0 < config.improve_from_round <= round_number


def fitted_samples(samples: dict[str, np.ndarray], config: HeldQConfig, round_number: int) -> dict[str, np.ndarray]:
    """The samples the fit after round ``round_number`` trains on: all of them, or with
    policy iteration those of its last ``improve_window`` rounds."""
    if not improving(config, round_number):
        return samples
    first = max(config.improve_from_round, round_number - config.improve_window + 1)
    return _selected(samples, samples["round"] >= first)


def split(samples: dict[str, np.ndarray], config: HeldQConfig) -> tuple[dict, dict]:
    """``samples`` as (training, held out): the held-out ones came from the last ``holdout_envs`` envs."""
    held_out = samples["env"] >= config.num_envs - config.holdout_envs
    return _selected(samples, ~held_out), _selected(samples, held_out)


def read_heldq_checkpoint(path: str | Path) -> dict[str, Any]:
    """A held-action Q ``checkpoint.pt`` (tensors and plain data only: nothing is unpickled;
    a kept policy may lack the ``optimiser`` entry)."""
    saved = read_torch_file(path, "held-action Q checkpoint", HINT, ("heldq", "network", "counters"))
    if not isinstance(saved["counters"], dict) or not isinstance(saved["counters"].get("rounds"), int):
        raise ValueError(f"{path} is not a held-action Q checkpoint (no rounds counter); {HINT}")
    return saved


def is_heldq_checkpoint(path: str | Path) -> bool:
    """Whether the (safely read) torch file ``path`` is a held-action Q checkpoint."""
    return "heldq" in read_torch_file(path, "saved policy", HINT)


def load_heldq_network(
    path: str | Path, frame_shape: tuple[int, int, int], state_size: int, num_actions: int
) -> tuple[PolicyNetwork, HeldQConfig]:
    """The network of a held-action Q checkpoint for policy observations of frames ``frame_shape``
    (``(6, H, W)``; the network sees its own stack of them, ``frame_stack``) and a state of
    ``state_size``, and its settings; a ValueError if it does not fit them."""
    saved = read_heldq_checkpoint(path)
    config = build(HeldQConfig, saved["heldq"])
    network = make_heldq_network(config, stacked_frame_shape(frame_shape, config.frame_stack), state_size, num_actions)
    try:
        network.load_state_dict(saved["network"])
    except RuntimeError as error:
        raise ValueError(f"{path} does not fit a held-action Q network for these observations ({error})") from error
    return network.eval(), config


IMPROVEMENT_SETTINGS = ("improve_from_round", "improve_window", "improve_switch_margin")
"""Settings that change only the rounds of policy iteration."""


def continuation_key(config: HeldQConfig | dict) -> dict[str, Any]:
    """What a run must share with the checkpoint it continues: every setting, with
    ``env_steps`` and ``rounds`` replaced by the steps per round."""
    settings = dict(as_json_data(config)) if isinstance(config, HeldQConfig) else dict(config)
    per_round = settings.pop("env_steps") // settings.pop("rounds")
    return {**settings, "round_steps": per_round}


def _continues(saved: dict[str, Any], config: HeldQConfig) -> bool:
    """Whether ``config`` trains on from the checkpoint ``saved``: the same run, as long or
    longer, or one that turns to policy iteration only after the rounds ``saved`` finished."""
    # settings added since the checkpoint was written take their defaults
    trained = build(HeldQConfig, {**as_json_data(HeldQConfig()), **saved["heldq"]})
    theirs, ours = continuation_key(trained), continuation_key(config)
    done = saved["counters"]["rounds"]
    if not improving(trained, done) and not improving(config, done):  # the finished rounds were plain in both
        theirs = {k: v for k, v in theirs.items() if k not in IMPROVEMENT_SETTINGS}
        ours = {k: v for k, v in ours.items() if k not in IMPROVEMENT_SETTINGS}
    return theirs == ours and done <= config.rounds


def heldq_finished(config: HeldQConfig, out_dir: str | Path) -> bool:
    """Whether ``out_dir`` holds a finished run of ``config`` (all its rounds fitted)."""
    checkpoint = Path(out_dir) / "checkpoint.pt"
    if not checkpoint.is_file():
        return False
    saved = read_heldq_checkpoint(checkpoint)
    return _continues(saved, config) and saved["counters"]["rounds"] == config.rounds


def make_heldq_network(config: HeldQConfig, frame_shape, state_size: int, num_actions: int) -> PolicyNetwork:
    """The variant-1 CNN with one output per held action."""
    return make_network("cnn", tuple(frame_shape), state_size, num_actions, config.widths)


def curriculum_round_balls(config: HeldQConfig, round_number: int) -> int | None:
    """The number of balls of round ``round_number``'s (from 1) episodes under
    ``config.curriculum_balls``; None: the task's own."""
    if round_number <= len(config.curriculum_balls):
        return config.curriculum_balls[round_number - 1]
    return None


def train_heldq(
    venv: VecEnv,
    config: HeldQConfig,
    out_dir: str | Path,
    progress: Callable[[int, int], None] | None = None,
    device: str = "auto",
    venv_with_balls: Callable[[int], VecEnv] | None = None,
) -> PolicyNetwork:
    """Train held-action Q on ``venv`` (policy observations with frames, a reward whose
    negative steps hurt) into ``out_dir``, resuming after its last finished round; returns
    the network, on the CPU. ``progress(env_steps, config.env_steps)`` after each round.
    The network collects and fits on ``device`` (:mod:`robopain.devices`).
    ``venv_with_balls(n)`` builds the env of a curriculum round (``config.curriculum_balls``):
    ``venv``'s task, observations and reward with ``n`` balls; this function closes it after
    its rounds. Each env a run switches to is seeded ``config.seed + 1000 * rounds done``
    and reset, as ``venv`` is when a run starts or resumes."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if venv.num_envs != config.num_envs:
        raise ValueError(f"venv has {venv.num_envs} envs, heldq.num_envs is {config.num_envs}")
    if config.curriculum_balls and venv_with_balls is None:
        raise ValueError("heldq.curriculum_balls needs venv_with_balls, which builds the curriculum's envs")
    torch.manual_seed(config.seed)
    space = _network_view(venv, config).observation_space
    num_actions = int(venv.action_space.n)
    network = make_heldq_network(config, space["frames"].shape, space["state"].shape[0], num_actions)
    network.to(resolve_device(device))
    optimiser = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
    settings = as_json_data(config)
    checkpoint, samples_path = out_dir / "checkpoint.pt", out_dir / "samples.npz"
    _upgrade_progress(out_dir / "progress.csv")  # before any work: a log that is not ours is refused
    counters = {"rounds": 0, "env_steps": 0}
    samples = None
    if checkpoint.is_file():
        saved = read_heldq_checkpoint(checkpoint)
        if not _continues(saved, config):
            raise ValueError(
                f"{checkpoint} was trained with other settings (or for more rounds); remove it or use another --out"
            )
        network.load_state_dict(saved["network"])
        optimiser.load_state_dict(saved["optimiser"])
        counters = dict(saved["counters"])
        samples = _of_finished_rounds(read_samples(samples_path), counters["rounds"])
    network.eval()
    if counters["rounds"] >= config.rounds:
        return network.to("cpu")
    generator = torch.Generator().manual_seed(config.seed)
    per_round = config.env_steps // config.rounds
    envs = _RoundEnvs(venv, venv_with_balls, partial(_network_view, config=config))
    try:
        while counters["rounds"] < config.rounds:
            round_number = counters["rounds"] + 1
            rng = np.random.default_rng([config.seed, counters["rounds"]])
            round_venv, observations = envs.for_round(curriculum_round_balls(config, round_number), config.seed,
                                                      counters["rounds"])  # fmt: skip

            margin = config.improve_switch_margin if improving(config, round_number) else config.switch_margin
            started = time.monotonic()
            greedy = partial(greedy_actions, network, switch_margin=margin, actions=config.policy_actions)
            behaviour = greedy if round_number > 1 else None
            collector = _Collector(round_venv, config, rng, behaviour, improving(config, round_number), round_number)
            envs.observations = collector.run(observations, per_round)
            samples = _concatenate(samples, collector.arrays())
            _write_samples(samples_path, samples)
            collected = time.monotonic()
            training, held_out = split(fitted_samples(samples, config, round_number), config)
            loss = fit(network, optimiser, training, config, generator)
            seconds = (collected - started, time.monotonic() - collected)
            counters = {"rounds": counters["rounds"] + 1, "env_steps": counters["env_steps"] + per_round}
            payload = {"heldq": settings, "network": network.state_dict(), "optimiser": optimiser.state_dict()}
            _save(checkpoint, {**payload, "counters": counters})
            _log(out_dir / "progress.csv", counters, samples, loss, score(network, held_out), seconds)
            if progress is not None:
                progress(counters["env_steps"], config.env_steps)
    finally:
        envs.close_curriculum()
    return network.to("cpu")


def _network_view(venv: VecEnv, config: HeldQConfig) -> VecEnv:
    """``venv`` with the frames the network sees (``config.frame_stack``)."""
    if not config.restacks_frames:
        return venv
    return VecFrameStacker(venv, config.frame_stack, config.frame_stride)


class _RoundEnvs:
    """The env each round collects on: ``venv``, or for a curriculum round with ``balls``
    balls one that ``venv_with_balls(balls)`` builds (closed when the run moves on), each as
    ``view`` shows it to the network. Rounds on the same env carry its observations over; an
    env switched to is seeded and reset."""

    def __init__(
        self,
        venv: VecEnv,
        venv_with_balls: Callable[[int], VecEnv] | None,
        view: Callable[[VecEnv], VecEnv],
    ) -> None:
        self.venv, self.venv_with_balls, self.view = venv, venv_with_balls, view
        self.active: VecEnv | None = None
        self.balls: int | None = None
        self.observations: dict[str, np.ndarray] | None = None

    def for_round(self, balls: int | None, seed: int, rounds_done: int) -> tuple[VecEnv, dict[str, np.ndarray]]:
        """The env of a round with ``balls`` balls (None: the task's own) and its observations."""
        if self.active is None or balls != self.balls:
            self.close_curriculum()
            self.active, self.balls = self.view(self.venv if balls is None else self._build(balls)), balls
            self.active.seed(seed + 1000 * rounds_done)
            self.observations = self.active.reset()
        return self.active, self.observations

    def _build(self, balls: int) -> VecEnv:
        built = self.venv_with_balls(balls)
        if built.num_envs != self.venv.num_envs or built.observation_space != self.venv.observation_space:
            built.close()
            raise ValueError(
                f"the curriculum's env with {balls} balls has other envs or observations than the task's; "
                "venv_with_balls must build the task's env with another number of balls"
            )
        return built

    def close_curriculum(self) -> None:
        """Close the active env if a curriculum round built it (the caller closes ``venv``)."""
        if self.active is not None and self.balls is not None:
            self.active.close()
        self.active = None


def _save(path: Path, payload: dict[str, Any]) -> None:
    write_bytes_atomic(path, lambda handle: torch.save(payload, handle))


PROGRESS_COLUMNS = (
    "round",
    "env_steps",
    "samples",
    "hurt_fraction",
    "loss",
    "heldout_loss",
    "heldout_accuracy",
    "collect_seconds",
    "fit_seconds",
)
"""``progress.csv``: after each round, the samples so far, the fraction that hurt, the last
epoch's training loss, the loss and accuracy on the held-out samples, and the round's
wall-clock seconds of collection and of fitting."""


def _log(
    path: Path,
    counters: dict[str, int],
    samples: dict,
    loss: float,
    held_out: tuple[float, float],
    seconds: tuple[float, float],
) -> None:
    new = not path.is_file()
    with path.open("a", newline="") as handle:
        writer = csv.writer(handle)
        if new:
            writer.writerow(PROGRESS_COLUMNS)
        hurt = float(np.mean(samples["hurt"])) if len(samples["hurt"]) else 0.0
        figures = (hurt, loss, *held_out, *seconds)
        writer.writerow(
            [counters["rounds"], counters["env_steps"], len(samples["action"])] + [f"{v:.4f}" for v in figures]
        )


def _upgrade_progress(path: Path) -> None:
    """Rewrite a ``progress.csv`` written with fewer columns than :data:`PROGRESS_COLUMNS`
    under today's header, its rows kept and their missing figures left empty (a ValueError
    for a file that is no such log)."""
    if not path.is_file():
        return
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    if not rows or tuple(rows[0]) == PROGRESS_COLUMNS:
        return
    if tuple(rows[0]) != PROGRESS_COLUMNS[: len(rows[0])]:
        raise ValueError(f"{path} is not a held-action Q progress log (header {rows[0]}); move it away to resume")
    padded = [row + [""] * (len(PROGRESS_COLUMNS) - len(row)) for row in rows[1:]]
    text = io.StringIO(newline="")
    csv.writer(text).writerows([PROGRESS_COLUMNS, *padded])
    write_text_atomic(path, text.getvalue())
