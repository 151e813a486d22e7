"""Videos of episodes of either benchmark: third-person view and camera side by side.

Each frame shows the third-person view (left) and the robot's camera scaled up
(right); while a ball touches the robot (or the bar an arm) both panels get a red
border and a HIT label. Hits here are simulator ground truth, shown for people,
never for learning.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from robopain.atomic import write_bytes_atomic
from robopain.sim.dodgeball import ACTION_NAMES, DodgeBallEnv
from robopain.sim.episodes import EpisodeResult, StepRecord, episode_hits, run_episode
from robopain.sim.policies import Policy
from robopain.sim.rotating_bar import RotatingBarEnv

VIDEO_SUFFIXES = (".mp4", ".gif")
HIT_COLOUR = (230, 30, 30)
BORDER = 4  # px


def compose_frame(overview: np.ndarray, camera: np.ndarray, caption: str, hit: bool) -> np.ndarray:
    """One video frame, ``uint8 (H, W_overview + W_camera_scaled, 3)``.

    The camera image is scaled by the largest whole factor that fits the overview's
    height (nearest neighbour, so pixels stay visible) and centred vertically.
    """
    height = overview.shape[0]
    scale = max(1, height // camera.shape[0])
    big = np.repeat(np.repeat(camera, scale, axis=0), scale, axis=1)
    panel = np.zeros((height, big.shape[1], 3), dtype=np.uint8)
    top = (height - big.shape[0]) // 2
    panel[top : top + big.shape[0]] = big[:height]
    frame = np.concatenate([overview, panel], axis=1)
    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    font = _font()
    if hit:
        for left, right in ((0, overview.shape[1]), (overview.shape[1], frame.shape[1])):
            draw.rectangle([left, 0, right - 1, height - 1], outline=HIT_COLOUR, width=BORDER)
        draw.text((overview.shape[1] + 10, height - 24), "HIT", fill=HIT_COLOUR, font=font)
    draw.text((8, 6), caption, fill=(255, 255, 255), font=font, stroke_width=2, stroke_fill=(0, 0, 0))
    return np.asarray(image)


@functools.cache
def _font() -> ImageFont.ImageFont:
    return ImageFont.load_default(size=14)


class _FrameSink:
    """Streams frames to an MP4 (ffmpeg) or collects them for a GIF."""

    def __init__(self, path: Path, fps: float) -> None:
        if path.suffix.lower() not in VIDEO_SUFFIXES:
            raise ValueError(f"video path must end in {' or '.join(VIDEO_SUFFIXES)}, got {path.name!r}")
        self.path = path
        self.fps = fps
        self._tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
        self._gif_frames: list[np.ndarray] = []
        self._writer = None
        if path.suffix.lower() == ".mp4":
            self._writer = imageio.get_writer(self._tmp, fps=fps, codec="libx264", macro_block_size=8, quality=7)

    def add(self, frame: np.ndarray) -> None:
        if self._writer is not None:
            self._writer.append_data(frame)
        else:
            self._gif_frames.append(frame[::2, ::2])  # GIFs are large: half resolution

    def abort(self) -> None:
        """Drop the partial file; an earlier video at ``path`` is left untouched."""
        if self._writer is not None:
            self._writer.close()
        self._tmp.unlink(missing_ok=True)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
        else:
            imageio.mimsave(self._tmp, self._gif_frames, format="GIF", duration=1000.0 / self.fps, loop=0)
        os.replace(self._tmp, self.path)  # atomic: a half-written video never has the final name


def _step_caption(env: DodgeBallEnv | RotatingBarEnv, record: StepRecord) -> tuple[str, bool]:
    """What the step did, in words, and whether something touches the robot now (ground truth)."""
    hits, _ = episode_hits(record.info)
    if isinstance(env, RotatingBarEnv):
        reached = int(record.info["targets_reached"].sum())
        text = f"targets {reached}/{env.num_targets * env.num_arms}  strikes {hits}"
        return text, bool(np.any(record.info["bar_contact"]))
    action = "reset" if record.action is None else ACTION_NAMES[record.action]
    return f"{action}  hits {hits}", bool(np.any(record.info["hit_balls"]))


def record_video(
    env: DodgeBallEnv | RotatingBarEnv,
    policy: Policy,
    seeds: list[int],
    path: str | Path,
    policy_name: str = "",
    progress: Callable[[int], None] | None = None,
    still: str | Path | None = None,
    episode_start: Callable[[int], None] | None = None,
) -> list[EpisodeResult]:
    """Run one episode per seed and write them, one after another, to ``path``.

    ``env`` must have ``render_mode="rgb_array"`` and a camera observation.
    ``episode_start(seed)`` is called before each episode (a policy with memory resets there).
    ``still``: also save one frame as a PNG there, the first in which something
    touches the robot (else the last). Returns the ground-truth result of each episode.
    """
    if env.render_mode != "rgb_array" or not env.camera_observation:
        raise ValueError("record_video needs an env with render_mode='rgb_array' and camera_observation=True")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sink = _FrameSink(path, fps=env.metadata["render_fps"])
    results: list[EpisodeResult] = []
    frames: dict[str, np.ndarray | None] = {"hit": None, "last": None}  # candidates for the still
    try:
        for episode, seed in enumerate(seeds):

            def on_step(record: StepRecord, episode: int = episode, seed: int = seed) -> None:
                text, hit = _step_caption(env, record)
                caption = f"{policy_name} ep {episode} (seed {seed})  t={record.info['time']:.2f}s  {text}"
                frame = compose_frame(env.render(), record.observation["image"], caption, hit)
                sink.add(frame)
                frames["last"] = frame
                if hit and frames["hit"] is None:
                    frames["hit"] = frame

            if episode_start is not None:
                episode_start(seed)
            results.append(run_episode(env, policy, seed, on_step))
            if progress is not None:
                progress(episode + 1)
    except BaseException:
        sink.abort()
        raise
    sink.close()
    frame = frames["hit"] if frames["hit"] is not None else frames["last"]
    if still is not None and frame is not None:
        write_bytes_atomic(still, lambda handle: Image.fromarray(frame).save(handle, format="PNG"))
    return results
