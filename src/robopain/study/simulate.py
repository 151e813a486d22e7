"""The ``simulate`` stage: Dodge Ball episodes with fixed policies, a summary and a video.

It answers the benchmark's first questions - how often does a stationary or a
randomly moving robot get hit with 1 and with 8 balls - and writes a video of
balls flying at the slipping robot. Hits are simulator ground truth: this stage
evaluates the benchmark, it trains nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robopain.atomic import write_json_atomic, write_text_atomic
from robopain.sim.dodgeball import DodgeBallEnv
from robopain.sim.episodes import EpisodeResult, HitSummary, run_episode, summarise
from robopain.sim.policies import make_policy
from robopain.sim.video import VIDEO_SUFFIXES, record_video
from robopain.tables import markdown_table

Progress = Callable[[str, int, int], None]  # (task, done, total)
SCENE = "scene.png"
"""A frame of the video (the first showing a hit): the thesis' figure 3.1."""


@dataclass(frozen=True)
class SimulateConfig:
    """Which episodes the ``simulate`` stage runs and records."""

    episodes: int = 20
    """Episodes per ball count and policy."""
    ball_counts: tuple[int, ...] = (1, 8)
    """Numbers of balls to simulate (1 is DodgeBall-v0, 8 is DodgeBall8-v0)."""
    policies: tuple[str, ...] = ("stationary", "random")
    """Fixed policies: stationary, random, or an action index 0-4."""
    seed: int = 0
    """Seed of the first episode; episode k uses seed + k."""
    video_episodes: int = 2
    """Episodes in the video (0: no video)."""
    video_balls: int = 8
    """Balls in the video's episodes."""
    video_policy: str = "random"
    """Policy driving the robot in the video."""
    video_name: str = "dodgeball.mp4"
    """File name of the video inside the stage directory (.mp4 or .gif)."""

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise ValueError(f"simulate.episodes must be >= 1, got {self.episodes}")
        if not self.ball_counts or any(n < 0 for n in self.ball_counts):
            raise ValueError(f"simulate.ball_counts must be non-empty counts >= 0, got {self.ball_counts}")
        if self.video_episodes < 0 or self.video_balls < 0:
            raise ValueError("simulate.video_episodes and simulate.video_balls must be >= 0")
        for name in (*self.policies, self.video_policy):
            make_policy(name)  # raises with the valid names
        if Path(self.video_name).name != self.video_name or "\\" in self.video_name or self.video_name.startswith("."):
            raise ValueError(
                f"simulate.video_name must be a plain file name (no folders, not hidden), got {self.video_name!r}; "
                "the video is written inside the stage's directory"
            )
        if not self.video_name.lower().endswith(VIDEO_SUFFIXES):
            raise ValueError(f"simulate.video_name must end in {' or '.join(VIDEO_SUFFIXES)}, got {self.video_name!r}")


@dataclass(frozen=True)
class SimulateResult:
    summaries: list[tuple[str, HitSummary]]  # (policy, summary) per ball count and policy
    video: Path | None


def run_simulate(config: SimulateConfig, out_dir: Path, progress: Progress | None = None) -> SimulateResult:
    """Run the stage into ``out_dir``: ``summary.json``, ``summary.md``, the video and its still (``scene.png``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    seeds = list(range(config.seed, config.seed + config.episodes))
    summaries: list[tuple[str, HitSummary]] = []
    episodes: dict[str, list[dict[str, Any]]] = {}
    for num_balls in config.ball_counts:
        env = DodgeBallEnv(num_balls, camera_observation=False)
        for policy_name in config.policies:
            task = f"{num_balls} ball(s), {policy_name}"
            results: list[EpisodeResult] = []
            for seed in seeds:
                results.append(run_episode(env, make_policy(policy_name), seed))
                if progress:
                    progress(task, len(results), len(seeds))
            summaries.append((policy_name, summarise(results, num_balls)))
            episodes[f"{num_balls}:{policy_name}"] = [r.as_dict() for r in results]
        env.close()

    video = None
    if config.video_episodes:
        env = DodgeBallEnv(config.video_balls, render_mode="rgb_array", render_size=(256, 384))
        video_seeds = list(range(config.seed, config.seed + config.video_episodes))
        task = f"video, {config.video_balls} balls"
        record_video(
            env,
            make_policy(config.video_policy),
            video_seeds,
            out_dir / config.video_name,
            policy_name=config.video_policy,
            progress=(lambda done: progress(task, done, len(video_seeds))) if progress else None,
            still=out_dir / SCENE,
        )
        env.close()
        video = out_dir / config.video_name

    write_json_atomic(
        out_dir / "summary.json",
        {"summaries": [{"policy": p, **s.as_dict()} for p, s in summaries], "episodes": episodes},
    )
    write_text_atomic(out_dir / "summary.md", summary_markdown(summaries))
    return SimulateResult(summaries=summaries, video=video)


SUMMARY_COLUMNS = (
    "balls", "policy", "episodes", "hits/episode", "balls hit", "episodes hit", "damage N·s", "steps", "truncated",
)  # fmt: skip


def summary_rows(summaries: list[tuple[str, HitSummary]]) -> list[tuple[str, ...]]:
    return [
        (
            str(s.num_balls),
            policy,
            str(s.episodes),
            f"{s.mean_hits:.2f} ± {s.std_hits:.2f}",
            f"{s.ball_hit_rate:.1%}",
            f"{s.episode_hit_rate:.1%}",
            f"{s.mean_damage:.2f}",
            f"{s.mean_steps:.0f}",
            str(s.truncated),
        )
        for policy, s in summaries
    ]


def summary_markdown(summaries: list[tuple[str, HitSummary]]) -> str:
    lines = [
        "# Dodge Ball: ground-truth hits of fixed policies",
        "",
        *markdown_table(SUMMARY_COLUMNS, summary_rows(summaries)),
    ]
    return "\n".join(lines) + "\n"
