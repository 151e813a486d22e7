"""The ``rl`` stage: intrinsic-reward learners on eight balls, graded against baselines and an oracle (ch. 5).

1. **train** each learner on the pain reward of the perturbation detector
   (``learners/<name>/``: logs as CSV and TensorBoard, checkpoints; a rerun resumes):
   ``reinforce_<network>`` (Monte-Carlo policy gradient, eq. 5.4, with one of the
   four networks of section 5.3), ``ppo_cnn`` and ``ppo_lstm`` (Stable-Baselines3 /
   sb3-contrib PPO), ``ppo_blind`` (PPO with an MLP on proprioception and the last
   action only: no camera, no rendering, about eight times the camera learners' rate),
   ``ppo_ground_truth``: PPO on the simulator's hit count, the upper bound for
   learning (it reads ground truth, by design); ``dqn_cnn`` and ``qrdqn_cnn``
   (off-policy value learning with n-step returns, :mod:`robopain.rl.dqn`); ``heldq_cnn``, held-action Q
   (:mod:`robopain.rl.held_q`: which action, held, the robot expects to hurt it least,
   learned from its pain), and ``heldq_ground_truth``, the same on ground-truth hits.
2. **evaluate** every learner, the baselines (the five constant actions and the
   uniform random policy) and the oracle planner on the same ``seeds x simulations``
   episodes; ``evaluation.md``/``.csv``/``.json`` and ``figures/`` (box plot of
   hits per simulation, figs 5.1/5.3; training curves, fig. 5.2).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from robopain.atomic import write_json_atomic
from robopain.bodies import DodgeBallBody
from robopain.config import RUNTIME, Profiles, as_json_data, build, decides
from robopain.data.transitions import Progress
from robopain.detect.detector import PerturbationDetector
from robopain.devices import check_device_setting
from robopain.rl.agents import AgentPolicy, BlindfoldedAgent, FixedAgent, WeaveAgent
from robopain.rl.dqn import DQN_SETTINGS, DQNConfig, dqn_finished, load_dqn, train_dqn
from robopain.rl.evaluation import AgentEvaluation, EvaluationConfig, evaluate_agent
from robopain.rl.fear import FearConfig, VecFear, load_fear_anticipator
from robopain.rl.held_q import (
    IMPROVEMENT_SETTINGS,
    HeldQAgent,
    HeldQConfig,
    continuation_key,
    heldq_finished,
    is_heldq_checkpoint,
    load_heldq_network,
    train_heldq,
)
from robopain.rl.learners import LEARNER_SPECS
from robopain.rl.networks import make_network
from robopain.rl.oracle import OracleAgent, OracleConfig
from robopain.rl.ppo import PPO_SETTINGS, PPOConfig, load_ppo, ppo_finished, train_ppo
from robopain.rl.reinforce import (
    NetworkAgent,
    ReinforceConfig,
    read_policy_checkpoint,
    reinforce_finished,
    train_reinforce,
)
from robopain.rl.rewards import IntrinsicRewardConfig, VecIntrinsicReward
from robopain.rl.sb3_runs import SB3Agent
from robopain.rl.tasks import TaskConfig, Vectorization, make_policy_env, make_policy_vec_env
from robopain.sim.video import record_video
from robopain.study.rl_report import write_report

LEARNERS = tuple(LEARNER_SPECS)
"""Every learner's name (:data:`robopain.rl.learners.LEARNER_SPECS`)."""
BASELINES = ("stationary", "random", "0", "1", "3", "4")
"""The thesis' six baselines: the five constant actions (2 is ``stationary``) and uniform random."""
REFERENCES = ("weave",)
"""Scripted references beyond the thesis' (:class:`robopain.rl.agents.WeaveAgent`: blind,
full speed, turning back near the lane's ends)."""


DEFAULT_HELDQ = HeldQConfig(
    env_steps=90_000,
    rounds=3,
    num_envs=8,
    horizon=64,
    samples_per_hold=8,
    explore_decisions=8,
    epochs=3,
    switch_margin=0.45,
    frame_shift=4,
)
"""Held-action Q of the small default: the ``heldq-tracking`` profile's settings in 3 rounds
of 30,000 env steps, acting (in free play and when graded) with a switch margin of 0.45,
its fit augmented by random shifts of up to 4 pixels. Chosen on the validation episodes
(4 x 50 from reset seed 60,000): over training seeds 0-4 hit 0.78 times per simulation
there (0.60x the best constant action; training seed 0: 0.55), against 0.86 without the
shifts (see the RL docs)."""


@dataclass(frozen=True)
class RLConfig:
    """The intrinsic-reward RL study; the defaults are the small embedded run."""

    task: TaskConfig = field(default_factory=TaskConfig)
    """The eight-ball task (``tracking``: the refined one; ``thesis``: the thesis' volley)."""
    learners: tuple[str, ...] = ("reinforce_convirnn", "heldq_cnn")
    """Learners to train and grade (:data:`LEARNERS`): by default the thesis' Monte-Carlo
    policy gradient and held-action Q."""
    reward: IntrinsicRewardConfig = field(default_factory=IntrinsicRewardConfig, metadata=decides("rl_train"))
    """The intrinsic reward's variant."""
    fear: FearConfig = field(default_factory=FearConfig, metadata=decides("rl_train"))
    """The anticipator's fear added to the pain reward of every learner that sees
    (:mod:`robopain.rl.fear`; off by default, as in the thesis)."""
    reinforce: ReinforceConfig = field(
        default_factory=lambda: ReinforceConfig(env_steps=10_000), metadata=decides("rl_train")
    )
    """Monte-Carlo policy gradient (its ``network`` is set by each ``reinforce_<network>`` learner)."""
    ppo: PPOConfig = field(default_factory=lambda: PPOConfig(env_steps=10_000), metadata=decides("rl_train"))
    """PPO (its ``recurrent`` is set by the ``ppo_cnn`` / ``ppo_lstm`` learner; ``ppo_blind``
    uses the ``combined`` extractor: an MLP of two layers of ``widths.hidden``)."""
    dqn: DQNConfig = field(default_factory=DQNConfig, metadata=decides("rl_train"))
    """DQN and QRDQN (its ``algorithm`` is set by the ``dqn_cnn`` / ``qrdqn_cnn`` learner)."""
    heldq: HeldQConfig = field(default_factory=lambda: DEFAULT_HELDQ, metadata=decides("rl_train"))
    """Held-action Q (the ``heldq_cnn`` and ``heldq_ground_truth`` learners); the default is
    :data:`DEFAULT_HELDQ`."""
    evaluation: EvaluationConfig = field(
        default_factory=lambda: EvaluationConfig(seeds=2, simulations=10), metadata=decides("rl_evaluation")
    )
    """The grading protocol (the thesis: 10 seeds x 50 simulations, ``--profile paper``):
    the graded episodes, reset seeds ``evaluation.seed`` on (40,000-40,499 for 10 x 50).
    No choice of recipe, checkpoint or setting may read them."""
    validation: EvaluationConfig = field(
        default_factory=lambda: EvaluationConfig(seeds=4, simulations=50, seed=60_000), metadata=RUNTIME
    )
    """The validation episodes every choice is made on (``robopain rl evaluate --episodes
    validation``): reset seeds 60,000-60,199 by default, disjoint from the graded range."""
    baselines: tuple[str, ...] = field(default=(*BASELINES, *REFERENCES), metadata=decides("rl_evaluation"))
    """Fixed policies graded beside the learners: the thesis' :data:`BASELINES` and the
    scripted :data:`REFERENCES`."""
    oracle: bool = field(default=True, metadata=decides("rl_evaluation"))
    """Grade the oracle planner too."""
    oracle_config: OracleConfig = field(default_factory=OracleConfig, metadata=decides("rl_evaluation"))
    blindfold: bool = field(default=False, metadata=decides("rl_evaluation"))
    """Also grade every learned policy that sees with its camera frames replaced by zeros
    (``<name>_blindfolded``, :class:`robopain.rl.agents.BlindfoldedAgent`): a policy that
    uses its eyes should do worse blindfolded."""
    video_episodes: int = field(default=0, metadata=decides("rl_evaluation"))
    """Record this many of the graded episodes (the first ones) of the learned policy with the
    fewest hits and of the oracle, to ``videos/<agent>.mp4`` (0: none)."""
    deterministic: bool = field(default=True, metadata=decides("rl_evaluation"))
    """Learned policies act greedily when graded (False: they sample)."""
    training_start_spread: float = field(default=0.0, metadata=decides("rl_train"))
    """Exploring starts: each training episode starts the robot at an x drawn uniformly
    from +-this (m; ``DodgeBallEnv(start_x_spread=...)``), so that a learner meets every
    part of the lane, walls included, early on. Grading always starts at the origin, as
    the task is defined. 0: training starts at the origin too."""
    vectorization: Vectorization = field(default="batched", metadata=RUNTIME)
    """How the training envs run: in blocks, this process and a worker process per further
    CPU core stepping them (``batched``, the default: the fastest end to end on 2 cores,
    ``benchmarks/rl_throughput.py``), in this process (``sync``), or one worker process
    each (``async``): the same episodes each way (:func:`robopain.rl.tasks.make_policy_vec_env`)."""
    device: str = field(default="auto", metadata=RUNTIME)
    """Where the learners' networks act and learn while training (:mod:`robopain.devices`:
    ``auto``, CUDA when present; ``cpu``, ``cuda``, ``cuda:N``); the envs, the detector's
    reward and the grading run on the CPU."""

    def __post_init__(self) -> None:
        check_device_setting(self.device, "rl.device")
        unknown = [name for name in self.learners if name not in LEARNERS]
        if unknown:
            raise ValueError(f"unknown learners {unknown}; choose from {', '.join(LEARNERS)}")
        if len(set(self.learners)) != len(self.learners):
            raise ValueError(f"learners must not repeat, got {self.learners}")
        if self.video_episodes < 0:
            raise ValueError(f"video_episodes must be >= 0, got {self.video_episodes}")
        if not (np.isfinite(self.training_start_spread) and self.training_start_spread >= 0):
            raise ValueError(f"training_start_spread must be a distance >= 0 m, got {self.training_start_spread!r}")
        graded, chosen = self.evaluation.reset_seeds, self.validation.reset_seeds
        if max(graded.start, chosen.start) < min(graded.stop, chosen.stop):
            raise ValueError(
                f"validation episodes (seeds {chosen.start}-{chosen.stop - 1}) overlap the graded ones "
                f"({graded.start}-{graded.stop - 1}): move validation.seed or evaluation.seed"
            )
        bad = [name for name in self.baselines if name not in (*BASELINES, *REFERENCES)]
        if bad:
            raise ValueError(f"unknown baselines {bad}; choose from {', '.join((*BASELINES, *REFERENCES))}")


@dataclass
class RLResult:
    out_dir: Path
    evaluations: dict[str, AgentEvaluation]
    summary: dict[str, Any]


RL_PROFILES = Profiles(
    RLConfig,
    {
        "default": None,
        "paper": "rl-paper.toml",
        "blind": "rl-blind.toml",
        "fear-thesis": "rl-fear-thesis.toml",
        "heldq-thesis": "rl-heldq-thesis.toml",
        "dqn-thesis": "rl-dqn-thesis.toml",
        "heldq-tracking": "rl-heldq-tracking.toml",
    },
)
"""The RL study's profiles (``study/profiles``); None: the defaults."""


LearnerConfig = ReinforceConfig | PPOConfig | DQNConfig | HeldQConfig
"""A learner's own settings."""


def _learner_config(config: RLConfig, name: str) -> LearnerConfig:
    """The learner's own settings: the stage's ``reinforce``, ``ppo``, ``dqn`` or ``heldq`` table, set for ``name``."""
    spec = LEARNER_SPECS[name]
    if spec.algorithm == "heldq":
        return config.heldq
    if spec.algorithm in ("dqn", "qrdqn"):
        return replace(config.dqn, algorithm=spec.algorithm)
    if spec.algorithm == "reinforce":
        return replace(config.reinforce, network=spec.network)
    ppo = replace(config.ppo, recurrent=spec.recurrent)
    return ppo if spec.sees else replace(ppo, extractor="combined")  # the CNN trunk needs frames


def _learner_settings(config: RLConfig, name: str, detector: PerturbationDetector) -> dict[str, Any]:
    """What decides a learner's training: resuming requires the same."""
    uses_detector = LEARNER_SPECS[name].reward == "pain"
    task = config.task.describe()
    if config.training_start_spread:  # recorded only when used: learners trained before it existed still resume
        task["training_start_spread"] = config.training_start_spread
    fear = {"fear": {**asdict(config.fear), "sha256": config.fear.fingerprint()}} if _feels_fear(config, name) else {}
    return as_json_data(
        {
            "learner": name,
            "task": task,
            "body": asdict(detector.env_config()),
            "reward": config.reward.record() if uses_detector else "ground_truth_hits",
            "detector": detector.fingerprint() if uses_detector else None,
            "settings": _settings_record(_learner_config(config, name)),
            **fear,  # recorded only when used: learners trained before fear existed still resume
        }
    )


def _settings_record(learner: LearnerConfig) -> dict[str, Any]:
    """The learner's settings as its directory records them: held-action Q's with its steps
    per round in place of its length, so that a longer run continues a shorter one."""
    return continuation_key(learner) if isinstance(learner, HeldQConfig) else asdict(learner)


def _feels_fear(config: RLConfig, name: str) -> bool:
    """Whether learner ``name``'s reward has the fear term: when configured, for the learners
    whose spec feels fear (:attr:`robopain.rl.learners.LearnerSpec.feels_fear`)."""
    return config.fear.enabled and LEARNER_SPECS[name].feels_fear


def _control_step_gamma(learner: ReinforceConfig | PPOConfig | DQNConfig) -> float:
    """The learner's discount per control step (its ``gamma`` counts decisions of ``action_repeat`` steps)."""
    return learner.gamma ** (1.0 / learner.action_repeat)


def learner_record(
    out_dir: Path,
    settings: dict[str, Any],
    name: str,
    unchecked: tuple[str, ...] = (),
    defaults: dict[str, Any] | None = None,
) -> Path:
    """``out_dir/learner.json``, the settings a learner's directory was trained with; a
    directory that records other settings is refused (its run cannot be resumed). The
    learner settings named in ``unchecked`` are left to the learner's own checkpoint to check.
    ``defaults`` (the record's tables of a default config, e.g. ``{"settings": ...}``) stand in
    for the entries of those tables a record lacks: settings added since it was written, which
    every earlier run trained at."""
    record = out_dir / "learner.json"

    def compared(recorded: dict[str, Any]) -> dict[str, Any]:
        filled = {**recorded}
        for table, values in (defaults or {}).items():
            if isinstance(recorded.get(table), dict):
                filled[table] = {**values, **recorded[table]}
        if unchecked:
            filled["settings"] = {k: v for k, v in filled.get("settings", {}).items() if k not in unchecked}
        return filled

    if record.is_file() and compared(json.loads(record.read_text())) != compared(settings):
        raise ValueError(
            f"{out_dir} holds learner {name!r} trained with other settings; remove it or use another --out"
        )
    return record


def _finished(learner: LearnerConfig, out_dir: Path) -> bool:
    if isinstance(learner, HeldQConfig):
        return heldq_finished(learner, out_dir)
    if isinstance(learner, DQNConfig):
        return dqn_finished(learner, out_dir)
    if isinstance(learner, ReinforceConfig):
        return reinforce_finished(learner, out_dir)
    return ppo_finished(learner, out_dir)


def train_learner(
    config: RLConfig,
    name: str,
    detector: PerturbationDetector,
    out_dir: Path,
    progress: Progress | None = None,
    train: bool = True,
):
    """Train (or resume) one learner into ``out_dir``; returns its evaluation agent.
    ``train=False`` only loads a finished learner (an error if there is none)."""
    learner = _learner_config(config, name)
    settings = _learner_settings(config, name, detector)
    # held-action Q's checkpoint says whether a run may turn to policy iteration after its finished rounds
    unchecked = IMPROVEMENT_SETTINGS if isinstance(learner, HeldQConfig) else ()
    defaults = {"settings": as_json_data(_settings_record(type(learner)()))}
    record = learner_record(out_dir, settings, name, unchecked, defaults)
    if not train and not (record.is_file() and _finished(learner, out_dir)):
        raise FileNotFoundError(
            f"no finished learner {name!r} in {out_dir}: train it first (robopain rl run, same settings and --out)"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(record, settings)
    spec = LEARNER_SPECS[name]
    ground_truth = spec.reward == "ground_truth"
    env_kwargs = {"reward": "ground_truth_hits"} if ground_truth else {}
    if config.training_start_spread:
        env_kwargs["start_x_spread"] = config.training_start_spread
    body = detector.env_config()
    camera = spec.sees

    def training_venv(task: TaskConfig):
        venv = make_policy_vec_env(
            task, body, learner.num_envs, learner.seed, config.vectorization, camera, **env_kwargs
        )
        if not ground_truth:
            venv = VecIntrinsicReward(venv, detector, config.reward)
        if _feels_fear(config, name):
            anticipator = load_fear_anticipator(config.fear, task.image_size)
            venv = VecFear(venv, anticipator, config.fear, _control_step_gamma(learner))
        return venv

    venv = training_venv(config.task)
    report = None if progress is None else (lambda done, total: progress(f"train {name}", done, total))
    try:
        if isinstance(learner, HeldQConfig):

            def with_balls(balls: int):  # a curriculum round's env (heldq.curriculum_balls)
                return training_venv(replace(config.task, num_balls=balls))

            network = train_heldq(venv, learner, out_dir, report, config.device, with_balls)
            return HeldQAgent(network, name, learner)
        if isinstance(learner, ReinforceConfig):
            network = train_reinforce(venv, learner, out_dir, report, config.device)
            return NetworkAgent(network, name, config.deterministic, learner.action_repeat)
        if isinstance(learner, DQNConfig):
            return SB3Agent(train_dqn(venv, learner, out_dir, config.device), name, config.deterministic)
        return SB3Agent(train_ppo(venv, learner, out_dir, config.device), name, config.deterministic)
    finally:
        venv.close()


def load_agent(name: str, path: str | Path, config: RLConfig, body: DodgeBallBody):
    """A saved policy as an evaluation agent, for ``config.task``'s observations: a PPO or DQN
    ``model.zip`` with the ``ppo_config.json`` or ``dqn_config.json`` its training wrote beside it, or a
    Monte-Carlo policy-gradient or held-action Q ``checkpoint.pt``. None is unpickled: only tensors and
    plain data are read (:func:`robopain.rl.sb3_runs.load_weights`,
    :func:`robopain.rl.reinforce.read_policy_checkpoint`), so a file from elsewhere cannot
    run code."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no saved policy at {path}")
    if path.suffix == ".zip":
        return _load_sb3_agent(name, path, config, body)
    size = config.task.image_size
    if is_heldq_checkpoint(path):
        network, learner = load_heldq_network(path, (6, size, size), len(body.observed_state_labels), 5)
        return HeldQAgent(network, name, learner)
    saved = read_policy_checkpoint(path)
    learner = build(ReinforceConfig, saved["config"])
    network = make_network(learner.network, (6, size, size), len(body.observed_state_labels), 5, learner.widths)
    try:
        network.load_state_dict(saved["network"])
    except RuntimeError as error:
        raise ValueError(f"{path} does not fit the {learner.network} network of its settings ({error})") from error
    return NetworkAgent(network, name, config.deterministic, learner.action_repeat)


SB3_LEARNERS = {PPO_SETTINGS: (PPOConfig, load_ppo), DQN_SETTINGS: (DQNConfig, load_dqn)}
"""The SB3 learners' settings files, each with its settings class and loader."""


def sb3_settings_file(folder: Path) -> Path:
    """The one SB3 settings file (a key of :data:`SB3_LEARNERS`) in ``folder``, or a
    FileNotFoundError saying which are there."""
    present = [settings for settings in SB3_LEARNERS if (folder / settings).is_file()]
    if len(present) != 1:
        raise FileNotFoundError(
            f"{folder} must hold exactly one of {', '.join(SB3_LEARNERS)} (found {present or 'none'}): "
            "a saved PPO or DQN policy is graded with the settings it was trained with, "
            "which robopain rl run writes beside its model.zip"
        )
    return folder / present[0]


def _load_sb3_agent(name: str, path: Path, config: RLConfig, body: DodgeBallBody) -> SB3Agent:
    """A saved SB3 ``model.zip``, graded with the settings its training wrote beside it."""
    settings = sb3_settings_file(path.parent)
    settings_class, load = SB3_LEARNERS[settings.name]
    try:
        learner = build(settings_class, json.loads(settings.read_text()))
    except json.JSONDecodeError as error:
        raise ValueError(f"{settings} is not valid JSON ({error})") from error
    camera = getattr(learner, "extractor", "variant1") == "variant1"
    venv = make_policy_vec_env(config.task, body, 1, 0, camera=camera)
    try:
        return SB3Agent(load(path, learner, venv), name, config.deterministic)
    except ValueError as error:
        raise ValueError(
            f"{error}\n(a policy is graded on the task it was trained on: pass that task's settings, e.g. "
            "--set task.task=... --set task.image_size=...)"
        ) from error
    finally:
        venv.close()


def run_rl(
    config: RLConfig,
    detector_path: str | Path,
    out_dir: str | Path,
    progress: Progress | None = None,
    train: bool = True,
    saved_policies: dict[str, str | Path] | None = None,
    episodes: Literal["graded", "validation"] = "graded",
) -> RLResult:
    """Train every learner and grade them with the baselines and the oracle into ``out_dir``
    (``train=False``: grade learners trained before, train none). ``saved_policies``
    (name -> file, see :func:`load_agent`) are graded beside them. ``episodes``: the graded
    episodes (``config.evaluation``) or the validation ones (``config.validation``), where
    every choice is made."""
    if episodes not in ("graded", "validation"):
        raise ValueError(f"episodes must be 'graded' or 'validation', got {episodes!r}")
    protocol = config.evaluation if episodes == "graded" else config.validation

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    detector = PerturbationDetector.load(detector_path)
    body = detector.env_config()
    agents = [
        train_learner(config, name, detector, out_dir / "learners" / name, progress, train) for name in config.learners
    ]

    # grading: from here on, ground truth
    def make_env(camera: bool):
        return make_policy_env(config.task, body, camera)

    agents += [load_agent(name, path, config, body) for name, path in (saved_policies or {}).items()]
    if config.blindfold:
        agents += [BlindfoldedAgent(agent) for agent in agents if agent.needs_camera]
    contenders = [WeaveAgent() if name == "weave" else FixedAgent(name) for name in config.baselines] + agents
    if config.oracle:
        contenders.append(OracleAgent(config.oracle_config))
    evaluations: dict[str, AgentEvaluation] = {}
    for agent in contenders:
        report = None if progress is None else (lambda done, total, n=agent.name: progress(f"grade {n}", done, total))
        evaluations[agent.name] = evaluate_agent(agent, make_env, protocol, report)
    summary = {
        "config": asdict(config),
        "episodes": episodes,
        "detector": str(detector_path),
        "agents": {name: summarise(e) for name, e in evaluations.items()},
        "hits": {name: e.hits.tolist() for name, e in evaluations.items()},
        "videos": record_videos(config, protocol, body, agents, evaluations, contenders, out_dir / "videos"),
    }
    write_json_atomic(out_dir / "evaluation.json", summary)
    result = RLResult(out_dir, evaluations, summary)
    write_report(result)
    return result


def record_videos(
    config: RLConfig,
    protocol: EvaluationConfig,
    body: DodgeBallBody,
    learned: list,
    evaluations: dict[str, AgentEvaluation],
    contenders: list,
    folder: Path,
) -> dict[str, str]:
    """Videos of the first ``config.video_episodes`` episodes of ``protocol``: the learned policy with
    the fewest hits (blindfolded ones left out) and the oracle, third-person view and body camera,
    ground truth shown as HIT. Returns ``{agent: path relative to the stage's folder}``."""
    if not config.video_episodes:
        return {}
    seeing = [agent for agent in learned if not isinstance(agent, BlindfoldedAgent)]
    chosen = [min(seeing, key=lambda agent: evaluations[agent.name].hits.mean())] if seeing else []
    chosen += [agent for agent in contenders if isinstance(agent, OracleAgent)]
    seeds = [protocol.episode_seed(0, k) for k in range(config.video_episodes)]
    videos = {}
    for agent in chosen:
        env = config.task.make_env(body, True, render_mode="rgb_array")
        policy = AgentPolicy(agent, env)
        try:
            record_video(env, policy, seeds, folder / f"{agent.name}.mp4", agent.name, episode_start=policy.start)
        finally:
            env.close()
        videos[agent.name] = f"videos/{agent.name}.mp4"
    return videos


def summarise(evaluation: AgentEvaluation) -> dict[str, float]:
    """Mean hits per simulation, the s.d. of the seed means, damage and episode length."""
    seed_means = evaluation.seed_means()
    return {
        "hits": float(evaluation.hits.mean()),
        "hits_seed_sd": float(seed_means.std(ddof=1)) if len(seed_means) > 1 else 0.0,
        "hit_free": float(np.mean(evaluation.hits == 0)),
        "damage": float(evaluation.damage.mean()),
        "steps": float(evaluation.steps.mean()),
    }
