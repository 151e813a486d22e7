"""Task against pain on the Rotating Bar: PPO on the task reward alone, and with the pain signal.

For each learner and training seed, PPO (SB3, an MLP over the state observation of
:mod:`robopain.rl.bar_task`) trains on

* ``task``: the env's task reward (distance to the target, success bonus);
* ``task_pain``: the same plus the pain reward of a detector calibrated on the arm's
  safe motion (``-scale * score`` when it flags a transition; it reads proprioception
  and the joint targets only).

Every trained policy then plays the same seeded evaluation episodes; graded with
ground truth (never a training signal): task success (the target reached within
the time limit), steps to success, bar strikes and damage per episode. Beside them,
the scripted ``reach`` policy (inverse kinematics straight to the target, blind to
the bar) and ``stationary`` (never moves, never reaches, never struck).
The comparison (the target): strikes of ``task_pain`` against ``task`` (>= 50%
fewer) at >= 90% of its success rate.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from robopain.atomic import write_json_atomic, write_text_atomic
from robopain.bodies import ArmBody
from robopain.config import RUNTIME, Profiles, as_json_data
from robopain.detect.detector import PerturbationDetector
from robopain.devices import check_device_setting
from robopain.provenance import provenance
from robopain.rl.agents import ArmPolicyAgent
from robopain.rl.bar_task import BarTaskConfig, make_bar_vec_env
from robopain.rl.evaluation import AgentEvaluation, EvaluationConfig, evaluate_agent
from robopain.rl.ppo import PPOConfig, train_ppo
from robopain.rl.rewards import IntrinsicRewardConfig, VecIntrinsicReward
from robopain.rl.sb3_runs import SB3Agent
from robopain.study.rl import learner_record
from robopain.study.simulate import Progress
from robopain.tables import markdown_table

BAR_LEARNERS = ("task", "task_pain")
BAR_BASELINES = ("reach", "stationary")


@dataclass(frozen=True)
class BarRLConfig:
    """The task-against-pain comparison on the Rotating Bar."""

    task: BarTaskConfig = field(default_factory=BarTaskConfig)
    """The task and what the policies observe."""
    learners: tuple[str, ...] = BAR_LEARNERS
    """``task`` (task reward alone) and/or ``task_pain`` (task reward + pain)."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """Training seeds of every learner."""
    ppo: PPOConfig = field(
        default_factory=lambda: PPOConfig(
            extractor="combined",
            env_steps=500_000,
            num_envs=8,
            n_steps=256,
            batch_size=512,
            n_epochs=10,
            ent_coef=0.0,
            checkpoint_every=50_000,
        )
    )
    """PPO's settings (the seed is set per training seed)."""
    pain: IntrinsicRewardConfig = field(default_factory=lambda: IntrinsicRewardConfig(scale=1.0, task_weight=1.0))
    """The ``task_pain`` reward: ``task_weight`` x task reward + pain."""
    evaluation: EvaluationConfig = field(
        default_factory=lambda: EvaluationConfig(seeds=1, simulations=100, num_envs=5, seed=50_000)
    )
    """Episodes every trained policy plays (the same for every policy)."""
    baselines: tuple[str, ...] = BAR_BASELINES
    """Scripted policies graded beside the learners."""
    deterministic: bool = True
    """Learned policies act greedily when graded."""
    device: str = field(default="auto", metadata=RUNTIME)
    """Where PPO's networks train (:mod:`robopain.devices`: ``auto``, CUDA when present;
    ``cpu``, ``cuda``, ``cuda:N``)."""

    def __post_init__(self) -> None:
        check_device_setting(self.device, "device")
        unknown = [name for name in self.learners if name not in BAR_LEARNERS]
        if unknown or not self.learners or len(set(self.learners)) != len(self.learners):
            raise ValueError(f"learners must be distinct names from {BAR_LEARNERS}, got {self.learners}")
        bad = [name for name in self.baselines if name not in BAR_BASELINES]
        if bad:
            raise ValueError(f"unknown baselines {bad}; choose from {', '.join(BAR_BASELINES)}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds must be distinct and not empty, got {self.seeds}")
        if self.pain.task_weight <= 0:
            raise ValueError("pain.task_weight must be > 0: the pain learner also has the task")
        if self.ppo.extractor != "combined":
            raise ValueError("ppo.extractor must be 'combined' on the Rotating Bar (Dodge Ball's trunk does not fit)")


@dataclass
class BarRLResult:
    out_dir: Path
    evaluations: dict[str, list[AgentEvaluation]]  # per learner or baseline: one per training seed
    summary: dict[str, Any]


BAR_RL_PROFILES = Profiles(BarRLConfig, {"default": None})
"""The Rotating Bar RL study's profiles; None: the defaults."""


def _settings(config: BarRLConfig, learner: str, seed: int, detector: PerturbationDetector) -> dict[str, Any]:
    """What decides one training run: resuming requires the same."""
    return as_json_data(
        {
            "learner": learner,
            "seed": seed,
            "task": asdict(config.task),
            "body": asdict(detector.env_config()),
            "ppo": asdict(replace(config.ppo, seed=seed)),
            "pain": config.pain.record() if learner == "task_pain" else None,
            "detector": detector.fingerprint() if learner == "task_pain" else None,
        }
    )


def train_bar_learner(config: BarRLConfig, learner: str, seed: int, detector: PerturbationDetector, out_dir: Path):
    """Train (or resume, or load) one learner of one seed; returns the SB3 model."""
    settings = _settings(config, learner, seed, detector)
    record = learner_record(out_dir, settings, learner, defaults={"ppo": as_json_data(asdict(PPOConfig()))})
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(record, settings)
    body = detector.env_config()
    venv = make_bar_vec_env(config.task, body, config.ppo.num_envs, seed)
    if learner == "task_pain":
        venv = VecIntrinsicReward(venv, detector, config.pain)
    try:
        return train_ppo(venv, replace(config.ppo, seed=seed), out_dir, config.device)
    finally:
        venv.close()


def run_bar_rl(
    config: BarRLConfig, detector: PerturbationDetector, out: str | Path, progress: Progress | None = None
) -> BarRLResult:
    """Train every learner x seed, grade them and the baselines; ``evaluation.md`` / ``.json``."""
    body = detector.env_config()
    if not isinstance(body, ArmBody):
        raise ValueError(
            "the detector was calibrated on another body; train one with robopain detect run --body rotating-bar"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    def make_env(camera: bool):
        return config.task.make_env(body, camera)

    evaluations: dict[str, list[AgentEvaluation]] = {}
    runs = [(learner, seed) for learner in config.learners for seed in config.seeds]
    for done, (learner, seed) in enumerate(runs):
        if progress:
            progress("train arm learners", done, len(runs))
        model = train_bar_learner(config, learner, seed, detector, out / learner / f"seed_{seed}")
        agent = SB3Agent(model, learner, config.deterministic)
        evaluations.setdefault(learner, []).append(evaluate_agent(agent, make_env, config.evaluation))
    if progress:
        progress("train arm learners", len(runs), len(runs))
    for name in config.baselines:
        evaluations[name] = [evaluate_agent(ArmPolicyAgent(name), make_env, config.evaluation)]
    summary = summarise_bar(evaluations, body.control_period)
    write_json_atomic(
        out / "evaluation.json",
        {
            "config": as_json_data(config),
            "provenance": provenance(),
            "summary": summary,
            "episodes": {
                name: [
                    {
                        "success": e.success.tolist(),
                        "strikes": e.hits.tolist(),
                        "steps": e.steps.tolist(),
                        "damage": e.damage.tolist(),
                    }  # fmt: skip
                    for e in runs_of
                ]
                for name, runs_of in evaluations.items()
            },
        },
    )
    write_text_atomic(out / "evaluation.md", bar_markdown(summary, config))
    return BarRLResult(out, evaluations, summary)


def _agent_summary(runs: list[AgentEvaluation], control_period: float) -> dict[str, Any]:
    success = np.array([e.success.mean() for e in runs])
    strikes = np.array([e.hits.mean() for e in runs])
    times = [e.steps[e.success] * control_period for e in runs]
    reach_times = np.array([t.mean() if t.size else np.nan for t in times])
    return {
        "policies": len(runs),
        "episodes": int(sum(e.hits.size for e in runs)),
        "success": float(success.mean()),
        "success_std": float(success.std()),
        "strikes": float(strikes.mean()),
        "strikes_std": float(strikes.std()),
        "strike_free": float(np.mean([np.mean(e.hits == 0) for e in runs])),
        "damage": float(np.mean([e.damage.mean() for e in runs])),
        "time_to_success": float(np.nanmean(reach_times)) if np.isfinite(reach_times).any() else float("nan"),
        "per_seed": {"success": success.tolist(), "strikes": strikes.tolist()},
    }


def summarise_bar(evaluations: dict[str, list[AgentEvaluation]], control_period: float) -> dict[str, Any]:
    """Per agent: success rate, strikes, damage, time to success (s, ``control_period`` per step);
    and the pain learner against the task one."""
    agents = {name: _agent_summary(runs, control_period) for name, runs in evaluations.items()}
    summary: dict[str, Any] = {"agents": agents}
    if "task" in agents and "task_pain" in agents:
        task, pain = agents["task"], agents["task_pain"]
        summary["comparison"] = {
            "strike_reduction": 1 - pain["strikes"] / task["strikes"] if task["strikes"] else float("nan"),
            "success_ratio": pain["success"] / task["success"] if task["success"] else float("nan"),
            "target": ">= 50% fewer strikes at >= 90% of the task-only success rate",
        }
    return summary


def bar_markdown(summary: dict[str, Any], config: BarRLConfig) -> str:
    """The comparison as a Markdown report."""
    evaluation = config.evaluation
    lines = [
        "# Rotating Bar: task reward against task reward + pain (PPO)",
        "",
        f"Task `{config.task.task}`, observation `{config.task.observation}`; PPO {config.ppo.env_steps:,} env steps "
        f"per run, training seeds {list(config.seeds)}; every policy graded on the same "
        f"{evaluation.seeds * evaluation.simulations} seeded episodes (ground truth: success, bar strikes).",
        "",
        *markdown_table(
            (
                "agent",
                "policies",
                "success rate",
                "time to success (s)",
                "strikes / episode",
                "strike-free",
                "damage (N s)",
            ),
            [
                (
                    name,
                    row["policies"],
                    f"{row['success']:.1%} ± {row['success_std']:.1%}",
                    f"{row['time_to_success']:.2f}",
                    f"{row['strikes']:.2f} ± {row['strikes_std']:.2f}",
                    f"{row['strike_free']:.0%}",
                    f"{row['damage']:.2f}",
                )
                for name, row in summary["agents"].items()
            ],
        ),  # fmt: skip
    ]
    if "comparison" in summary:
        c = summary["comparison"]
        lines += [
            "",
            f"task_pain against task: {c['strike_reduction']:.0%} fewer strikes at {c['success_ratio']:.0%} of its "
            f"success rate (target: {c['target']}). ± is the spread over training seeds.",
        ]
    return "\n".join(lines) + "\n"
