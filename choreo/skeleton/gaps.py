"""Gaps and frame rates of measured clips: short gaps interpolated, the rest filled from the parent
joint, linear resampling in time."""

from __future__ import annotations

from typing import Optional

import numpy as np

from ..errors import MotionError
from .layout import _J, BONES, JOINTS

# Kinematic tree rooted at MidHip (used to fill long gaps relative to the parent joint).
_PARENT: dict[int, int] = {}
for _p, _c in BONES:
    if (_p, _c) == (_J["Neck"], _J["MidHip"]):
        _PARENT[_J["Neck"]] = _J["MidHip"]
    else:
        _PARENT[_c] = _p
_ROOT_FIRST: tuple[int, ...] = (_J["MidHip"], _J["Neck"]) + tuple(
    c for p, c in BONES if (p, c) != (_J["Neck"], _J["MidHip"])
)


def _missing(poses: np.ndarray, confidence: Optional[np.ndarray]) -> np.ndarray:
    miss = ~np.isfinite(poses).all(-1)
    if confidence is not None:
        miss |= ~(np.asarray(confidence) > 0)
    return miss


def interpolate_gaps(
    poses: np.ndarray, confidence: np.ndarray, max_gap_frames: int = 15
) -> tuple[np.ndarray, np.ndarray]:
    """Fill short gaps of missing joints (NaN or confidence 0) by linear interpolation in time.

    ``poses (T, J, D)``, ``confidence (T, J)`` -> the same shapes. Only gaps of at most
    ``max_gap_frames`` frames with a known frame on both sides are filled; longer gaps and gaps at the
    start or end stay NaN. Filled frames keep confidence 0 ("not measured"), so calling it twice
    changes nothing more.
    """
    p = np.array(poses, dtype=np.float32, copy=True)
    c = np.array(confidence, dtype=np.float32, copy=True)
    T = len(p)
    miss = _missing(p, c)
    p[miss] = np.nan
    c[miss] = 0.0
    t = np.arange(T)
    for j in range(p.shape[1]):
        m = miss[:, j]
        if not m.any() or m.all():
            continue
        prev_valid = np.maximum.accumulate(np.where(~m, t, -1))
        next_valid = np.minimum.accumulate(np.where(~m, t, T)[::-1])[::-1]
        fill = m & (prev_valid >= 0) & (next_valid < T) & (next_valid - prev_valid - 1 <= max_gap_frames)
        if fill.any():
            for d in range(p.shape[2]):
                p[fill, j, d] = np.interp(t[fill], t[~m], p[~m, j, d])
    return p, c


def fill_missing(poses: np.ndarray, confidence: Optional[np.ndarray] = None) -> np.ndarray:
    """Fill every remaining missing joint so a clip is finite: ``(T, 21, D)`` -> ``(T, 21, D)`` float32.

    For long gaps: the joint's offset from its parent joint (MidHip -> Neck -> head/arms, MidHip ->
    legs) is interpolated linearly across the gap, or held from the nearest known frame at the clip's
    ends, so a missing hand stays attached to its wrist. MidHip itself is interpolated absolutely.
    A joint missing in every frame raises MotionError. Confidences are not changed (keep them 0 there).
    """
    p = np.array(poses, dtype=np.float64, copy=True)
    miss = _missing(p, confidence)
    p[miss] = np.nan
    t = np.arange(len(p))
    for j in _ROOT_FIRST:
        m = miss[:, j]
        if not m.any():
            continue
        if m.all():
            raise MotionError(f"joint {JOINTS[j]} is missing in every frame")
        parent = _PARENT.get(j)
        base = p[:, parent] if parent is not None else np.zeros_like(p[:, j])
        offset = p[:, j] - base
        ok = np.isfinite(offset).all(-1)
        if not ok.any():
            raise MotionError(f"joint {JOINTS[j]} is never known together with {JOINTS[parent]}")
        for d in range(p.shape[2]):
            filled = np.interp(t, t[ok], offset[ok, d])
            p[m, j, d] = base[m, d] + filled[m]
    return p.astype(np.float32)


def resample(poses: np.ndarray, fps_in: float, fps_out: float = 30.0) -> np.ndarray:
    """Linear resampling in time of any ``(T, ...)`` array from ``fps_in`` to ``fps_out``.

    Output frame k is at time k / fps_out; the output covers the input's duration (T-1)/fps_in:
    ``floor((T-1) * fps_out / fps_in) + 1`` frames. A NaN neighbour makes the output NaN (unless the
    output time falls exactly on a known frame). Downsampling picks/blends neighbours without a
    low-pass filter (fine for motion, which is smooth at these rates).
    """
    x = np.asarray(poses)
    if fps_in <= 0 or fps_out <= 0 or not np.isfinite(fps_in) or not np.isfinite(fps_out):
        raise MotionError(f"frame rates must be positive, got {fps_in} -> {fps_out}")
    if abs(fps_in - fps_out) < 1e-9 or len(x) < 2:
        return x.copy()
    T = len(x)
    n_out = (T - 1) * fps_out / fps_in + 1e-6
    if not np.isfinite(n_out) or n_out > 1e12:
        n_out = 1e12
    n_out = int(np.floor(n_out)) + 1
    from ..inputs import check_frames

    check_frames(n_out, error=MotionError)  # a clip claiming fps=0.001 is refused before it is expanded
    pos = np.arange(n_out) * (fps_in / fps_out)
    i0 = np.clip(np.floor(pos + 1e-9).astype(int), 0, T - 1)
    i1 = np.minimum(i0 + 1, T - 1)
    w = np.clip(pos - i0, 0.0, 1.0).reshape((-1,) + (1,) * (x.ndim - 1))
    a, b = x[i0].astype(np.float64), x[i1].astype(np.float64)
    out = np.where(w < 1e-9, a, (1 - w) * a + w * b)
    return out.astype(x.dtype if np.issubdtype(x.dtype, np.floating) else np.float64)


def repair_spikes(poses: np.ndarray, spike: float = 0.2, ratio: float = 4.0) -> list[tuple[int, int]]:
    """Put joints that jump out for one or two frames back on the line between the frames around them,
    IN PLACE on ``poses (T, J, 2)`` (float, in torso lengths): a joint is a spike when it lies more than
    ``spike`` from that line and at least ``ratio`` x further than those frames lie from each other per
    frame (NaN compares False: a missing joint is never a spike). -> the (frame, joint) pairs repaired.

    One detector for both places that meet a 2D detector's glitches: the motion graph's bank
    (:func:`choreo.generators.graph.clean.repair_glitches`) and video poses (:mod:`choreo.pose.smooth`)."""
    repaired: list[tuple[int, int]] = []
    for width in (1, 2):  # spikes one or two frames long
        if len(poses) < width + 2:
            continue
        before, after = poses[: -width - 1], poses[width + 1 :]
        for k in range(width):
            inner = poses[1 + k : len(poses) - width + k]
            guess = before + (after - before) * (k + 1) / (width + 1)
            away = np.linalg.norm(inner - guess, axis=-1)  # (T', J)
            local = np.linalg.norm(after - before, axis=-1) / (width + 1)
            bad = (away > spike) & (away > ratio * np.maximum(local, 0.02))
            frames, joints = np.nonzero(bad)
            inner[frames, joints] = guess[frames, joints]
            repaired += [(int(f) + 1 + k, int(j)) for f, j in zip(frames, joints)]
    return repaired
