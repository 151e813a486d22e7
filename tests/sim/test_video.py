"""Videos: third-person view and robot camera side by side, hits marked."""

from __future__ import annotations

import imageio.v2 as imageio
import numpy as np
import pytest

from robopain.sim import BallLaunch, DodgeBallEnv
from robopain.sim.policies import make_policy
from robopain.sim.video import HIT_COLOUR, compose_frame, record_video


def test_compose_frame_puts_the_scaled_camera_beside_the_view_and_marks_hits():
    overview = np.full((128, 160, 3), 90, dtype=np.uint8)
    camera = np.full((32, 32, 3), 200, dtype=np.uint8)
    calm = compose_frame(overview, camera, "t=0", hit=False)
    hit = compose_frame(overview, camera, "t=0", hit=True)
    assert calm.shape == (128, 160 + 128, 3)  # camera scaled 4x to the view's height
    assert tuple(hit[64, 1]) == HIT_COLOUR and tuple(calm[64, 1]) != HIT_COLOUR
    assert tuple(calm[64, 160 + 64]) == (200, 200, 200)


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_record_video_writes_every_step_of_every_episode(tmp_path, suffix):
    launch = BallLaunch(position_std=(0, 0, 0), velocity_spread=(0, 0, 0), distance=1.5)
    env = DodgeBallEnv(1, launch=launch, render_mode="rgb_array", render_size=(96, 128), time_limit=1.0)
    path = tmp_path / f"episodes{suffix}"
    results = record_video(env, make_policy("stationary"), [0, 1], path, "stationary")
    frames = imageio.mimread(path, memtest=False)
    assert len(frames) == sum(r.steps + 1 for r in results)  # reset frame + one per step
    assert results[0].hits >= 1  # the aimed ball hits: some frames carry the red border
    reds = [
        np.all(frame[frame.shape[0] // 2, 1, :] > (180, 0, 0)) and frame[frame.shape[0] // 2, 1, 1] < 90
        for frame in frames
    ]
    assert any(reds) and not all(reds)
    assert not list(tmp_path.glob(".*partial*"))


def test_a_failed_recording_leaves_no_file_and_keeps_an_older_video(tmp_path):
    path = tmp_path / "v.mp4"
    path.write_bytes(b"older video")
    env = DodgeBallEnv(1, render_mode="rgb_array", render_size=(96, 128))

    def broken_policy(observation, rng):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        record_video(env, broken_policy, [0], path)
    assert path.read_bytes() == b"older video"
    assert not list(tmp_path.glob(".*partial*"))


def test_record_video_refuses_a_bad_suffix_or_an_env_without_rgb_array(tmp_path):
    with pytest.raises(ValueError, match="rgb_array"):
        record_video(DodgeBallEnv(1), make_policy("random"), [0], tmp_path / "v.mp4")
    env = DodgeBallEnv(1, render_mode="rgb_array", render_size=(96, 128))
    with pytest.raises(ValueError, match=".mp4 or .gif"):
        record_video(env, make_policy("random"), [0], tmp_path / "v.avi")


def test_unknown_policy_names_list_the_valid_ones():
    with pytest.raises(ValueError, match="stationary, random, 0, 1, 2, 3, 4"):
        make_policy("dodge")
