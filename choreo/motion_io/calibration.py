"""Calibration poses at the ends of a take: motion capture (BVH) often opens, or closes, with the actor
in a T-pose (arms straight out to the sides) for the suit's calibration. Those frames are not dance, and
a style fitted from them stands in a T-pose; :func:`trim_motion` cuts them (detected, or given seconds).
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from .. import skeleton
from ..errors import MotionError
from .common import Motion

T_SPAN = 2.0  # wrist to wrist across, in torso lengths: arms out wide (a dance pose rarely holds it)
T_DROP = 0.3  # each wrist within this many torso lengths of its shoulder's height: arms horizontal
MIN_RUN_S = 0.2  # a shorter run of T-like frames is a dance move passing through, not a calibration


def t_pose_frames(poses: np.ndarray) -> np.ndarray:
    """``(T,)`` bool: frames of ``poses (T, 21, 2)`` (y up) in a T-pose (arms straight out, horizontal)."""
    J = skeleton.JOINT_INDEX
    p = np.asarray(poses, dtype=np.float64)
    torso = np.linalg.norm(p[:, J["Neck"]] - p[:, J["MidHip"]], axis=1)
    torso = np.where(torso > 1e-9, torso, np.nan)
    span = np.abs(p[:, J["LWrist"], 0] - p[:, J["RWrist"], 0]) / torso
    drop = np.maximum(np.abs(p[:, J["LWrist"], 1] - p[:, J["LShoulder"], 1]),
                      np.abs(p[:, J["RWrist"], 1] - p[:, J["RShoulder"], 1])) / torso  # fmt: skip
    with np.errstate(invalid="ignore"):
        return (span > T_SPAN) & (drop < T_DROP)


def calibration_frames(poses: np.ndarray, fps: float) -> tuple[int, int]:
    """(frames at the start, frames at the end) that are a calibration T-pose: a run of at least
    ``MIN_RUN_S`` seconds of T-pose frames from the first (or to the last) frame; (0, 0) when none."""
    tp = t_pose_frames(poses)
    n = len(tp)

    def run(flags: np.ndarray) -> int:
        length = int(np.argmin(flags)) if not flags.all() else len(flags)
        return length if length >= max(1, round(MIN_RUN_S * fps)) else 0

    start, end = run(tp), run(tp[::-1])
    if start + end >= n - 1:  # all of it looks like a T-pose: keep the clip as it is (it is not a take)
        return 0, 0
    return start, end


def trim_motion(motion: Motion, start_s: Optional[float] = None, end_s: Optional[float] = None,
                detect: bool = True) -> Motion:
    """``motion`` without its calibration frames: ``start_s``/``end_s`` seconds cut from each end when
    given, else (with ``detect``) the T-pose runs :func:`calibration_frames` finds. Trimmed frames are
    recorded in ``motion.trimmed`` as (start, end) frames."""
    fps = float(motion.fps)
    n = len(motion.poses)
    for label, value in (("--trim-start", start_s), ("--trim-end", end_s)):
        if value is not None and not (0 <= value < float("inf")):
            raise MotionError(f"{motion.name or 'clip'}: {label} must be seconds >= 0, got {value}")
    found = calibration_frames(motion.poses, fps) if detect and (start_s is None or end_s is None) else (0, 0)
    start = found[0] if start_s is None else int(round(start_s * fps))
    end = found[1] if end_s is None else int(round(end_s * fps))
    if start == 0 and end == 0:
        return dataclasses.replace(motion, trimmed=(0, 0))
    if start + end >= n - 1:
        raise MotionError(f"{motion.name or 'clip'}: trimming {start / fps:.2f} s + {end / fps:.2f} s leaves nothing "
                          f"of its {n / fps:.2f} s")
    keep = slice(start, n - end)
    changes = {"poses": motion.poses[keep], "confidence": motion.confidence[keep], "trimmed": (start, end),
               "music_offset_s": motion.music_offset_s + start / fps}
    if motion.joints3d is not None:
        changes["joints3d"] = motion.joints3d[keep]
    if motion.beat_times is not None:
        beats = np.asarray(motion.beat_times) - start / fps
        changes["beat_times"] = beats[(beats >= 0) & (beats < (n - start - end) / fps)]
    return dataclasses.replace(motion, **changes)
