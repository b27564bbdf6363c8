"""Naturalness of a dance as one dancer: joins, bodies, feet, glitches, travel, dynamics, a two-sample test.

The measurement side of issue 19 ("One dancer, not a collage"). Every function is plain numpy (scipy's L-BFGS
for the classifier, imported when it runs) and works on any dance, real or generated:

- poses: float ``(T, 21, 2)`` in the choreo layout (:data:`choreo.skeleton.JOINTS`), y up, at ``fps``
  frames per second, in model space: 1 unit = one torso length |Neck - MidHip| (~0.5 m on a person).
- joins: frame indices where a new move starts (frame ``j`` is the first frame of the new move; the
  cut lies between frames ``j - 1`` and ``j``).

Generated dances may carry hip TRAVEL (the MidHip drifting across x over seconds), which model-space real
clips do not: :func:`choreo.skeleton.normalize` removes the 1-s centred moving average of the MidHip. So
every function says which view it measures:

- RE-CENTRED (:func:`recentred`, the 1-s moving-average root removed, torso rescaled to 1): joins
  (:func:`join_acceleration_ratio`, :func:`join_bone_change`), :func:`loud_quiet_speed_ratio` and
  :func:`two_sample_accuracy` (in :mod:`choreo.metrics.two_sample`, re-exported here), so that travel neither helps nor hurts and real model-space clips are a
  fair anchor.
- RE-CENTRED too: :func:`recurring_steps` (how often a step comes back within the next 8: loops).
- WITH TRAVEL (the poses as given): :func:`foot_contacts`, :func:`planted_foot_speed` (a travelling
  dancer's planted foot must stay put on the floor, not in the hip's frame), :func:`hip_travel` and
  :func:`spikes_per_minute` (one-frame glitches; a 1-s average does not change them).

Units: lengths in torso lengths, speeds in torso lengths per second (x 50 for cm/s at the standard 0.5 m
torso, :data:`CM_PER_TORSO`), accelerations in torso lengths per second squared.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from ..conditioning import regular_beats
from ..constants import FPS
from ..skeleton import JOINT_INDEX, MIRROR, STANDARD_TORSO, normalize, torso_length
from .motion import _as_poses, _fill_nan_1d, _quiet_nanmean, mean_joint_speed

_J = JOINT_INDEX
CM_PER_TORSO = 100.0 * STANDARD_TORSO  #: 50 cm: torso lengths -> cm at the standard torso of 0.5 m

#: Bones whose length :func:`join_bone_change` compares: the torso, thighs and shins. They stand upright
#: in most dancing, so turning about the vertical axis does not foreshorten them in the front view; arms,
#: hip and shoulder halves, head, hands and toes do foreshorten (or are estimated from other joints), and
#: on real pack clips their projected length changes by 10-50 % within a second with no change of body.
UPRIGHT_BONES: tuple[tuple[int, int], ...] = tuple(
    (_J[a], _J[b])
    for a, b in (("Neck", "MidHip"), ("RHip", "RKnee"), ("RKnee", "RAnkle"), ("LHip", "LKnee"), ("LKnee", "LAnkle"))
)

#: The foot points of :func:`foot_contacts`: (right ankle, right toe), (left ankle, left toe). The
#: layout has no heel: the ankle stands in for it.
FOOT_POINTS: tuple[tuple[int, int], ...] = ((_J["RAnkle"], _J["RToe"]), (_J["LAnkle"], _J["LToe"]))

#: The right arm and the right leg: :func:`one_frame_glitches` looks for a one-frame exchange of each with
#: its left twin (``MIRROR``).
SWAP_GROUPS: tuple[tuple[int, ...], ...] = (
    tuple(_J[n] for n in ("RShoulder", "RElbow", "RWrist", "RHand")),
    tuple(_J[n] for n in ("RHip", "RKnee", "RAnkle", "RToe")),
)

#: Half the width of a 4:3 frame fitted to a standing dancer, in torso lengths: a standing person is
#: ~3.4 torsos tall (1.7 m / 0.5 m); with 10 % margin above and below the frame is 4.1 tall, 5.4 wide.
FRAME_HALF_WIDTH = 0.5 * (4.0 / 3.0) * 3.4 * 1.2
#: Half the body's width beside the hip in a relaxed stance (shoulders and elbows), in torso lengths.
BODY_HALF_WIDTH = 0.5
#: The MidHip may stray this far (torso lengths) from the frame's centre with the body still inside it.
FRAME_HIP_LIMIT = FRAME_HALF_WIDTH - BODY_HALF_WIDTH


# --------------------------------------------------------------------------------------------------------
# Views and small helpers
# --------------------------------------------------------------------------------------------------------


def recentred(poses: np.ndarray, fps: float = FPS) -> np.ndarray:
    """The dance without its travel: :func:`choreo.skeleton.normalize` (every joint minus the 1-s centred
    moving average of the MidHip, divided by the median torso length). (T, 21, 2) -> (T, 21, 2) float64.

    A model-space clip (already re-centred) comes back nearly unchanged (its torso rescaled to exactly 1)."""
    poses = _as_poses(poses)
    return normalize(poses, fps)[0].astype(np.float64)


def _smoothed_root(poses: np.ndarray, fps: float) -> np.ndarray:
    """The 1-s centred moving average of the MidHip (the root :func:`normalize` removes), in torso lengths
    of the dance: (T, 21, 2) -> (T, 2)."""
    _, params = normalize(_as_poses(poses), fps)
    return np.asarray(params.root_trajectory, np.float64) / float(params.scale)


def _filled(poses: np.ndarray) -> np.ndarray:
    """NaN samples of every joint coordinate linearly interpolated over time (an all-NaN joint stays NaN)."""
    out = np.array(poses, dtype=np.float64)
    for j in range(out.shape[1]):
        for c in range(out.shape[2]):
            column = out[:, j, c]
            if not np.isfinite(column).all() and np.isfinite(column).any():
                out[:, j, c] = _fill_nan_1d(column)
    return out


def _joins_inside(joins: Sequence[int], n_frames: int) -> np.ndarray:
    """Sorted unique join frames strictly inside the dance (a join at frame 0 is no join)."""
    joins = np.unique(np.asarray(list(joins), dtype=np.int64).reshape(-1))
    return joins[(joins > 0) & (joins < n_frames)]


def pseudo_joins(n_frames: int, beat_times: Optional[np.ndarray] = None, every_beats: int = 2,
                 every_frames: int = 30, fps: float = FPS) -> np.ndarray:  # fmt: skip
    """Cut points for a REAL dance, the anchor of the join metrics: every ``every_beats``-th beat of its
    beat grid (``beat_times`` in s from frame 0, skipped beats filled by
    :func:`choreo.conditioning.regular_beats`), as frames ``round(t * fps)`` inside ``(0, n_frames)``; a dance
    with fewer than 2 beats gets one every ``every_frames`` frames (30: 1 s, 2 beats at 120 BPM).
    This is where graph-v1 joins its moves: every 2 beats of the song's grid. -> (K,) int64 frames."""
    beats = np.asarray(beat_times if beat_times is not None else [], np.float64)
    beats = beats[np.isfinite(beats)]
    if len(beats) >= 2:
        grid, _ = regular_beats(beats)
        frames = np.round(grid[:: max(1, int(every_beats))] * fps).astype(np.int64)
    else:
        frames = np.arange(0, n_frames, max(1, int(every_frames)), dtype=np.int64)
    return _joins_inside(frames, n_frames)


def _mean_acceleration(poses: np.ndarray, fps: float) -> np.ndarray:
    """Mean over joints of the acceleration magnitude |p[t+1] - 2 p[t] + p[t-1]| * fps^2 at every frame,
    torso/s^2: (T, 21, 2) -> (T,) (NaN at the first and last frame, and where every joint is missing)."""
    accel = np.full(len(poses), np.nan)
    if len(poses) >= 3:
        second = np.linalg.norm(poses[2:] - 2 * poses[1:-1] + poses[:-2], axis=-1) * fps**2  # (T-2, J)
        with np.errstate(invalid="ignore"):
            finite = np.isfinite(second)
            counts = finite.sum(axis=1)
            accel[1:-1] = np.where(counts > 0, np.where(finite, second, 0).sum(axis=1) / np.maximum(counts, 1), np.nan)
    return accel


# --------------------------------------------------------------------------------------------------------
# Joins
# --------------------------------------------------------------------------------------------------------


def join_acceleration_ratio(poses: np.ndarray, joins: Sequence[int], fps: float = FPS, half_window: int = 3,
                            margin: Optional[int] = None) -> float:  # fmt: skip
    """How much harder the body accelerates at the joins than inside the moves. RE-CENTRED view.

    The mean over joints of the acceleration magnitude (torso/s^2, second difference) is averaged over
    the frames within ``half_window`` frames of a join (frames ``j - half_window .. j + half_window``,
    0.2 s at 30 fps by default) and over the frames farther than ``margin`` (default ``2 * half_window``)
    from every join ("inside a move"); the ratio near / inside is returned. 1 = a join is as smooth as
    the motion around it; graph-v1's straight-line morphs give more. NaN without joins inside the dance
    or without frames away from them. Measure real dances at :func:`pseudo_joins` for the anchor.
    """
    poses = recentred(poses, fps)
    joins = _joins_inside(joins, len(poses))
    accel = _mean_acceleration(poses, fps)
    if len(joins) == 0 or not np.isfinite(accel).any():
        return float("nan")
    margin = 2 * half_window if margin is None else int(margin)
    frames = np.arange(len(poses))
    distance = np.min(np.abs(frames[:, None] - joins[None, :]), axis=1)
    near = np.isfinite(accel) & (distance <= half_window)
    inside = np.isfinite(accel) & (distance > margin)
    if not near.any() or not inside.any():
        return float("nan")
    base = float(accel[inside].mean())
    return float(accel[near].mean()) / base if base > 0 else float("nan")


def join_bone_changes(poses: np.ndarray, joins: Sequence[int], fps: float = FPS, window: int = 30,
                      skip: int = 8, percentile: float = 95.0,
                      bones: Sequence[tuple[int, int]] = UPRIGHT_BONES) -> np.ndarray:  # fmt: skip
    """Per join, the largest relative change of a bone's length across it. RE-CENTRED view (lengths in
    torso lengths; a bone's length does not depend on the root).

    A front view shortens a bone that points towards the camera, so an instantaneous 2D length is not the
    body's: the ``percentile`` (95th) of each bone's length over a stretch of frames is taken as its full
    length. Before: the ``window`` frames (1 s) just before the join, not reaching back past the previous
    join; after: the ``window`` frames from the join, not past the next one, less their first ``skip``
    frames (a quarter second, where a blend still shows the old body) when at least ``skip`` frames remain.
    The change of a bone is ``|after / before - 1|``. -> (K,) the largest change over ``bones`` (default
    :data:`UPRIGHT_BONES`: torso, thighs, shins) at each join inside the dance; NaN where a side has fewer
    than 2 frames. A dance with one body gives small values; its anchor is a real clip at :func:`pseudo_joins`.
    """
    poses = recentred(poses, fps)
    joins = _joins_inside(joins, len(poses))
    parents = [a for a, _ in bones]
    children = [b for _, b in bones]
    lengths = np.linalg.norm(poses[:, children] - poses[:, parents], axis=-1)  # (T, B)
    bounds = np.concatenate([[0], joins, [len(poses)]])
    out = np.full(len(joins), np.nan)
    for k, join in enumerate(joins):
        lo, hi = int(bounds[k]), int(bounds[k + 2])  # the previous and the next join (or the dance's ends)
        before = lengths[max(lo, join - window) : join]
        end = min(hi, join + window)
        start = join + skip if end - (join + skip) >= skip else join
        after = lengths[start:end]
        if len(before) < 2 or len(after) < 2:
            continue
        with np.errstate(invalid="ignore", divide="ignore"), _quiet_nanmean():
            full_before = np.nanpercentile(before, percentile, axis=0)
            change = np.abs(np.nanpercentile(after, percentile, axis=0) / full_before - 1.0)
        if np.isfinite(change).any():
            out[k] = float(np.nanmax(change))
    return out


def join_bone_change(poses: np.ndarray, joins: Sequence[int], fps: float = FPS, threshold: float = 0.10,
                     **options) -> dict:  # fmt: skip
    """Summary of :func:`join_bone_changes` (RE-CENTRED view): ``{"share_above": share of joins whose
    largest bone change exceeds ``threshold`` (10 %), "max": the largest change, "median": the median one,
    "joins": joins measured}``. Shares are NaN without joins. ``options`` go to :func:`join_bone_changes`."""
    changes = join_bone_changes(poses, joins, fps, **options)
    changes = changes[np.isfinite(changes)]
    if len(changes) == 0:
        return {"share_above": float("nan"), "max": float("nan"), "median": float("nan"), "joins": 0}
    return {"share_above": float(np.mean(changes > threshold)), "max": float(changes.max()),
            "median": float(np.median(changes)), "joins": int(len(changes))}  # fmt: skip


# --------------------------------------------------------------------------------------------------------
# Feet
# --------------------------------------------------------------------------------------------------------


def _point_contacts(poses: np.ndarray, fps: float, window_s: float, height: float, max_vertical_speed: float,
                    max_speed: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Contacts of the four foot points (RAnkle, RToe, LAnkle, LToe): ((T, 4) bool, (T, 4) horizontal
    speed in torso/s). See :func:`foot_contacts`."""
    p = _filled(poses)
    idx = [i for pair in FOOT_POINTS for i in pair]
    feet = p[:, idx]  # (T, 4, 2)
    t = len(p)
    if t < 3:
        return np.zeros((t, 4), bool), np.full((t, 4), np.nan)
    with np.errstate(invalid="ignore"):
        lowest = np.nanmin(p[..., 1], axis=1)  # the lowest point of the body in each frame
    half = max(1, int(round(window_s * fps / 2)))
    padded = np.pad(_fill_nan_1d(lowest), half, mode="edge")
    floor = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).min(axis=1)  # (T,)
    velocity = np.gradient(feet, axis=0) * fps  # (T, 4, 2), central differences
    horizontal, vertical = np.abs(velocity[..., 0]), np.abs(velocity[..., 1])
    with np.errstate(invalid="ignore"):
        planted = (feet[..., 1] <= floor[:, None] + height) & (vertical <= max_vertical_speed) & (horizontal <= max_speed)
    return planted & np.isfinite(horizontal), horizontal


def foot_contacts(poses: np.ndarray, fps: float = FPS, window_s: float = 1.0, height: float = 0.1,
                  max_vertical_speed: float = 0.3, max_speed: float = 2.0) -> np.ndarray:  # fmt: skip
    """Frames where each foot is planted. WITH TRAVEL (the poses as given).

    A foot point (ankle or toe; the layout has no heel) is planted in a frame when it is within
    ``height`` torso lengths (0.1 = 5 cm) of the floor, nearly still vertically (|vy| <=
    ``max_vertical_speed`` torso/s, 15 cm/s) and not swept along the floor (|vx| <= ``max_speed`` torso/s,
    1 m/s: a foot brushing the floor in a step is not a contact). The floor in frame t is the lowest point
    of the body over a ``window_s`` window centred on t (model space has no fixed floor: the hips' bounce
    stays, so a standing foot moves up and down with it; a jump's airborne frames see the take-off's
    floor). A foot is planted when its ankle or its toe is. Velocities are central differences.
    (T, 21, 2) -> (T, 2) bool, columns (right foot, left foot).
    """
    planted, _ = _point_contacts(_as_poses(poses), fps, window_s, height, max_vertical_speed, max_speed)
    return planted.reshape(len(planted), 2, 2).any(axis=2)


def planted_foot_speed(poses: np.ndarray, fps: float = FPS, window_s: float = 1.0, height: float = 0.1,
                       max_vertical_speed: float = 0.3, max_speed: float = 2.0) -> float:  # fmt: skip
    """Median horizontal speed of planted feet, torso lengths per second (x :data:`CM_PER_TORSO` = cm/s at
    a 0.5 m torso). WITH TRAVEL: a real dancer's planted foot stays put on the floor, wherever the hips go.

    The median over every planted (foot point, frame) of |dx/dt| of that point (see :func:`foot_contacts`
    for "planted" and the thresholds). Note the contact test caps |vx| at ``max_speed``
    (2 torso/s, 1 m/s), so a faster slide is not counted. NaN when no foot is ever planted."""
    planted, horizontal = _point_contacts(_as_poses(poses), fps, window_s, height, max_vertical_speed, max_speed)
    return float(np.median(horizontal[planted])) if planted.any() else float("nan")


# --------------------------------------------------------------------------------------------------------
# One-frame glitches
# --------------------------------------------------------------------------------------------------------


def one_frame_glitches(poses: np.ndarray, spike_factor: float = 6.0, min_jump: float = 0.15,
                       scale_window: int = 15) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Frames with a one-frame spike and frames with a one-frame left/right swap. WITH TRAVEL (the poses as
    given: a 1-s average does not change a one-frame glitch).

    Spike of joint j at frame t (0 < t < T-1): it jumps away and comes back, i.e. both |p[t] - p[t-1]| and
    |p[t] - p[t+1]| exceed ``min_jump`` torso lengths (0.15 = 7.5 cm in a 33-ms frame, 2.25 m/s) and
    ``spike_factor`` x the joint's local scale (the median |second difference| of that joint over
    ``scale_window`` frames each side), while the neighbours agree: |p[t+1] - p[t-1]| < half the smaller jump.
    Swap at frame t: for an arm or a leg (shoulder/hip to hand/toe), the frame fits its neighbours' mean
    better with the left and right limbs exchanged (error < 1/4 of the unswapped one, which must itself be
    over ``min_jump`` per joint on average), and the neighbours do not fit each other swapped.
    -> (spike frames (T,) bool, swap frames (T,) bool).
    """
    p = _filled(_as_poses(poses))
    t = len(p)
    spikes, swaps = np.zeros(t, bool), np.zeros(t, bool)
    if t < 3:
        return spikes, swaps
    prev, mid, nxt = p[:-2], p[1:-1], p[2:]
    jump_in = np.linalg.norm(mid - prev, axis=-1)  # (T-2, J)
    jump_out = np.linalg.norm(mid - nxt, axis=-1)
    across = np.linalg.norm(nxt - prev, axis=-1)
    second = np.linalg.norm(nxt - 2 * mid + prev, axis=-1)
    padded = np.pad(np.nan_to_num(second), ((scale_window, scale_window), (0, 0)), mode="edge")
    local = np.median(np.lib.stride_tricks.sliding_window_view(padded, 2 * scale_window + 1, axis=0), axis=-1)
    smaller = np.minimum(jump_in, jump_out)
    with np.errstate(invalid="ignore"):
        joint_spike = (smaller > min_jump) & (smaller > spike_factor * local) & (across < 0.5 * smaller)
    spikes[1:-1] = np.nan_to_num(joint_spike).astype(bool).any(axis=1)

    between = 0.5 * (prev + nxt)
    mirrored = mid[:, list(MIRROR)]
    for right in SWAP_GROUPS:
        left = [MIRROR[j] for j in right]
        joints = list(right) + left
        plain = np.linalg.norm(mid[:, joints] - between[:, joints], axis=-1).mean(axis=1)
        swapped = np.linalg.norm(mirrored[:, joints] - between[:, joints], axis=-1).mean(axis=1)
        neighbours = np.linalg.norm(nxt[:, joints] - prev[:, joints], axis=-1).mean(axis=1)
        with np.errstate(invalid="ignore"):
            hit = (plain > min_jump) & (swapped < 0.25 * plain) & (neighbours < 0.5 * plain)
        swaps[1:-1] |= np.nan_to_num(hit).astype(bool)
    return spikes, swaps


def spikes_per_minute(poses: np.ndarray, fps: float = FPS, **options) -> dict:
    """One-frame spikes and left/right swaps per minute of dance (see :func:`one_frame_glitches`; WITH
    TRAVEL). -> ``{"spikes": spike frames/min, "swaps": swap frames/min, "events": frames/min with
    either (a swap usually also shows as spikes), "minutes": length of the dance}``."""
    spikes, swaps = one_frame_glitches(poses, **options)
    minutes = len(spikes) / fps / 60.0
    if minutes <= 0:
        return {"spikes": float("nan"), "swaps": float("nan"), "events": float("nan"), "minutes": 0.0}
    return {"spikes": float(spikes.sum() / minutes), "swaps": float(swaps.sum() / minutes),
            "events": float((spikes | swaps).sum() / minutes), "minutes": float(minutes)}  # fmt: skip


# --------------------------------------------------------------------------------------------------------
# Travel
# --------------------------------------------------------------------------------------------------------


def hip_travel(poses: np.ndarray, fps: float = FPS, centre: Optional[float] = 0.0,
               hip_limit: float = FRAME_HIP_LIMIT) -> dict:  # fmt: skip
    """How far the dancer travels across the floor. WITH TRAVEL.

    The hip path is the 1-s centred moving average of the MidHip x (what :func:`normalize` removes), in
    torso lengths of the dance (its median torso). -> ``{"per_minute": path length of that x per minute
    (torso/min; x 0.5 = m/min), "range": max - min of it (torso), "max_abs_x": the largest |x - centre|
    (torso), "in_frame": max_abs_x <= hip_limit}``. ``centre`` is the x of the frame's centre in the
    dance's units (0: model space's stage centre; None: the middle of the hip's range, the best-placed
    frame, for a real clip whose origin means nothing). ``hip_limit`` (:data:`FRAME_HIP_LIMIT`, 2.2
    torso) is how far the hip may go with the body still inside a 4:3 frame fitted to a standing dancer.
    A model-space real clip gives ~0 (its travel was removed).
    """
    root_x = _smoothed_root(poses, fps)[:, 0]
    if len(root_x) < 2:
        return {"per_minute": float("nan"), "range": float("nan"), "max_abs_x": float("nan"), "in_frame": True}
    minutes = len(root_x) / fps / 60.0
    mid = 0.5 * (root_x.max() + root_x.min()) if centre is None else float(centre) / torso_length(poses)
    max_abs = float(np.abs(root_x - mid).max())
    return {"per_minute": float(np.abs(np.diff(root_x)).sum() / minutes), "range": float(root_x.max() - root_x.min()),
            "max_abs_x": max_abs, "in_frame": bool(max_abs <= hip_limit)}  # fmt: skip


# --------------------------------------------------------------------------------------------------------
# Dynamics
# --------------------------------------------------------------------------------------------------------


def loud_quiet_speed_ratio(poses: np.ndarray, rms: np.ndarray, fps: float = FPS, smooth_s: float = 1.0,
                           min_contrast_db: float = 6.0) -> dict:  # fmt: skip
    """Does the dance get calmer when the music does? RE-CENTRED view.

    ``rms`` (T,) is the music's per-frame RMS (``MusicFeatures.features[:, choreo.audio.RMS]``, linear
    amplitude), smoothed over ``smooth_s`` (1 s: passages, not the gaps between beats). The mean joint
    speed (torso/s, :func:`choreo.metrics.mean_joint_speed` of the re-centred dance) is averaged over the
    quietest quarter of the frames and over the loudest quarter. -> ``{"ratio": quiet / loud speed (1:
    deaf to loudness; a real MMD dance to its song: ~0.5), "contrast_db": 20 log10 of the loud quarter's
    mean RMS over the quiet quarter's, "quiet_speed", "loud_speed"}``. Guard: a song whose loud quarter is
    less than ``min_contrast_db`` (6 dB, twice the amplitude) above its quiet one has no real quiet passage:
    ratio NaN (the contrast is still reported).
    """
    poses = recentred(poses, fps)
    rms = np.asarray(rms, np.float64).reshape(-1)
    n = min(len(poses) - 1, len(rms))
    nan = {"ratio": float("nan"), "contrast_db": float("nan"), "quiet_speed": float("nan"), "loud_speed": float("nan")}
    if n < 8:
        return nan
    speed = mean_joint_speed(poses, fps)[:n]  # sample i: between frames i and i+1
    half = max(0, int(round(smooth_s * fps)) // 2)
    level = _fill_nan_1d(rms[: n + 1])
    if half:
        kernel = np.ones(2 * half + 1) / (2 * half + 1)
        level = np.convolve(np.pad(level, half, mode="edge"), kernel, mode="valid")
    level = 0.5 * (level[:n] + level[1 : n + 1]) if len(level) > n else level[:n]
    order = np.argsort(level, kind="stable")
    quarter = max(1, n // 4)
    quiet, loud = order[:quarter], order[-quarter:]
    quiet_rms, loud_rms = float(level[quiet].mean()), float(level[loud].mean())
    contrast = 20 * np.log10(max(loud_rms, 1e-12) / max(quiet_rms, 1e-12))
    out = {"ratio": float("nan"), "contrast_db": float(contrast), "quiet_speed": float(speed[quiet].mean()),
           "loud_speed": float(speed[loud].mean())}  # fmt: skip
    if contrast >= min_contrast_db and out["loud_speed"] > 0:
        out["ratio"] = out["quiet_speed"] / out["loud_speed"]
    return out


# The two-sample test lives in its own module and reads recentred() above: imported last, so that
# `naturalness.two_sample_accuracy` (and `M.naturalness.two_sample_accuracy`) keep working.
# --------------------------------------------------------------------------------------------------------
# Loops
# --------------------------------------------------------------------------------------------------------


def recurring_steps(poses: np.ndarray, beat_times: np.ndarray, fps: float = FPS, step_beats: int = 2, window: int = 8,
                    threshold: float = 0.15) -> float:  # fmt: skip
    """How often a dance comes back to a step it has just danced. RE-CENTRED (hips at x 0).

    The dance is cut into steps of ``step_beats`` beats on the music's beat grid (skipped beats filled), each
    step described by 8 poses evenly along it; for every step, the number of the next ``window`` steps whose
    description differs from it by less than ``threshold`` torso lengths (RMS over joints and poses). The mean
    over steps: 0 = nothing comes back, 1 = one of the next 8 steps repeats it on average. NaN for fewer than
    ``window`` + 2 steps. A real dance's repeated basic step counts; a move looped for a verse counts 8 times.
    """
    p = recentred(_as_poses(poses), fps)
    p = p - p[:, _J["MidHip"] : _J["MidHip"] + 1] * np.array([1.0, 0.0])
    beats, _ = regular_beats(np.asarray(beat_times if beat_times is not None else [], np.float64))
    frames = np.round(beats[::step_beats] * fps).astype(np.int64)
    frames = frames[(frames >= 0) & (frames < len(p))]
    if len(frames) < window + 3:
        return float("nan")
    steps = np.stack([p[np.linspace(a, b, 8).round().astype(np.int64)].ravel() for a, b in zip(frames[:-1], frames[1:])])
    steps = np.nan_to_num(steps)
    counts = [int((np.sqrt(((steps[i + 1 : i + 1 + window] - steps[i]) ** 2).mean(1)) < threshold).sum())
              for i in range(len(steps) - window)]  # fmt: skip
    return float(np.mean(counts))


from .two_sample import two_sample_accuracy  # noqa: E402, F401
