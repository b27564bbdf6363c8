"""The training data layer: the real pack, a hand-made layout, the split, windows, alignment, bad input."""

from __future__ import annotations

import shutil
from dataclasses import replace

import numpy as np
import pytest

from choreo.data import DataConfig
from choreo.constants import MUSIC_INPUT_DIM
from choreo.data import TrainingData, check_alignment, split_point
from choreo.metrics import beat_phase, motion_beats
from choreo.errors import DataError
from choreo.constants import HAS_AUDIO, HAS_BEATS

CONFIG = DataConfig(window=48, yaw_degrees=(-30.0, 0.0, 30.0))


def _small_pack(shared_data, tmp_path, clips):
    """A hand-made layout DATA/<style>/<clip>.npz linking to real pack clips (symlinks, nothing copied)."""
    pack = shared_data / "coach-v1"
    for style, name in clips:
        (tmp_path / style).mkdir(parents=True, exist_ok=True)
        (tmp_path / style / f"{name}.npz").symlink_to(pack / style / f"{name}.npz")
    return tmp_path


@pytest.fixture(scope="module")
def layout(shared_data, tmp_path_factory):
    root = tmp_path_factory.mktemp("layout")
    return _small_pack(shared_data, root, [
        ("locking", "motorica-locking-d02"), ("house", "aist-house-d19-mho0"), ("house", "aist-house-d19-mho1"), ("idol", "video2bvh-idol-cxk"),
    ])


@pytest.fixture(scope="module")
def data(layout):
    return TrainingData(layout, CONFIG)


def test_hand_made_layout_clips_and_music_input(data):
    assert data.styles == ["house", "idol", "locking"]
    assert data.summary()["clips"] == 4 and not data.skipped
    locking = data.by_style["locking"][0]
    assert locking.has_beats and not locking.has_audio  # Motorica: beats only
    assert np.all(locking.music[:, :36] == 0) and np.all(locking.music[:, HAS_AUDIO] == 0)
    assert locking.music[:, HAS_BEATS].mean() > 0.9
    house = data.by_style["house"][0]
    assert not house.has_beats and np.all(house.music == 0)  # AIST++ 2D: neither
    assert set(locking.poses) == {-30.0, 0.0, 30.0} and set(house.poses) == {0.0}  # yaw only for 3D clips
    for clip in data.clips:
        for view in clip.poses.values():
            assert view.shape == (clip.n_frames, 42) and np.isfinite(view).all()
        # model space: hips near 0, torso ~ 1
        p = clip.model_poses()
        torso = np.linalg.norm(p[:, 1] - p[:, 8], axis=-1)
        assert 0.8 < np.median(torso) < 1.2


def test_split_is_last_fifth_and_windows_respect_it(data):
    assert split_point(100) == 80 and split_point(1079) == 863
    rng = np.random.default_rng(0)
    clip = data.by_style["idol"][0]
    for _ in range(20):
        start = data._start(clip, 49, "train", rng)
        assert start + 49 <= clip.train_end
        start = data._start(clip, 49, "test", rng)
        assert start >= clip.train_end and start + 49 <= clip.n_frames
    assert all(s + 48 <= c.train_end for c, s in data.windows("train", 48))
    assert all(s >= c.train_end for c, s in data.windows("test", 48))


def test_batches_are_aligned_style_balanced_and_deterministic(data):
    batch = data.sample_batch(np.random.default_rng(1), 64, 48, 48)
    assert batch["music"].shape == (64, 48, MUSIC_INPUT_DIM) and batch["poses"].shape == (64, 49, 42)
    assert batch["reference"].shape == (64, 48, 42) and batch["mask"].shape == (64, 49, 42)
    assert len(set(batch["style"].tolist())) == 3
    again = data.sample_batch(np.random.default_rng(1), 64, 48, 48)
    for key in batch:
        np.testing.assert_array_equal(batch[key], again[key])
    # without augmentation a window is exactly the clip's frames, music frame t+1 with pose frame t+1
    plain = data.sample_batch(np.random.default_rng(2), 8, 48, 48, augment=False)
    for b in range(8):
        clip = data.by_style[data.styles[plain["style"][b]]][0] if data.styles[plain["style"][b]] != "house" else None
        if clip is None:
            continue
        view = clip.poses[0.0]
        matches = [s for s in range(clip.train_end - 48) if np.array_equal(view[s : s + 49], plain["poses"][b])]
        assert len(matches) == 1
        np.testing.assert_array_equal(clip.music[matches[0] + 1 : matches[0] + 49], plain["music"][b])


def test_reference_comes_from_another_clip_of_the_style(data):
    batch = data.sample_batch(np.random.default_rng(3), 32, 48, 48, augment=False)
    house = [data.by_style["house"][0].poses[0.0], data.by_style["house"][1].poses[0.0]]
    for b in np.flatnonzero(batch["style"] == data.styles.index("house")):
        target_in = [any(np.array_equal(h[s : s + 49], batch["poses"][b]) for s in range(len(h) - 48)) for h in house]
        ref_in = [any(np.array_equal(h[s : s + 48], batch["reference"][b]) for s in range(len(h) - 47)) for h in house]
        assert target_in != ref_in


def test_mirror_augmentation_swaps_sides(data):
    config = replace(CONFIG, mirror_prob=1.0, scale_jitter=0.0, shift_jitter=0.0)
    poses = data.by_style["idol"][0].poses[0.0][:10]
    mirrored = TrainingData._augment(type("D", (), {"config": config})(), poses, np.random.default_rng(0), True).reshape(10, 21, 2)
    p = poses.reshape(10, 21, 2)
    np.testing.assert_allclose(mirrored[:, 2, 0], -p[:, 5, 0])  # RShoulder <- -LShoulder x
    np.testing.assert_allclose(mirrored[:, 2, 1], p[:, 5, 1])


def test_alignment_finds_a_known_shift():
    fps, period = 30, 0.5
    t = np.arange(900) / fps
    beats = np.arange(0, 30, period)
    # a dance whose speed dips 0.2 beat after each beat
    speed = 1.2 - np.cos(2 * np.pi * ((t - 0.5 / fps) / period - 0.2))  # x[t] - x[t-1] is the speed at t - 1/2
    x = np.cumsum(speed) / fps
    poses = np.zeros((900, 21, 2), np.float32)
    poses[:, :, 0] = x[:, None]
    events = motion_beats(poses, fps)
    assert np.nanmedian(beat_phase(events, beats)) == pytest.approx(0.2, abs=0.04)
    result = check_alignment("synthetic", poses, beats)
    assert result.beat_phase == pytest.approx(0.2, abs=0.04) and result.beat_resultant > 0.9
    assert result.slow_phase == pytest.approx(0.2, abs=0.03) and result.consistency > 0.95 and result.depth > 0.3
    assert result.correction_s == pytest.approx(0.2 * period, abs=0.015)
    # random slow-downs: inconsistent, nothing corrected
    rng = np.random.default_rng(0)
    noisy = np.cumsum(rng.normal(size=(900, 21, 2)), axis=0).astype(np.float32)
    assert check_alignment("noise", noisy, beats).correction_s == 0.0


def test_bad_training_dirs(shared_data, tmp_path):
    with pytest.raises(DataError, match="not found"):
        TrainingData(tmp_path / "missing", CONFIG)
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no clips"):
        TrainingData(tmp_path / "empty", CONFIG)
    root = _small_pack(shared_data, tmp_path / "a", [("idol", "video2bvh-idol-cxk")])
    (root / "broken").mkdir()
    (root / "broken" / "bad.npz").write_bytes(b"not an npz")
    with pytest.raises(DataError, match="broken"):  # a style with no readable clip
        TrainingData(root, CONFIG)
    (root / "idol" / "bad.npz").write_bytes(b"garbage")
    shutil.rmtree(root / "broken")
    data = TrainingData(root, CONFIG)  # the unreadable clip among good ones is skipped and counted
    assert data.summary()["skipped"] == 1 and data.skipped[0][0] == "idol/bad"
    with pytest.raises(DataError, match="shorter than one window"):
        TrainingData(root, replace(CONFIG, window=5000))
