"""Detector-labelled one-ball videos: layout, labels from the detector, resuming, refusals."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import torch

from robopain.anticipate.videos import (
    SPLITS,
    VideoConfig,
    VideoDataError,
    collect_videos,
    load_video_ground_truth,
    load_videos,
)
from tests.fixtures import SMALL_VIDEOS


def test_videos_hold_frames_state_and_the_detector_flags(videos, detector):
    assert sum(len(videos.videos(split)) for split in SPLITS) == 6
    assert all(videos.videos(split) for split in SPLITS)
    video = videos.videos("train")[0]
    assert video.frames.dtype == np.uint8 and video.frames.shape[1:] == (64, 64, 3)
    assert video.state.shape == (len(video), 15)
    assert video.action[-1] == -1 and (video.action[:-1] == 2).all()  # stationary: "stop"
    assert video.score[0] == 0 and (video.flag == (video.score > detector.threshold)).all()
    assert videos.attrs["detector"] == detector.fingerprint()


def test_flags_come_from_the_detector_on_proprioception_alone(videos, detector):
    """Rescoring the stored states and actions with the same seed gives the stored scores."""
    rounds = {}
    for split in SPLITS:
        for video in videos.videos(split):
            rounds.setdefault(video.index // SMALL_VIDEOS.num_envs, []).append(video)
    for round_index, members in rounds.items():
        members.sort(key=lambda v: v.index)
        with torch.random.fork_rng():
            torch.manual_seed(SMALL_VIDEOS.seed * 1_000_003 + round_index)
            scores = detector.score_trajectories([(v.state, v.action[:-1].astype(np.int64)) for v in members])
        for video, score in zip(members, scores, strict=True):
            np.testing.assert_allclose(video.score[1:], score, rtol=1e-6)


def test_ground_truth_is_kept_apart_and_matches_the_frames(videos):
    truth = load_video_ground_truth(videos.path)
    assert len(truth.hits) == len(videos.columns["frames"])
    video = videos.videos("train")[0]
    hits, impulse = truth.of(video, videos)
    assert len(hits) == len(video) and hits[0] == 0 and (impulse >= 0).all()


def test_a_resumed_recording_equals_an_uninterrupted_one(detector, videos, tmp_path):
    path = tmp_path / "resumed.h5"
    collect_videos(VideoConfig(videos=3, num_envs=3, seed=5), detector, tmp_path / "first_round.h5")
    with pytest.raises(VideoDataError, match="different configuration"):
        collect_videos(SMALL_VIDEOS, detector, tmp_path / "first_round.h5")
    # an interruption during the second round: the file says one round, its datasets hold more
    collect_videos(SMALL_VIDEOS, detector, path)
    with h5py.File(path, "a") as handle:
        first_rows = int(handle["episode_length"][:3].sum())
        handle.attrs["rounds"], handle.attrs["rows"], handle.attrs["complete"] = 1, first_rows, False
    resumed = collect_videos(SMALL_VIDEOS, detector, path)
    for name in ("frames", "state", "score", "flag", "episode_start", "split"):
        np.testing.assert_array_equal(resumed.columns[name], videos.columns[name])


def test_bad_files_are_refused_with_the_fix(detector, videos, tmp_path):
    with pytest.raises(VideoDataError, match="does not exist"):
        load_videos(tmp_path / "missing.h5")
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5")
    with pytest.raises(VideoDataError, match="not a readable HDF5"):
        load_videos(junk)
    incomplete = tmp_path / "incomplete.h5"
    incomplete.write_bytes(videos.path.read_bytes())
    with h5py.File(incomplete, "a") as handle:
        handle.attrs["complete"] = False
    with pytest.raises(VideoDataError, match="incomplete"):
        load_videos(incomplete)
    corrupt = tmp_path / "corrupt.h5"
    corrupt.write_bytes(videos.path.read_bytes())
    with h5py.File(corrupt, "a") as handle:
        handle["episode_length"][0] += 5
    with pytest.raises(VideoDataError, match="corrupt"):
        load_videos(corrupt)


def test_another_detector_is_refused(detector, videos, trained):
    other = type(detector).from_models([trained.model], detector.settings)
    other.metadata, other.noise_model = detector.metadata, detector.noise_model
    other.set_threshold(detector.threshold * 2)
    with pytest.raises(VideoDataError, match="different detector"):
        collect_videos(SMALL_VIDEOS, other, videos.path)


def test_video_config_rejects_bad_values():
    with pytest.raises(ValueError, match="policy"):
        VideoConfig(policy="dance")
    with pytest.raises(ValueError, match="videos"):
        VideoConfig(videos=2)
    with pytest.raises(ValueError, match="compression"):
        VideoConfig(compression=12)


def test_a_file_from_before_a_new_setting_is_still_accepted(videos, detector, tmp_path):
    """A setting added later (here image_size) is taken at its default for older files."""
    import json

    older = tmp_path / "older.h5"
    older.write_bytes(videos.path.read_bytes())
    with h5py.File(older, "a") as handle:
        config = json.loads(handle.attrs["config"])
        del config["image_size"]
        handle.attrs["config"] = json.dumps(config)
    assert len(load_videos(older, SMALL_VIDEOS, detector).columns["frames"]) == len(videos.columns["frames"])


def test_the_launch_is_a_setting_of_the_videos(videos, detector, tmp_path):
    """The videos' env fires the ball as ``launch`` says, and a file of another launch is refused."""
    import json

    from robopain.anticipate.videos import make_camera_env
    from robopain.sim.launch import BallLaunch

    launch = BallLaunch(aim_from="launch_point")
    env = make_camera_env(detector.env_config(), VideoConfig(launch=launch))
    assert env.unwrapped.launch == launch
    env.close()
    other = tmp_path / "other_launch.h5"
    other.write_bytes(videos.path.read_bytes())
    with h5py.File(other, "a") as handle:
        config = json.loads(handle.attrs["config"])
        config["launch"]["aim_from"] = "launch_point"
        handle.attrs["config"] = json.dumps(config)
    with pytest.raises(VideoDataError, match="different configuration"):
        load_videos(other, SMALL_VIDEOS, detector)
