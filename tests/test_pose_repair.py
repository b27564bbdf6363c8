"""Implausible skeletons out of video poses (choreo.pose.repair): long bones, collapsed frames, spike
repairs that stretch a bone, a camera zoom left alone, and a real video's collapsed skeleton."""

from __future__ import annotations

import numpy as np
import pytest

from choreo.pose import blazepose
from choreo.pose.blazepose import CHOREO_VOCABULARY as NAMES
from choreo.pose.repair import STRETCH_TORSO, implausible_points, undo_stretching_repairs
from choreo.pose.smooth import smooth_video_poses

from conftest import DATA, has_mediapipe

I = {n: i for i, n in enumerate(NAMES)}
FPS = 30.0
TORSO = 100.0  # pixels
COUPLE = DATA / "video" / "hiphop-couple.mp4"


def body(T: int = 150, seed: int = 0) -> np.ndarray:
    """A stick figure in pixels (torso 100 px, y down) whose limbs swing at fixed lengths (upper arm 60,
    forearm 50, thigh and shin 85 px): ``(T, 23, 2)``."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / FPS
    x = np.zeros((T, len(NAMES), 2))
    centre = np.stack([300 + 20 * np.sin(2 * np.pi * 0.3 * t), 300 + 5 * np.sin(2 * np.pi * 0.7 * t)], axis=1)
    for side, sign in (("L", 1), ("R", -1)):
        x[:, I[side + "Shoulder"]] = centre + (sign * 40, -100)
        x[:, I[side + "Hip"]] = centre + (sign * 25, 0)
        for root, parts, lengths, down in (("Shoulder", ("Elbow", "Wrist", "Hand"), (60, 50, 18), 0.4),
                                           ("Hip", ("Knee", "Ankle"), (85, 85), 0.1)):
            prev = x[:, I[side + root]]
            for part, length in zip(parts, lengths):
                angle = np.pi / 2 - sign * down + 0.5 * np.sin(2 * np.pi * rng.uniform(0.5, 1.5) * t + rng.uniform(0, 6))
                prev = prev + length * np.stack([np.cos(angle), np.sin(angle)], axis=1)
                x[:, I[side + part]] = prev
        x[:, I[side + "Heel"]] = x[:, I[side + "Ankle"]] + (0, 8)
        x[:, I[side + "Toe"]] = x[:, I[side + "Ankle"]] + (sign * 20, 10)
        x[:, I[side + "Eye"]] = centre + (sign * 8, -135)
        x[:, I[side + "Ear"]] = centre + (sign * 15, -130)
    x[:, I["Nose"]] = centre + (0, -128)
    return x


def in_torso(x: np.ndarray) -> np.ndarray:
    return x / TORSO


def test_a_clean_body_loses_nothing_even_through_a_camera_zoom():
    x = body()
    conf = np.ones(x.shape[:2])
    reject, report = implausible_points(in_torso(x), conf, NAMES, FPS)
    assert not reject.any() and report.collapsed_frames == report.long_bone_points == 0
    zoom = np.clip((np.arange(len(x)) - 40) / 60, 0, 1)[:, None, None] * 0.6 + 1  # 1 -> 1.6 x in 2 s
    zoomed = (x - 300) * zoom + 300
    reject, _ = implausible_points(in_torso(zoomed), conf, NAMES, FPS)
    assert not reject.any()  # every bone grew with the body: the local scale follows the zoom


def test_a_long_forearm_loses_the_wrist_and_hand_only():
    x = body()
    conf = np.ones(x.shape[:2])
    forearm = x[60:64, I["LWrist"]] - x[60:64, I["LElbow"]]
    shift = forearm / np.linalg.norm(forearm, axis=-1, keepdims=True) * (STRETCH_TORSO * TORSO + 30)
    x[60:64, I["LWrist"]] += shift  # 4 frames: longer than any spike repair
    x[60:64, I["LHand"]] += shift
    reject, report = implausible_points(in_torso(x), conf, NAMES, FPS)
    assert reject[60:64, I["LWrist"]].all() and reject[60:64, I["LHand"]].all()
    assert reject.sum() == 8 and report.long_bone_points == 8 and report.collapsed_frames == 0


def test_collapsed_and_unsure_frames_lose_every_point():
    x = body()
    conf = np.ones(x.shape[:2])
    chest = x[90, [I["LShoulder"], I["RShoulder"]]].mean(axis=0)
    x[90] = chest + 0.35 * (x[90] - chest)  # a small skeleton over the chest
    conf[120, I["RHip"]] = 0.5  # the model unsure where the hip is
    reject, report = implausible_points(in_torso(x), conf, NAMES, FPS)
    assert reject[90].all() and reject[120].all()
    assert reject.sum() == 2 * len(NAMES) and report.collapsed_frames == 2


def test_a_stretching_spike_repair_is_undone_and_a_true_one_kept():
    before = in_torso(body(10))
    after = before.copy()
    t, elbow, wrist = 5, I["LElbow"], I["LWrist"]
    after[t, elbow] = before[t, wrist] + (before[t, wrist] - before[t, elbow]) * 2  # repair puts the elbow far off
    kept_frame = 7
    before[kept_frame, wrist] += (0.8, 0)  # a true spike: the detector threw the wrist off
    assert undo_stretching_repairs(before, after, [(t, elbow), (kept_frame, wrist)], NAMES, 0.2) == 1
    np.testing.assert_array_equal(after[t, elbow], before[t, elbow])  # undone
    assert not np.array_equal(after[kept_frame, wrist], before[kept_frame, wrist])  # kept


def test_the_filter_does_not_smear_a_rejected_limb_over_its_neighbours():
    truth = body()
    raw = truth.copy()
    forearm = truth[60:64, I["LWrist"]] - truth[60:64, I["LElbow"]]
    shift = forearm / np.linalg.norm(forearm, axis=-1, keepdims=True) * (STRETCH_TORSO * TORSO + 30)
    raw[60:64, I["LWrist"]] += shift  # 4 frames: the wrist put on someone else's hand, 0.8 torso away
    raw[60:64, I["LHand"]] += shift
    conf = np.ones(raw.shape[:2])
    out, c, report = smooth_video_poses(raw, conf, NAMES, FPS)
    assert (c[60:64, I["LWrist"]] == 0).all() and report.long_bone_points >= 8
    near = [57, 58, 59, 64, 65, 66]  # the frames around: as the body was, not pulled towards the error
    assert np.abs(out[near, I["LWrist"]] - truth[near, I["LWrist"]]).max() < 3
    assert (c[near] > 0).all() and report.collapsed_frames == 0


@pytest.mark.shared
@pytest.mark.slow
@pytest.mark.skipif(not (COUPLE.is_file() and has_mediapipe()),
                    reason=f"needs {COUPLE} (set CHOREO_SHARED) and MediaPipe (requirements-video.txt)")
def test_a_real_videos_collapsed_skeleton_becomes_a_gap(tmp_path, monkeypatch):
    # 1.4-3.0 s of hiphop-couple.mp4 (the window's most prominent dancer): for a few frames near 2.2 s, while the title
    # covers him, the model draws a small skeleton over the dancer's head (checked by eye on the frames)
    from choreo.pose import read_video

    monkeypatch.setenv("CHOREO_CACHE_DIR", str(tmp_path))
    poses = read_video(COUPLE, start=1.4, end=3.0)
    kp, conf = blazepose.to_choreo_names(poses.landmarks[0], poses.visibility[0])
    seen = np.isfinite(kp).all(-1).any(-1)
    out, c, report = smooth_video_poses(kp, conf, NAMES, poses.info.fps)
    assert report.collapsed_frames >= 1, report
    lost = seen & ~(c > 0).any(-1)
    assert 1 <= lost.sum() <= 0.25 * seen.sum()  # those frames became gaps, the dancer's other frames did not
