"""The :class:`Motion` clip and the steps every reader ends with (:func:`_finish`).

Every clip goes through the same steps: convert to the 21 joints (:func:`choreo.skeleton.convert`),
reject it if more than half of its frames lack the core joints, interpolate gaps up to 0.5 s, resample
to 30 fps, fill what is still missing from the parent joint (confidence stays 0 there), and for 3D
clips project to the front view. Every failure is a one-line :class:`~choreo.errors.MotionError`
naming the file.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np

from .. import skeleton
from ..errors import MotionError

FPS = 30.0
MOTION_SUFFIX = ".motion.npz"
MOTION_FORMAT_VERSION = 1
MAX_GAP_SECONDS = 0.5  # gaps up to this long are interpolated linearly
MAX_MISSING_FRACTION = 0.5  # a clip with more frames than this lacking core joints is rejected
MAX_COORDINATE = 1e6  # metres or pixels: real clips stay below 1e4 (the coach clips: 1490 px); beyond, corrupt
LAYOUT_NAMES = ("choreo21", "body25", "coco17", "coco18", "mpi15")
_COUNT_TO_LAYOUT = {21: "choreo21", 25: "body25", 17: "coco17", 18: "coco18", 15: "mpi15"}

PathLike = Union[str, os.PathLike]
Progress = Optional[Callable[[int, int], None]]


@dataclass
class Motion:
    """One coach clip in the 21-joint layout at ``fps`` (30 after reading)."""

    poses: np.ndarray  # (T, 21, 2) float32, y up, source units (metres, or pixels with y negated)
    confidence: np.ndarray  # (T, 21) float32: 1 measured (or the detector's score), 0 interpolated/filled
    fps: float = FPS
    joints3d: Optional[np.ndarray] = None  # (T, 21, 3) metres, y up, for 3D sources (yaw augmentation)
    estimated: np.ndarray = field(default_factory=lambda: np.zeros(skeleton.NUM_JOINTS, dtype=bool))  # (21,)
    beat_times: Optional[np.ndarray] = None  # (B,) seconds from frame 0, when the source gives beats only
    name: str = ""  # clip name (file stem, or the OpenPose folder's name)
    source: str = ""  # format read: npz-2d, npz-3d, motion-npz, openpose, bvh, npy
    style: Optional[str] = None  # the dance style, when the pack's manifest says it
    image_size: Optional[tuple[int, int]] = None  # (W, H) pixels of 2D video keypoints, when known
    music: Optional[Path] = None  # the clip's own song, when the pack's manifest has one
    music_offset_s: float = 0.0  # time in ``music`` at which frame 0 happens
    trimmed: tuple[int, int] = (0, 0)  # frames cut from (start, end): a calibration pose (see calibration.py)

    @property
    def seconds(self) -> float:
        return len(self.poses) / self.fps


# ------------------------------------------------------------------------------------------ pipeline


def _finish(
    path: Path,
    keypoints: np.ndarray,
    names,
    confidence: Optional[np.ndarray],
    fps: float,
    source: str,
    **meta,
) -> Motion:
    """Source keypoints (T, J, D) -> a checked, gap-filled, 30-fps Motion."""
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.ndim != 3 or kp.shape[2] not in (2, 3):
        raise MotionError(f"{path}: expected keypoints of shape (T, J, 2|3), got {kp.shape}")
    if len(kp) == 0:
        raise MotionError(f"{path}: the clip has no frames")
    infinite = int(np.isinf(kp).sum())
    if infinite:  # NaN is a missing point; an infinity is no point at all
        raise MotionError(f"{path}: {infinite:,} coordinate{'s are' if infinite > 1 else ' is'} infinite (a corrupt file?)")
    if not np.isfinite(kp).any():
        raise MotionError(f"{path}: every coordinate is NaN (missing): no pose to read")
    largest = float(np.nanmax(np.abs(kp)))
    if largest > MAX_COORDINATE:
        raise MotionError(f"{path}: coordinates up to {largest:.3g}, out of range for a dancer (more than {MAX_COORDINATE:.0e} "
                          "metres or pixels: a corrupt file?)")
    if not np.isfinite(fps) or fps <= 0:
        raise MotionError(f"{path}: invalid frame rate {fps} (pass --fps)")
    try:
        poses, conf, estimated = skeleton.convert(kp, names, confidence)
    except MotionError as exc:
        raise MotionError(f"{path}: {exc}") from None
    present = conf[:, list(skeleton.CORE_JOINTS)] > 0
    core_ok = present.all(axis=1)
    if not core_ok.any():
        raise MotionError(f"{path}: no frame has the neck, shoulders and hips: nothing to read")
    lacking = 1.0 - core_ok.mean()
    if lacking > MAX_MISSING_FRACTION:
        raise MotionError(
            f"{path}: {100 * lacking:.0f}% of the frames lack the neck, shoulders or hips "
            f"(more than {100 * MAX_MISSING_FRACTION:.0f}%): too little of the dancer to use"
        )
    poses, conf = skeleton.interpolate_gaps(poses, conf, max_gap_frames=int(round(MAX_GAP_SECONDS * fps)))
    if abs(fps - FPS) > 1e-3:
        poses = skeleton.resample(poses, fps, FPS)
        conf = skeleton.resample(conf, fps, FPS)
        conf = np.where(np.isfinite(poses).all(-1), conf, 0.0).astype(np.float32)
    try:
        poses = skeleton.fill_missing(poses, conf)
    except MotionError as exc:
        raise MotionError(f"{path}: {exc}") from None
    joints3d = None
    if poses.shape[2] == 3:
        joints3d = poses.astype(np.float32)
        poses = skeleton.project(joints3d)
    beat_times = meta.pop("beat_times", None)
    if beat_times is not None:
        beat_times = np.asarray(beat_times, dtype=np.float32).reshape(-1)
    return Motion(
        poses=poses.astype(np.float32),
        confidence=conf.astype(np.float32),
        fps=FPS,
        joints3d=joints3d,
        estimated=estimated,
        beat_times=beat_times,
        source=source,
        **meta,
    )


def _clip_name(path: Path) -> str:
    name = path.name
    if name.endswith(MOTION_SUFFIX):
        return name[: -len(MOTION_SUFFIX)]
    return path.stem if path.is_file() or path.suffix else name
