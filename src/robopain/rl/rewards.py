"""The thesis' intrinsic reward: pain from the perturbation detector, nothing hand-designed.

:class:`IntrinsicReward` wraps an env (Dodge Ball, or the Rotating Bar's arm) and
replaces its reward. At every step the detector scores the transition
``(s_t, a_t, s_{t+1})`` from proprioception (``observation["state"]``) and the action
(discrete or continuous) alone; the reward is

    r_t = -scale * score_t   if score_t > threshold (the robot felt pain)
    r_t = 0                  otherwise
    (form="flag": r_t = -scale on every flagged step, whatever its score, a variant)
    (+ alive_bonus every step, an optional variant; 0 in the thesis)
    (+ task_weight * the env's own task reward: 0 for Dodge Ball, whose env rewards
       nothing; 1 for a task-plus-pain learner on the Rotating Bar)
    (the pain term faded in over the first warmup_steps env steps, an optional variant;
       0, full pain from the start, in the thesis)

The thesis' rule that a trajectory without pain earns +1 at every step applies when
returns are computed, after the episode: :func:`thesis_returns`. The wrappers never
read ``info`` (where the simulator's contact ground truth lives) and keep the wrapped
env's reward only as the task term; they add ``info["pain_score"]`` and
``info["pain"]`` for logs.

Two wrappers, one rule (:func:`pain_reward`): :class:`IntrinsicReward` for one
Gymnasium env, :class:`VecIntrinsicReward` for a Stable-Baselines3 vector env, which
scores the whole batch of transitions in one detector pass (the learners use it).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from robopain.detect.detector import PerturbationDetector, RunningScore
from robopain.rl.threads import threads_beside_workers, torch_threads
from robopain.sim.imu import proprioception


@dataclass(frozen=True)
class IntrinsicRewardConfig:
    """Variants of the intrinsic reward."""

    scale: float = 1.0
    """Pain reward = -scale * detector score (the thesis' "scaled" output)."""
    form: Literal["score", "flag"] = "score"
    """``score``: a flagged step costs ``scale x`` its score (the thesis: a hard knock hurts
    more than a light touch). ``flag``: every flagged step costs ``scale``, however high
    its score (a variant: the detector's score grows with the impulse, so under
    ``score`` a learner may trade many light strikes for one hard one)."""
    alive_bonus: float = 0.0
    """Added to every step's reward (0: the thesis)."""
    pain_free_bonus: float = 1.0
    """:func:`thesis_returns`: the reward of every step of a trajectory with no pain (the thesis: +1)."""
    task_weight: float = 0.0
    """Weight of the wrapped env's own (extrinsic, task) reward (0: pain alone, the thesis)."""
    threshold_scale: float = 1.0
    """A transition hurts when its score exceeds ``threshold_scale`` x the detector's calibrated
    threshold (1: the threshold itself, the thesis' rule; below 1: a more sensitive pain that
    feels lighter touches and also more of the robot's own noise)."""
    warmup_steps: int = 0
    """Env steps over which the pain is faded in, linearly from 0 to full, counted by the
    wrapper over all its envs (0: full pain from the first step, the thesis). With a task
    reward, a learner first learns the task, then to do it without getting hurt."""

    def __post_init__(self) -> None:
        if not self.scale > 0:
            raise ValueError(f"scale must be > 0, got {self.scale}")
        if not self.threshold_scale > 0:
            raise ValueError(
                f"threshold_scale must be > 0 (a fraction of the detector's threshold), got {self.threshold_scale}"
            )
        if self.form not in ("score", "flag"):
            raise ValueError(f"form must be 'score' or 'flag', got {self.form!r}")
        if not all(np.isfinite(v) for v in (self.alive_bonus, self.pain_free_bonus, self.task_weight)):
            raise ValueError("alive_bonus, pain_free_bonus and task_weight must be finite numbers")
        if isinstance(self.warmup_steps, bool) or not isinstance(self.warmup_steps, int) or self.warmup_steps < 0:
            raise ValueError(f"warmup_steps must be a whole number of env steps >= 0, got {self.warmup_steps!r}")

    def record(self) -> dict:
        """The settings as a learner's record keeps them: ``threshold_scale`` only when it is not 1,
        so that learners trained before it existed still match their records and resume."""
        settings = asdict(self)
        if settings["threshold_scale"] == 1.0:
            del settings["threshold_scale"]
        return settings

    def pain_weight(self, env_steps: int) -> float:
        """How much of the pain counts after ``env_steps`` env steps: 1 once the warm-up is over."""
        return min(1.0, env_steps / self.warmup_steps) if self.warmup_steps else 1.0


def pain_reward(score, flagged, config: IntrinsicRewardConfig, task_reward=0.0, pain_weight: float = 1.0):
    """The step reward of detector ``score`` (scalar or array), its ``flagged`` verdict and
    the env's own ``task_reward`` (weighted by ``config.task_weight``); the pain term is
    multiplied by ``pain_weight`` (:meth:`IntrinsicRewardConfig.pain_weight`)."""
    magnitude = np.asarray(score) if config.form == "score" else 1.0
    pain = np.where(flagged, -pain_weight * config.scale * magnitude, 0.0)
    return pain + config.alive_bonus + config.task_weight * np.asarray(task_reward, dtype=np.float64)


def _require_calibrated(detector: PerturbationDetector) -> None:
    if not np.isfinite(detector.threshold):
        raise ValueError("the detector has no threshold: calibrate it first (robopain detect run)")


class IntrinsicReward(gym.Wrapper):
    """Replaces the env's reward by the detector's pain (see the module docstring)."""

    def __init__(self, env: gym.Env, detector: PerturbationDetector, config: IntrinsicRewardConfig | None = None):
        super().__init__(env)
        _require_calibrated(detector)
        self.detector = detector
        self.config = config or IntrinsicRewardConfig()
        #: Steps taken so far (the pain warm-up's clock).
        self.env_steps = 0
        self._state: np.ndarray | None = None

    def reset(self, **kwargs) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(**kwargs)
        self.detector.reset()
        self._state = proprioception(observation)
        return observation, info

    def step(self, action) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        observation, task_reward, terminated, truncated, info = self.env.step(action)
        state = proprioception(observation)
        score, _ = self.detector.step(self._state, _as_detector_action(self.action_space, action), state)
        flagged = score > self.detector.threshold * self.config.threshold_scale
        self._state = state
        reward = float(pain_reward(score, flagged, self.config, task_reward, self.config.pain_weight(self.env_steps)))
        self.env_steps += 1
        return observation, reward, terminated, truncated, {**info, "pain_score": score, "pain": flagged}


class VecIntrinsicReward(VecEnvWrapper):
    """:class:`IntrinsicReward` for a Stable-Baselines3 vector env whose observations
    carry ``"state"`` (a dict observation space): one batched detector pass per step.

    At an episode's end the vector env has already reset that env; the scored
    transition ends in ``info["terminal_observation"]["state"]``, as SB3 reports it.
    """

    def __init__(self, venv: VecEnv, detector: PerturbationDetector, config: IntrinsicRewardConfig | None = None):
        super().__init__(venv)
        _require_calibrated(detector)
        self.detector = detector
        self.config = config or IntrinsicRewardConfig()
        self._states: np.ndarray | None = None
        self._actions: np.ndarray | None = None
        self._episodes = [RunningScore() for _ in range(self.num_envs)]
        #: Env steps taken so far over all envs (the pain warm-up's clock; a resumed
        #: learner sets it to the steps already trained, :func:`resume_pain_clock`).
        self.env_steps = 0

    def reset(self):
        observations = self.venv.reset()
        self._states = proprioception(observations).astype(np.float32)
        self._episodes = [RunningScore() for _ in range(self.num_envs)]
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = _as_detector_action(self.action_space, actions, self.num_envs)
        self.venv.step_async(actions)

    def step_wait(self):
        if self._states is None or self._actions is None:
            raise RuntimeError("call reset() before step()")
        observations, task_rewards, dones, infos = self.venv.step_wait()
        next_states = proprioception(observations).astype(np.float32)
        for i in np.flatnonzero(dones):
            next_states[i] = proprioception(infos[i]["terminal_observation"])
        # one running score per env, restarted at each episode's end; torch on the CPUs the env's workers leave
        with torch_threads(threads_beside_workers(self.venv)):
            scores = self.detector.running_scores(self._states, self._actions, next_states, self._episodes)
        for i in np.flatnonzero(dones):
            self._episodes[i] = RunningScore()
        flagged = scores > self.detector.threshold * self.config.threshold_scale
        weight = self.config.pain_weight(self.env_steps)
        rewards = pain_reward(scores, flagged, self.config, task_rewards, weight).astype(np.float32)
        self.env_steps += self.num_envs
        for i, info in enumerate(infos):
            info["pain_score"], info["pain"] = float(scores[i]), bool(flagged[i])
        self._states = proprioception(observations).astype(np.float32)
        return observations, rewards, dones, infos


def resume_pain_clock(venv: VecEnv, env_steps: int) -> None:
    """Tell a :class:`VecIntrinsicReward` in ``venv``'s wrapper chain how many env steps a
    resumed learner has already trained (its warm-up continues where the run left off).
    The learners (:func:`robopain.rl.ppo.train_ppo`, :func:`robopain.rl.reinforce.train_reinforce`)
    call it after loading a checkpoint."""
    while isinstance(venv, VecEnvWrapper):
        if isinstance(venv, VecIntrinsicReward):
            venv.env_steps = env_steps
        venv = venv.venv


def _as_detector_action(space: gym.Space, action, num_envs: int | None = None) -> np.ndarray | int:
    """An action as the detector takes it: an int (discrete) or a float vector, batched
    ``(num_envs,)`` / ``(num_envs, A)`` when ``num_envs`` is given."""
    if isinstance(space, gym.spaces.Discrete):
        return int(action) if num_envs is None else np.asarray(action).reshape(num_envs)
    # continuous: what the env executes (SB3 clips to the box before stepping)
    array = np.clip(np.asarray(action, dtype=np.float32), space.low, space.high)
    return array if num_envs is None else array.reshape(num_envs, -1)


def thesis_returns(rewards: np.ndarray, pain: np.ndarray, gamma: float, pain_free_bonus: float = 1.0) -> np.ndarray:
    """Discounted returns ``G_t = sum_k gamma^k r_{t+k}`` of one episode's intrinsic rewards
    ``(T,)``, after the thesis' rule: if no step hurt (``pain``, bool ``(T,)``, all False),
    every step's reward is ``pain_free_bonus`` instead."""
    rewards, pain = np.asarray(rewards, dtype=np.float64), np.asarray(pain, dtype=bool)
    if rewards.shape != pain.shape:
        raise ValueError(f"rewards and pain must have the same shape, got {rewards.shape} and {pain.shape}")
    if not 0 <= gamma <= 1:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    if rewards.size and not pain.any():
        rewards = np.full_like(rewards, pain_free_bonus)
    returns = np.empty_like(rewards)
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns
