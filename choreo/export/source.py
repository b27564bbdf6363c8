"""The dance to export: a ``.npy`` of ``choreo generate`` (with its ``.json``) or a ``.motion.npz`` of
``choreo extract``, read into a :class:`DanceSource`."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np

from .. import skeleton
from ..errors import MotionError

PathLike = Union[str, os.PathLike]
Progress = Optional[Callable[[int, int], None]]

_J = skeleton.JOINT_INDEX


@dataclass
class DanceSource:
    """A dance to export: model-space poses and what is known about them."""

    poses: np.ndarray  # (T, 21, 2) float32 model space, y up
    fps: float = 30.0
    name: str = ""
    path: Optional[Path] = None
    metadata: Optional[dict] = None  # the .json beside a generated .npy (None when there is none)
    confidence: Optional[np.ndarray] = None  # (T, 21) when the source has it
    estimated: Optional[np.ndarray] = None  # (21,) bool flags when the source has them
    travel: Optional[np.ndarray] = None  # (T, 2) floor travel in torso lengths (from frame 0), if known
    notes: list = field(default_factory=list)


def _flags(value, where: str) -> np.ndarray:
    """Estimated-joint flags: 21 booleans, or a list of joint names."""
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        unknown = [v for v in value if v not in _J]
        if unknown:
            raise MotionError(f"{where}: unknown joint names in 'estimated': {', '.join(unknown)}")
        flags = np.zeros(skeleton.NUM_JOINTS, dtype=bool)
        flags[[_J[v] for v in value]] = True
        return flags
    flags = np.asarray(value)
    if flags.shape != (skeleton.NUM_JOINTS,):
        raise MotionError(f"{where}: 'estimated' must be 21 flags or a list of joint names")
    return flags.astype(bool)


def load_dance(path: PathLike) -> DanceSource:
    """A dance file -> :class:`DanceSource`; anything that is not a dance -> MotionError naming it.

    ``.npy`` ``(T, 21, 2)`` of ``choreo generate`` (model space) with its optional ``<stem>.json``
    (its ``fps``; optional ``estimated``: 21 flags or joint names; optional ``root_trajectory``
    ``(T, 2)``: floor travel in torso lengths); or a ``.motion.npz`` of ``choreo extract`` (its
    confidences, estimated flags and normalisation, from which the floor travel is restored).
    """
    from ..io_utils import load_numpy

    path = Path(path)
    if not path.is_file():
        raise MotionError(f"{path}: no such dance file")
    name = path.name
    if name.endswith(".motion.npz"):
        try:
            with load_numpy(path, archive=True) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError) as exc:
            raise MotionError(f"{path}: not a readable .motion.npz ({exc})") from None
        if "poses" not in data:
            raise MotionError(f"{path}: not a dance (a .motion.npz without 'poses')")
        poses = _check_dance(data["poses"], path)
        T = len(poses)
        conf = data.get("confidence")
        conf = np.asarray(conf, dtype=np.float32) if conf is not None and np.shape(conf) == (T, 21) else None
        est = data.get("estimated")
        est = np.asarray(est, dtype=bool) if est is not None and np.shape(est) == (21,) else None
        travel = None
        if "norm_root_trajectory" in data and "norm_scale" in data:
            root = np.asarray(data["norm_root_trajectory"], dtype=np.float64)
            scale = float(data["norm_scale"])
            if root.shape == (T, 2) and scale > 0:
                travel = (root - root[0]) / scale
                check_coordinates(travel, path, "floor travel value")
                travel = travel.astype(np.float32)
        fps = float(data["fps"]) if "fps" in data else 30.0
        return DanceSource(poses, fps, name[: -len(".motion.npz")], path, None, conf, est, travel)
    if path.suffix.lower() != ".npy":
        raise MotionError(f"{path}: not a dance (expected a .npy of `choreo generate` or a .motion.npz)")
    try:
        array = load_numpy(path, archive=False)
    except (OSError, ValueError, EOFError) as exc:
        raise MotionError(f"{path}: not a dance: {exc}") from None
    poses = _check_dance(array, path)
    meta, est, travel, fps = None, None, None, 30.0
    sidecar = path.with_suffix(".json")
    if sidecar.is_file():
        try:
            meta = json.loads(sidecar.read_text())
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise MotionError(f"{sidecar}: the dance's metadata is not readable JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise MotionError(f"{sidecar}: the dance's metadata is not a JSON object")
        fps = float(meta.get("fps", 30.0) or 30.0)
        if not (math.isfinite(fps) and fps > 0):
            raise MotionError(f"{sidecar}: invalid fps {meta.get('fps')!r}")
        if "estimated" in meta:
            est = _flags(meta["estimated"], str(sidecar))
        if "root_trajectory" in meta:
            try:
                travel = np.asarray(meta["root_trajectory"], dtype=np.float64)
            except (TypeError, ValueError):
                travel = np.empty(0)
            if travel.shape != (len(poses), 2):
                raise MotionError(f"{sidecar}: 'root_trajectory' must be ({len(poses)}, 2) numbers, got {travel.shape}")
            check_coordinates(travel, sidecar, "'root_trajectory' value")
            travel = travel.astype(np.float32)
    return DanceSource(poses, fps, path.stem, path, meta, None, est, travel)


def _check_dance(array, path: Path) -> np.ndarray:
    a = np.asarray(array)
    if not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.complexfloating) or a.ndim != 3 or a.shape[1:] != (skeleton.NUM_JOINTS, 2):
        raise MotionError(
            f"{path}: not a dance: array of shape {a.shape} and type {a.dtype}, expected (frames, 21, 2) numbers"
        )
    if len(a) == 0:
        raise MotionError(f"{path}: the dance has no frames")
    check_coordinates(a, path)
    if np.isnan(a).all():
        raise MotionError(f"{path}: every joint of the dance is NaN (missing): nothing to export")
    return a.astype(np.float32)


def check_coordinates(values, where, what: str = "coordinate") -> None:
    """Refuse infinite or out-of-range values (NaN is a missing point) in the words ``render`` uses
    (choreo/motion_io/common.py, with its :data:`MAX_COORDINATE`): exported, they would be blank fields,
    zeros or a figure off the picture. Checked before any cast (1e40 in a float64 file is inf in float32)."""
    from ..motion_io.common import MAX_COORDINATE

    a = np.asarray(values, dtype=np.float64)
    infinite = int(np.isinf(a).sum())
    if infinite:
        raise MotionError(f"{where}: {infinite:,} {what}{'s are' if infinite > 1 else ' is'} infinite (a corrupt file?)")
    largest = float(np.nanmax(np.abs(a))) if not np.isnan(a).all() else 0.0
    if largest > MAX_COORDINATE:
        raise MotionError(f"{where}: {what}s up to {largest:.3g}, out of range for a dancer (more than {MAX_COORDINATE:.0e} "
                          "torso lengths: a corrupt file?)")
