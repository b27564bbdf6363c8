"""Geometry of a dance (front projection, mirror, bone and torso lengths) and model space.

Model space (what the networks see) is the output of :func:`normalize`: every joint minus a 1-second
centred moving average of the MidHip trajectory (the hips keep their sway and bounce, travel across the
floor is removed), divided by the clip's median torso length |Neck - MidHip| (torso ~ 1), y up.
:func:`denormalize` inverts it exactly with the stored :class:`NormParams`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional

import numpy as np

from ..errors import MotionError
from .layout import _J, BONES, MIRROR, NUM_JOINTS

STANDARD_TORSO = 0.5  # metres: the torso length denormalize(x, None) gives
STANDARD_ROOT_HEIGHT = 0.9  # metres: where denormalize(x, None) puts the hips (feet near y = 0)


def project(joints3d: np.ndarray, yaw_deg: float = 0.0) -> np.ndarray:
    """Orthographic front view of 3D joints ``(T, 21, 3)`` -> ``(T, 21, 2)`` float32, y up.

    The pack's 3D convention: +y up, the dancer initially faces +z, towards the camera, so the image x
    is the world x (the dancer's left appears on the right, as in a video of someone facing you).
    ``yaw_deg`` first turns the whole dance about the vertical axis through the mean MidHip position
    (positive: the dancer turns towards +x, i.e. to their left); training uses it for augmentation.
    """
    j = np.asarray(joints3d, dtype=np.float64)
    if j.ndim != 3 or j.shape[1:] != (NUM_JOINTS, 3):
        raise MotionError(f"project() expects (T, 21, 3) joints, got shape {j.shape}")
    x, y, z = j[..., 0], j[..., 1], j[..., 2]
    if yaw_deg:
        root = j[:, _J["MidHip"]]
        finite = np.isfinite(root).all(-1)
        ax, az = (np.mean(root[finite, 0]), np.mean(root[finite, 2])) if finite.any() else (0.0, 0.0)
        a = np.deg2rad(yaw_deg)
        x = np.cos(a) * (x - ax) + np.sin(a) * (z - az) + ax
    return np.stack([x, y], axis=-1).astype(np.float32)


def mirror(poses: np.ndarray, axis: Optional[float] = None) -> np.ndarray:
    """Swap left and right and reflect x about ``axis``: ``(T, 21, D)`` -> same shape.

    ``axis`` None: the clip's mean MidHip x, one constant for the clip, so travel across the floor is
    mirrored too; 0 in model space (x negated; also right for velocities). Confidences follow with
    ``confidence[:, MIRROR]``. ``mirror(mirror(p)) == p``.
    """
    p = np.asarray(poses)
    if p.ndim != 3 or p.shape[1] != NUM_JOINTS:
        raise MotionError(f"mirror() expects (T, 21, D) poses, got shape {p.shape}")
    if axis is None:
        root_x = p[:, _J["MidHip"], 0]
        axis = float(np.nanmean(root_x)) if np.isfinite(root_x).any() else 0.0
    out = p[:, list(MIRROR)].copy()
    out[..., 0] = 2 * axis - out[..., 0]
    return out


def bone_lengths(poses: np.ndarray) -> np.ndarray:
    """Length of every bone of :data:`BONES` in every frame: ``(T, 21, D)`` -> ``(T, len(BONES))``."""
    p = np.asarray(poses, dtype=np.float64)
    parents = [a for a, _ in BONES]
    children = [b for _, b in BONES]
    return np.linalg.norm(p[:, children] - p[:, parents], axis=-1)


def torso_length(poses: np.ndarray) -> float:
    """Median |Neck - MidHip| over the frames where both are known (NaN if none)."""
    p = np.asarray(poses, dtype=np.float64)
    d = np.linalg.norm(p[:, _J["Neck"]] - p[:, _J["MidHip"]], axis=-1)
    return float(np.nanmedian(d)) if np.isfinite(d).any() else float("nan")


# ------------------------------------------------------------------------------------------ model space


@dataclass
class NormParams:
    """What :func:`normalize` removed, so :func:`denormalize` can put it back."""

    scale: float  # median torso length |Neck - MidHip| of the clip, in source units
    root_trajectory: np.ndarray  # (T, D) the 1-second centred moving average of MidHip, in source units

    def to_dict(self) -> dict:
        return {"scale": float(self.scale), "root_trajectory": np.asarray(self.root_trajectory, dtype=np.float32)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "NormParams":
        root = np.asarray(d["root_trajectory"], dtype=np.float32)
        if root.ndim != 2:
            raise MotionError(f"norm params: root_trajectory must be (T, D), got shape {root.shape}")
        return cls(scale=float(np.asarray(d["scale"])), root_trajectory=root)


def _moving_average(x: np.ndarray, half: int) -> np.ndarray:
    """NaN-aware centred moving average over ``2*half+1`` frames (truncated at the ends): (T, D) -> (T, D).

    Frames with no valid sample in their window are filled by linear interpolation between neighbours.
    """
    T = len(x)
    valid = np.isfinite(x).all(-1)
    if not valid.any():
        raise MotionError("cannot normalise: the hips (MidHip) are missing in every frame")
    xs = np.where(valid[:, None], x, 0.0)
    cs = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(xs, axis=0)])
    cn = np.concatenate([[0], np.cumsum(valid)])
    t = np.arange(T)
    lo, hi = np.clip(t - half, 0, T), np.clip(t + half + 1, 0, T)
    n = cn[hi] - cn[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        avg = (cs[hi] - cs[lo]) / n[:, None]
    ok = n > 0
    if not ok.all():
        for d in range(x.shape[1]):
            avg[:, d] = np.interp(t, t[ok], avg[ok, d])
    return avg


def normalize(poses: np.ndarray, fps: float = 30.0) -> tuple[np.ndarray, NormParams]:
    """Source-unit poses ``(T, 21, D)`` (y up) -> model space ``(T, 21, D)`` float32 and the NormParams.

    ``normed = (poses - root[:, None]) / scale`` with ``root`` the centred moving average of the MidHip
    trajectory over 1 second (``round(fps)`` frames, odd; truncated at the clip's ends) and ``scale`` the
    median torso length |Neck - MidHip|. NaN joints stay NaN.
    """
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim != 3 or p.shape[1] != NUM_JOINTS or len(p) == 0:
        raise MotionError(f"normalize() expects (T, 21, D) poses with T > 0, got shape {p.shape}")
    scale = torso_length(p)
    if not np.isfinite(scale) or scale <= 1e-9:
        raise MotionError("cannot normalise: no frame has both the neck and the hips")
    half = max(0, int(round(fps)) // 2)
    root = _moving_average(p[:, _J["MidHip"]], half)
    normed = (p - root[:, None, :]) / scale
    return normed.astype(np.float32), NormParams(scale=scale, root_trajectory=root.astype(np.float32))


def denormalize(normed: np.ndarray, params: Optional[NormParams] = None) -> np.ndarray:
    """Model space ``(T, 21, D)`` -> source units ``(T, 21, D)`` float32 (inverse of :func:`normalize`).

    Without ``params`` (a generated dance) the dance is placed at a standard size: torso 0.5 m,
    hips at x = 0, y = 0.9 m (feet near the floor), in metres.
    """
    x = np.asarray(normed, dtype=np.float64)
    if x.ndim != 3 or x.shape[1] != NUM_JOINTS:
        raise MotionError(f"denormalize() expects (T, 21, D) poses, got shape {x.shape}")
    if params is None:
        root = np.zeros((len(x), x.shape[2]))
        root[:, 1] = STANDARD_ROOT_HEIGHT
        scale = STANDARD_TORSO
    else:
        root = np.asarray(params.root_trajectory, dtype=np.float64)
        scale = float(params.scale)
        if root.shape != (len(x), x.shape[2]):
            raise MotionError(f"norm params are for {root.shape[0]} frames of {root.shape[1]}D, the poses have {x.shape[0]} of {x.shape[2]}D")
    return (x * scale + root[:, None, :]).astype(np.float32)
