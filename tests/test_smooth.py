"""Video poses cleaned before they become a clip (choreo.pose.smooth): swaps, spikes, jitter, gaps."""

from __future__ import annotations

import numpy as np

from choreo.pose.blazepose import CHOREO_VOCABULARY as NAMES
from choreo.pose.smooth import one_euro, smooth_video_poses

I = {n: i for i, n in enumerate(NAMES)}
FPS = 30.0


def dancing(T: int = 240, seed: int = 0) -> np.ndarray:
    """A smooth figure in pixels (torso ~ 100 px) moving up to 1.5 Hz: (T, 23, 2)."""
    rng = np.random.default_rng(seed)
    base = rng.uniform(200, 400, (len(NAMES), 2))
    for name, xy in (("LShoulder", (340, 200)), ("RShoulder", (260, 200)), ("LHip", (330, 300)), ("RHip", (270, 300))):
        base[I[name]] = xy
    for side, sign in (("L", 1), ("R", -1)):  # limbs well apart from their mirror, as a body has them
        for k, part in enumerate(("Elbow", "Wrist", "Hand", "Knee", "Ankle", "Heel", "Toe")):
            base[I[side + part]] = (300 + sign * (60 + 10 * k), 220 + 25 * k)
    t = np.arange(T)[:, None, None] / FPS
    return base + 20 * np.sin(2 * np.pi * rng.uniform(0.3, 1.5, (1, len(NAMES), 2)) * t + rng.uniform(0, 6, (1, len(NAMES), 2)))


def test_swaps_and_spikes_are_repaired_and_clean_motion_is_left_alone():
    truth = dancing()
    rng = np.random.default_rng(1)
    raw = truth + rng.normal(0, 1.5, truth.shape)
    conf = np.ones(truth.shape[:2])
    _, _, report = smooth_video_poses(raw, conf, NAMES, FPS)
    assert report.swapped_frames == 0 and report.spike_points == 0  # nothing to repair: nothing repaired
    broken = raw.copy()
    broken[60, I["LWrist"]] += (70, -50)  # one-frame spike
    broken[100:102, I["RKnee"]] += (-60, 40)  # two-frame spike
    left = [I[n] for n in NAMES if n.startswith("L")]
    right = [I["R" + n[1:]] for n in NAMES if n.startswith("L")]
    broken[150:153, left + right] = broken[150:153, right + left]  # the detector's left and right, 3 frames
    out, c, report = smooth_video_poses(broken, conf, NAMES, FPS)
    assert report.swapped_frames >= 1 and report.spike_points >= 3
    err = np.linalg.norm(out - truth, axis=-1)
    assert err.max() < 12, np.unravel_index(err.argmax(), err.shape)  # every glitch was 60-200 px off
    # the filter's price: it rounds the motion a little (mean 2.4 px off here, against 1.9 px of noise
    # in raw), and the shake goes (jerk under half of raw's)
    assert err.mean() < 3.0
    jerk = lambda x: np.abs(np.diff(x, 3, axis=0)).mean()  # noqa: E731
    assert jerk(out) < 0.5 * jerk(raw)


def test_missing_points_stay_missing_and_a_gap_restarts_the_filter():
    truth = dancing(120)
    conf = np.ones(truth.shape[:2])
    truth[50:, I["LWrist"]] += (60, 0)  # the wrist is elsewhere when it is seen again
    raw = truth.copy()
    raw[40:50, I["LWrist"]] = np.nan
    conf[70:75, I["RElbow"]] = 0.0  # hidden: a gap too, its pixels left as they are
    out, c, _ = smooth_video_poses(raw, conf, NAMES, FPS)
    assert np.isnan(out[40:50, I["LWrist"]]).all() and np.isfinite(out[50:, I["LWrist"]]).all()
    np.testing.assert_array_equal(out[70:75, I["RElbow"]], raw[70:75, I["RElbow"]])
    assert np.abs(out[50, I["LWrist"]] - truth[50, I["LWrist"]]).max() < 6  # no pull from 60 px away, before the gap
    np.testing.assert_array_equal(c, conf)


def test_the_filter_follows_a_hit_without_lag():
    # a joint that stands, moves one torso in 0.1 s, and stands: forwards-backwards, the move stays centred
    T = 90
    x = np.zeros((T, 1, 2))
    x[45:, 0, 0] = 1.0
    x[42:45, 0, 0] = [0.25, 0.5, 0.75]
    out = 0.5 * (one_euro(x, FPS) + one_euro(x[::-1], FPS)[::-1])
    half = np.flatnonzero(out[:, 0, 0] >= 0.5)[0]
    assert abs(half - 43) <= 1 and abs(out[-1, 0, 0] - 1) < 1e-3 and abs(out[0, 0, 0]) < 1e-3


def test_a_clip_without_shoulders_and_hips_comes_back_unchanged():
    raw = dancing(30)
    raw[:, I["LShoulder"]] = np.nan
    conf = np.ones(raw.shape[:2])
    out, c, report = smooth_video_poses(raw, conf, NAMES, FPS)
    np.testing.assert_array_equal(out, raw)
    assert report.spike_points == 0
