"""A clean bank: detector glitches repaired, calibration poses, intros and outros left out, near-duplicate
material kept once.

- :func:`repair_glitches`: one-frame left/right swaps of the arms or the legs (a 2D detector's classic
  error) are swapped back, and one- or two-frame spikes (a joint that jumps away and back) are replaced
  by the interpolation of their neighbours.
- :func:`usable_frames`: the frames worth dancing. A clip's opening and ending where the dancer barely
  moves (standing, waiting for the music) and any T-pose (arms held out level and still: a mocap
  calibration pose) are left out.
- :func:`duplicate_beats`: beats whose next two beats of motion are nearly the same as material kept
  before (Dance with Melody's waltz clips share their openings) are dropped, so the bank's budget holds
  distinct motion.
"""

from __future__ import annotations

import numpy as np

from ...constants import FPS
from ...skeleton import repair_spikes
from ...skeleton.layout import JOINT_INDEX, MIRROR
from .body import frames_at

_J = JOINT_INDEX
_ARMS = [_J[n] for n in ("RShoulder", "RElbow", "RWrist", "RHand", "LShoulder", "LElbow", "LWrist", "LHand")]
_LEGS = [_J[n] for n in ("RHip", "RKnee", "RAnkle", "RToe", "LHip", "LKnee", "LAnkle", "LToe")]


def _swap_groups(poses: np.ndarray, joints: list[int]) -> np.ndarray:
    out = poses.copy()
    out[:, joints] = poses[:, [MIRROR[j] for j in joints]]
    return out


def repair_glitches(poses: np.ndarray, spike: float = 0.2) -> tuple[np.ndarray, int]:
    """(T, 21, 2) model space -> (repaired copy, number of frames repaired).

    A frame is a swap when exchanging its left and right arm (or leg) joints brings it much nearer the
    mean of its neighbours; a joint is a spike when it lies more than ``spike`` torso from the line
    between the frames around it, and at least 4x further than those frames lie from theirs."""
    p = np.asarray(poses, np.float64).copy()
    repaired = set()
    for group in (_ARMS, _LEGS):
        for t in range(1, len(p) - 1):
            guess = 0.5 * (p[t - 1, group] + p[t + 1, group])
            keep = np.linalg.norm(p[t, group] - guess, axis=-1).mean()
            swapped = _swap_groups(p[t : t + 1], group)[0, group]
            swap = np.linalg.norm(swapped - guess, axis=-1).mean()
            if keep > 0.1 and swap < 0.4 * keep:
                p[t] = _swap_groups(p[t : t + 1], group)[0]
                repaired.add(t)
    repaired.update(t for t, _ in repair_spikes(p, spike))
    return p.astype(np.float32), len(repaired)


def _speed(poses: np.ndarray, fps: float) -> np.ndarray:
    """Mean joint speed (torso/s) per frame, smoothed over half a second."""
    v = np.linalg.norm(np.diff(poses, axis=0), axis=-1).mean(-1) * fps
    v = np.concatenate([v[:1], v])
    k = max(1, int(fps // 2))
    return np.convolve(v, np.ones(k) / k, mode="same")


def t_pose_frames(poses: np.ndarray, fps: float = FPS) -> np.ndarray:
    """(T,) bool: arms held out level (both wrists beyond 0.7 torso from the neck, near shoulder height)
    for at least half a second with little motion: a calibration pose."""
    p = np.asarray(poses, np.float64)
    neck = p[:, _J["Neck"]]
    out = np.ones(len(p), bool)
    for wrist, shoulder in (("RWrist", "RShoulder"), ("LWrist", "LShoulder")):
        w, s = p[:, _J[wrist]], p[:, _J[shoulder]]
        out &= (np.abs(w[:, 0] - neck[:, 0]) > 0.7) & (np.abs(w[:, 1] - s[:, 1]) < 0.25)
    slow = _speed(p, fps) < 0.6
    candidate = out & slow
    # only runs of at least half a second
    keep = np.zeros(len(p), bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], candidate.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a >= fps / 2:
            keep[max(0, a - int(fps)) : b + int(fps)] = True  # and the second around it (getting in and out)
    return keep


def usable_frames(poses: np.ndarray, fps: float = FPS, still: float = 0.35) -> np.ndarray:
    """(T,) bool: the frames to dance. Leaves out the opening until the dancer first moves at ``still``
    of the clip's median speed, the ending after they last do, and calibration T-poses."""
    p = np.asarray(poses, np.float64)
    usable = np.ones(len(p), bool)
    if len(p) < 3:
        return usable
    speed = _speed(p, fps)
    moving = speed >= still * np.median(speed)
    if moving.any():
        first, last = int(np.argmax(moving)), len(p) - int(np.argmax(moving[::-1]))
        usable[:first] = False
        usable[last:] = False
    return usable & ~t_pose_frames(p, fps)


def beat_descriptor(poses: np.ndarray, start: float, stop: float, samples: int = 8) -> np.ndarray:
    """The motion between two times (s) as ``samples`` poses, x centred on the hips: a flat vector."""
    frames = frames_at(poses, np.linspace(start, stop, samples))
    frames = frames - np.stack([frames[:, _J["MidHip"], 0], np.zeros(samples)], -1)[:, None]
    return frames.reshape(-1)


def duplicate_beats(descriptors: list[np.ndarray], threshold: float = 0.06) -> list[np.ndarray]:
    """For clips' per-beat descriptors [(B_k, F)], in order: (B_k,) bool, True where the beat's motion is
    within ``threshold`` (mean absolute joint difference, torso) of a beat kept before it (any clip)."""
    width = next((d.shape[1] for d in descriptors if d.ndim == 2 and len(d)), 0)
    kept = np.empty((max(16, sum(len(d) for d in descriptors)), width), np.float32)
    n = 0
    out = []
    for d in descriptors:
        flags = np.zeros(len(d), bool)
        for i, row in enumerate(d):
            if n and np.abs(kept[:n] - row).mean(-1).min() < threshold:
                flags[i] = True
                continue
            kept[n] = row
            n += 1
        out.append(flags)
    return out
