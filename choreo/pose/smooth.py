"""Clean video poses before they become a coach clip: left/right swaps, one- and two-frame spikes, jitter.

BlazePose's raw landmarks go frame by frame: the detector now and then labels a dancer's left side as the
right for a frame or a few (a *swap*), throws one joint far off for a frame or two (a *spike*), draws a
skeleton no body makes (a limb twice its length, a small skeleton over the head), and shakes by a few
pixels all the time (*jitter*). A style fitted from such a clip learns the shake. Four
passes, in torso lengths (the median shoulders-to-hips distance of the clip, so the thresholds hold at any
resolution), over the points that are present (finite, confidence > 0; the others are left as they are,
gaps for the readers' rules):

1. **Swaps**: a frame whose body (or arms, legs, eyes and ears) with left and right exchanged lies much nearer
   the pose predicted from the frames before it (constant velocity) is exchanged back. The comparison is
   with the repaired frames, so a swap that lasts several frames is undone until the detector swaps back.
2. **Spikes**: a joint further than :data:`SPIKE_TORSO` from the line between the frames around it, and at
   least 4 x further than those frames lie from each other, is put on that line (as the motion graph's
   ``repair_glitches`` does for its clips). A repair that moves a bone touching the joint more than
   :data:`SPIKE_TORSO` further from its usual length is undone: the whole limb moved in that frame, and
   moving one joint of it stretched the bone (this pass alone had doubled the frames with a limb at
   twice its median length in ballet-portrait.mp4, 1.05 -> 2.2 %).
3. **Implausible skeletons** (:mod:`.repair`): a bone more than 0.5 torso over its median length (at the
   body's local scale, so a camera zoom is no fault) loses its far joint, and a collapsed frame (a small
   skeleton over part of the body, or a torso joint the model is unsure of) loses every point: they
   become gaps (confidence 0), interpolated by the readers when short. Left in, the filter below would
   smear each over its neighbours.
4. **Jitter**: the One Euro filter (Casiez, Roussel & Vogel, CHI 2012; the filter MediaPipe itself uses)
   with cutoff ``min_cutoff + beta x speed``: strong smoothing when a joint is slow, little on a fast hit.
   It runs forwards and backwards and the two are averaged, so the lag of each direction cancels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..skeleton import repair_spikes
from .repair import implausible_points, undo_stretching_repairs

SPIKE_TORSO = 0.2  # a spike lies at least this far (torso lengths) from its neighbours' line ...
SPIKE_RATIO = 4.0  # ... and this many times further than the neighbours move per frame
SWAP_MIN_TORSO = 0.15  # a swap is only looked for when the frame is this far from the prediction ...
SWAP_GAIN = 0.4  # ... and exchanging left and right brings it under this share of that distance
MIN_CUTOFF_HZ = 1.0  # One Euro: the cutoff of a still joint (Hz); tuned on hiphop-couple.mp4, see the README
BETA = 1.0  # One Euro: the cutoff rises this many Hz per torso length per second of speed
DERIVATIVE_CUTOFF_HZ = 1.0  # One Euro: the cutoff of the speed estimate (Hz)

_ARMS = ("Shoulder", "Elbow", "Wrist", "Hand")
_LEGS = ("Hip", "Knee", "Ankle", "Heel", "Toe")
_FACE = ("Eye", "Ear")


@dataclass
class SmoothReport:
    """What :func:`smooth_video_poses` repaired."""

    swapped_frames: int
    spike_points: int
    torso_px: float
    collapsed_frames: int = 0  # frames whose every point was rejected (:mod:`.repair`)
    long_bone_points: int = 0  # points rejected as the far end of a bone too long for the body
    spikes_undone: int = 0  # spike repairs undone because they stretched a bone


def _pairs(names: Sequence[str], parts: Sequence[str]) -> list[tuple[int, int]]:
    index = {n: i for i, n in enumerate(names)}
    return [(index["L" + p], index["R" + p]) for p in parts if "L" + p in index and "R" + p in index]


def _torso(x: np.ndarray, names: Sequence[str]) -> float:
    """Median shoulders-mid to hips-mid distance of ``x (T, J, 2)`` (NaN where missing)."""
    index = {n: i for i, n in enumerate(names)}
    try:
        sh = (x[:, index["LShoulder"]] + x[:, index["RShoulder"]]) / 2
        hp = (x[:, index["LHip"]] + x[:, index["RHip"]]) / 2
    except KeyError:
        return math.nan
    d = np.linalg.norm(sh - hp, axis=-1)
    d = d[np.isfinite(d) & (d > 0)]
    return float(np.median(d)) if len(d) else math.nan


def _repair_swaps(x: np.ndarray, conf: np.ndarray, groups: list[list[tuple[int, int]]]) -> int:
    """Exchange left and right in place where that fits the motion before much better: -> frames swapped."""
    swapped = set()
    for pairs in groups:
        if not pairs:
            continue
        left = [a for a, _ in pairs]
        right = [b for _, b in pairs]
        both = left + right
        flip = right + left
        for t in range(1, len(x)):
            prev = x[t - 1, both]
            if not np.isfinite(prev).all() or not np.isfinite(x[t, both]).all():
                continue
            guess = prev
            if t >= 2 and np.isfinite(x[t - 2, both]).all():
                guess = 2 * prev - x[t - 2, both]  # constant velocity
            keep = np.linalg.norm(x[t, both] - guess, axis=-1).mean()
            swap = np.linalg.norm(x[t, flip] - guess, axis=-1).mean()
            if keep > SWAP_MIN_TORSO and swap < SWAP_GAIN * keep:
                x[t, both] = x[t, flip]
                conf[t, both] = conf[t, flip]
                swapped.add(t)
    return len(swapped)


def _alpha(cutoff_hz, dt: float):
    tau = 1.0 / (2 * np.pi * cutoff_hz)
    return 1.0 / (1.0 + tau / dt)


def one_euro(x: np.ndarray, fps: float, min_cutoff: float = MIN_CUTOFF_HZ, beta: float = BETA,
             d_cutoff: float = DERIVATIVE_CUTOFF_HZ) -> np.ndarray:
    """The One Euro filter along time of ``x (T, J, 2)`` (NaN = missing: the filter starts afresh after a
    gap), one direction: -> filtered copy. Speeds in units of ``x`` per second."""
    dt = 1.0 / fps
    out = np.full_like(x, np.nan)
    prev = np.full(x.shape[1:], np.nan)
    speed = np.zeros(x.shape[1:])
    a_d = _alpha(d_cutoff, dt)
    for t in range(len(x)):
        cur = x[t]
        fresh = ~np.isfinite(prev) & np.isfinite(cur)
        raw_speed = np.where(np.isfinite(prev), (cur - prev) / dt, 0.0)
        speed = np.where(fresh, 0.0, speed + a_d * (raw_speed - speed))
        norm = np.linalg.norm(speed, axis=-1, keepdims=True)  # the joint's speed sets both coordinates' cutoff
        a = _alpha(min_cutoff + beta * norm, dt)
        filt = np.where(np.isfinite(prev), prev + a * (cur - prev), cur)
        out[t] = filt
        prev = filt  # NaN where cur is NaN: the next present frame starts afresh
        speed = np.where(np.isfinite(cur), speed, 0.0)
    return out


def smooth_video_poses(
    keypoints: np.ndarray, confidence: np.ndarray, names: Sequence[str], fps: float
) -> tuple[np.ndarray, np.ndarray, SmoothReport]:
    """Raw video keypoints ``(T, J, 2)`` pixels (NaN or confidence 0 = missing) named ``names`` (choreo's
    vocabulary: LShoulder, RShoulder, ...), ``confidence (T, J)``, at ``fps`` -> (keypoints, confidence)
    with swaps and spikes repaired, implausible points rejected (confidence 0, their pixels left as they
    were) and jitter filtered, and a :class:`SmoothReport`. Missing points stay as they are; a clip
    without shoulders and hips comes back unchanged."""
    kp = np.asarray(keypoints, dtype=np.float64)
    conf = np.array(confidence, dtype=np.float64, copy=True)
    ok = np.isfinite(kp).all(-1) & (conf > 0)
    x = np.where(ok[..., None], kp, np.nan)
    torso = _torso(x, names)
    if not (math.isfinite(torso) and torso > 0) or len(kp) < 3:
        return kp.copy(), conf, SmoothReport(0, 0, torso)
    x = x / torso
    # the whole body first (the detector's usual mistake: the dancer seen from the back), then each part
    groups = [_pairs(names, _ARMS + _LEGS + _FACE), _pairs(names, _ARMS), _pairs(names, _LEGS), _pairs(names, _FACE)]
    swaps = _repair_swaps(x, conf, groups)
    before = x.copy()
    repaired = repair_spikes(x, SPIKE_TORSO, SPIKE_RATIO)
    undone = undo_stretching_repairs(before, x, repaired, names, SPIKE_TORSO)
    rejected, found = implausible_points(x, conf, names, fps)  # before the filter smears them over their neighbours
    x[rejected] = np.nan
    conf[rejected] = 0.0
    both = 0.5 * (one_euro(x, fps) + one_euro(x[::-1], fps)[::-1])
    out = np.where((ok & ~rejected)[..., None], both * torso, kp)
    return out, conf, SmoothReport(swaps, len(repaired) - undone, torso, found.collapsed_frames,
                                   found.long_bone_points, undone)
