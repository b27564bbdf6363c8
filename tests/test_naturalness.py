"""choreo.metrics.naturalness (issue 19): synthetic dances with known answers, and real pack clips.

Real clips come from ../shared/data (``CHOREO_SHARED``); those tests skip cleanly when it is absent.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from choreo import skeleton
from choreo.constants import FPS
from choreo.metrics import naturalness as N
from choreo.motion_io import read_motion

J = skeleton.JOINT_INDEX


# ------------------------------------------------------------------------------------------- helpers
def standing(t: int = 300, sway: float = 0.0, seed: int = 0) -> np.ndarray:
    """A stick figure (T, 21, 2) in model space (torso 1, y up), feet on the floor, arms swinging at 1 Hz;
    ``sway``: the arms' and head's random wobble (torso lengths)."""
    base = {
        "Nose": (0, 1.45), "Neck": (0, 1.0), "RShoulder": (-0.35, 1.0), "RElbow": (-0.45, 0.6), "RWrist": (-0.5, 0.2),
        "LShoulder": (0.35, 1.0), "LElbow": (0.45, 0.6), "LWrist": (0.5, 0.2), "MidHip": (0, 0), "RHip": (-0.2, 0),
        "RKnee": (-0.22, -0.9), "RAnkle": (-0.24, -1.8), "LHip": (0.2, 0), "LKnee": (0.22, -0.9), "LAnkle": (0.24, -1.8),
        "REar": (-0.14, 1.45), "LEar": (0.14, 1.45), "RHand": (-0.52, 0.05), "LHand": (0.52, 0.05),
        "RToe": (-0.26, -2.0), "LToe": (0.26, -2.0),
    }  # fmt: skip
    pose = np.array([base[n] for n in skeleton.JOINTS], np.float64)
    time = np.arange(t) / FPS
    poses = np.repeat(pose[None], t, axis=0)
    for name, side in (("RWrist", -1), ("LWrist", 1), ("RHand", -1), ("LHand", 1), ("RElbow", -1), ("LElbow", 1)):
        reach = 0.35 if "Elbow" not in name else 0.15
        poses[:, J[name], 0] += side * reach * np.sin(2 * np.pi * time)
        poses[:, J[name], 1] += reach * (1 - np.cos(2 * np.pi * time))
    if sway:
        rng = np.random.default_rng(seed)
        upper = [J[n] for n in ("Nose", "REar", "LEar", "RWrist", "LWrist", "RHand", "LHand")]
        noise = np.cumsum(rng.normal(0, sway, (t, len(upper), 2)), axis=0)
        poses[:, upper] += noise - noise.mean(axis=0)
    return poses


def morph_join(a: np.ndarray, b: np.ndarray, frames: int = 16) -> np.ndarray:
    """``a`` then ``b``, joined by graph-v1's kind of blend: ``b`` offset to start where ``a`` ended, the
    offset fading out along a straight line over ``frames`` frames."""
    b = b.copy()
    offset = a[-1] - b[0]
    fade = np.clip(1 - np.arange(len(b)) / frames, 0, 1)[:, None, None]
    return np.concatenate([a, b + offset[None] * fade])


def pack_clips(shared_data, style: str | None = None, dims: int | None = None, limit: int = 99) -> list[dict]:
    manifest = json.loads((shared_data / "coach-v1" / "manifest.json").read_text())
    return [c for c in manifest["clips"] if (style is None or c["style"] == style) and (dims is None or c["dims"] == dims)][:limit]


def raw_and_model(shared_data, clip: dict) -> tuple[np.ndarray, np.ndarray]:
    """A pack clip as (front view WITH travel in torso lengths, model space)."""
    motion = read_motion(shared_data / "coach-v1" / clip["file"])
    if motion.joints3d is not None:
        raw = skeleton.project(skeleton.fill_missing(motion.joints3d, motion.confidence))
    else:
        raw = skeleton.fill_missing(motion.poses, motion.confidence)
    raw = raw / skeleton.torso_length(raw)
    return raw.astype(np.float64), skeleton.normalize(raw)[0].astype(np.float64)


# ------------------------------------------------------------------------------------------- synthetic
def test_recentred_removes_travel_and_keeps_a_model_space_dance():
    dance = standing(240)
    travelling = dance.copy()
    travelling[..., 0] += np.linspace(0, 3, len(dance))[:, None]
    inner = slice(15, -15)  # the 1-s average is truncated at the ends, where a steady travel leaves a lag
    assert np.abs(N.recentred(travelling)[inner] - N.recentred(dance)[inner]).max() < 0.01
    assert np.abs(N.recentred(dance) - dance).max() < 0.05


def test_pseudo_joins_every_second_beat_or_every_second():
    beats = np.arange(0.5, 10, 0.5)
    np.testing.assert_array_equal(N.pseudo_joins(300, beats), np.round(beats[::2] * FPS).astype(int))
    np.testing.assert_array_equal(N.pseudo_joins(100, None, every_frames=30), [30, 60, 90])
    # a skipped beat is filled in (the grid stays regular)
    assert len(N.pseudo_joins(300, np.delete(beats, 3))) == len(N.pseudo_joins(300, beats))


def test_a_straight_line_morph_raises_the_join_acceleration():
    dance = standing(600, sway=0.004)
    joins = np.arange(60, 600, 60)
    # the same dance, cut into 2-s pieces played in another order and joined by straight-line morphs
    pieces = [dance[s : s + 60] for s in (300, 0, 420, 120, 540, 240, 60, 480, 180, 360)]
    morphed = pieces[0]
    for piece in pieces[1:]:
        morphed = morph_join(morphed, piece)
    own = N.join_acceleration_ratio(dance, joins)
    cut = N.join_acceleration_ratio(morphed, joins)
    assert 0.7 < own < 1.4
    assert cut > 1.3 * own


def test_join_acceleration_ratio_without_joins_is_nan():
    assert np.isnan(N.join_acceleration_ratio(standing(90), []))
    assert np.isnan(N.join_acceleration_ratio(standing(90), [0]))  # frame 0 is no join


def test_join_bone_change_sees_a_change_of_body_and_nothing_else():
    a = standing(90)
    longer = standing(90)
    longer[:, [J["RKnee"], J["RAnkle"], J["RToe"]], 1] -= np.array([0.0, 0.25, 0.25])  # the right shin +28 %
    same = N.join_bone_change(np.concatenate([a, a]), [90])
    assert same["share_above"] == 0.0 and same["max"] < 1e-6
    changed = N.join_bone_change(morph_join(a, longer), [90])
    assert changed["share_above"] == 1.0
    assert changed["max"] == pytest.approx(0.25 / 0.9, rel=0.05)


def test_a_still_foot_is_planted_at_zero_speed_and_a_sliding_one_at_its_speed():
    still = standing(300)
    contacts = N.foot_contacts(still)
    assert contacts.all()
    assert N.planted_foot_speed(still) == pytest.approx(0.0, abs=1e-9)
    sliding = still.copy()
    speed = 0.4  # torso/s = 20 cm/s: the whole figure skates to the right
    sliding[..., 0] += speed * np.arange(300)[:, None] / FPS
    assert N.planted_foot_speed(sliding) == pytest.approx(speed, rel=1e-6)
    # a lifted foot is not planted
    lifted = still.copy()
    lifted[100:200, [J["LKnee"], J["LAnkle"], J["LToe"]], 1] += 0.5
    contacts = N.foot_contacts(lifted)
    assert contacts[:, 0].all() and not contacts[120:180, 1].any()


def test_one_frame_spikes_and_swaps_are_counted_per_minute():
    dance = standing(1800, sway=0.003)  # one minute
    base = N.spikes_per_minute(dance)
    assert base["events"] == 0.0 and base["minutes"] == pytest.approx(1.0)
    spiked = dance.copy()
    for frame, joint in ((200, "RWrist"), (700, "LKnee"), (1300, "Nose")):
        spiked[frame, J[joint]] += (0.4, -0.3)
    counted = N.spikes_per_minute(spiked)
    assert counted["spikes"] == pytest.approx(3.0) and counted["swaps"] == 0.0
    swapped = dance.copy()
    arms = [J[n] for n in ("RShoulder", "RElbow", "RWrist", "RHand", "LShoulder", "LElbow", "LWrist", "LHand")]
    swapped[900, arms] = dance[900, [skeleton.MIRROR[j] for j in arms]]
    got = N.spikes_per_minute(swapped)
    assert got["swaps"] == pytest.approx(1.0) and got["events"] == pytest.approx(1.0)
    # two minutes: the same three spikes are 1.5 a minute
    assert N.spikes_per_minute(np.concatenate([spiked, dance]))["spikes"] == pytest.approx(1.5)


def test_hip_travel_measures_the_path_and_the_frame():
    still = standing(1800)
    assert N.hip_travel(still)["per_minute"] < 1e-6 and N.hip_travel(still)["in_frame"]
    walking = still.copy()
    walking[..., 0] += (1.5 * np.sin(2 * np.pi * np.arange(1800) / 1800))[:, None]  # out and back, +-1.5 torso
    got = N.hip_travel(walking)
    assert got["per_minute"] == pytest.approx(6.0, rel=0.03) and got["range"] == pytest.approx(3.0, rel=0.03)
    assert got["max_abs_x"] == pytest.approx(1.5, rel=0.03) and got["in_frame"]
    far = still.copy()
    far[..., 0] += np.linspace(0, 4, 1800)[:, None]
    assert not N.hip_travel(far)["in_frame"]
    assert N.hip_travel(far, centre=None)["max_abs_x"] == pytest.approx(2.0, rel=0.03)


def test_loud_quiet_speed_ratio_and_its_guard():
    t = 1200
    dance = standing(t)
    rms = np.where(np.arange(t) < t // 2, 0.02, 0.2)  # 20 dB: quiet first half, loud second
    deaf = N.loud_quiet_speed_ratio(dance, rms)
    assert deaf["ratio"] == pytest.approx(1.0, abs=0.05) and deaf["contrast_db"] == pytest.approx(20.0, abs=0.5)
    calm = dance.copy()
    half = np.arange(t // 2)
    calm[half] = dance[0] + 0.5 * (dance[half] - dance[0])  # half the movement in the quiet half
    assert N.loud_quiet_speed_ratio(calm, rms)["ratio"] == pytest.approx(0.5, abs=0.05)
    flat = N.loud_quiet_speed_ratio(calm, np.full(t, 0.1) + 0.001 * np.sin(np.arange(t)))
    assert np.isnan(flat["ratio"]) and flat["contrast_db"] < 1.0


# ------------------------------------------------------------------------------------------- real clips
@pytest.fixture(scope="module")
def rumba(shared_data):
    return [raw_and_model(shared_data, c) for c in pack_clips(shared_data, "rumba", limit=6)]


def test_two_sample_test_real_vs_itself_is_chance_and_real_vs_jittered_is_not(rumba):
    models = [m for _, m in rumba]
    # every clip's windows dealt alternately to two "dances": the same motion on both sides
    a = [m[(np.arange(len(m)) // 30) % 2 == 0] for m in models]
    b = [m[(np.arange(len(m)) // 30) % 2 == 1] for m in models]
    names = [f"clip {k}" for k in range(len(models))]  # one clip's two halves in one fold
    details: dict = {}
    same = N.two_sample_accuracy(a, b, groups=(names, names), details=details)
    assert 0.4 < same < 0.6 and details["folds"] == 5 and details["split"] == []
    # without the clips as groups, a fold trains on a clip's one side and tests its other: below chance
    assert N.two_sample_accuracy(a, b) < same
    rng = np.random.default_rng(0)
    jittered = [m + rng.normal(0, 0.03, m.shape) for m in a]  # 1.5 cm of detector noise per frame
    assert N.two_sample_accuracy(jittered, b) > 0.95
    # one dance per side: cut into pieces so that the folds stay grouped, and said so
    details = {}
    assert np.isfinite(N.two_sample_accuracy(a[:1], b[:1], details=details))
    assert details["split"] == ["generated", "real"]


def test_real_mocap_feet_hold_and_travel_is_kept_only_with_travel(shared_data):
    raw, model = raw_and_model(shared_data, pack_clips(shared_data, "popping", limit=1)[0])
    # Motorica's optical mocap: planted feet move a few cm/s
    assert N.planted_foot_speed(raw) * N.CM_PER_TORSO < 5.0
    # the model-space clip lost the hip's travel: it travels less, and its feet skate more
    assert N.hip_travel(model)["per_minute"] < 0.5 * N.hip_travel(raw)["per_minute"]
    assert N.planted_foot_speed(model) > N.planted_foot_speed(raw)


def test_real_clips_are_smooth_at_their_beats_and_keep_their_body(rumba):
    for raw, model in rumba[:3]:
        joins = N.pseudo_joins(len(model), None, every_frames=30)
        assert 0.7 < N.join_acceleration_ratio(model, joins) < 1.3
        assert N.join_bone_change(model, joins)["median"] < 0.1
        assert N.spikes_per_minute(raw)["events"] < 1.0  # clean mocap


def test_the_detector_glitches_of_2d_clips_are_found(shared_data):
    clip = pack_clips(shared_data, "hiphop", dims=2, limit=1)[0]
    raw, _ = raw_and_model(shared_data, clip)
    assert N.spikes_per_minute(raw)["events"] > 2.0  # AIST++ 2D keypoints: the issue counts 4-13 a minute


def test_two_sample_groups_keep_a_clip_on_one_side_of_every_fold(rumba):
    models = [m for _, m in rumba]
    first, second = [m[: len(m) // 2] for m in models], [m[len(m) // 2 :] for m in models]
    names = [f"clip {k}" for k in range(len(models))]
    details: dict = {}
    grouped = N.two_sample_accuracy(first, second, groups=(names, names), details=details)
    assert details["groups_generated"] == details["groups_real"] == len(models) and details["folds"] == 5
    assert 0.3 < grouped < 0.8
    with pytest.raises(ValueError):
        N.two_sample_accuracy(first, second, groups=(names[:-1], names))
