"""Motion curves, dance beats and windows: the numpy basics every other metric module uses.

poses: float ``(T, J, 2)`` (J = 21 in the choreo layout) at ``fps`` frames per second, y up, model space.
"""

from __future__ import annotations

import contextlib
import warnings
from typing import Iterator, Optional, Sequence

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks

from ..constants import FPS

# Bailando smooths the motion curve with a Gaussian of sigma 5 frames at 60 fps = 83 ms; we keep the time.
MOTION_SMOOTH_S = 5 / 60


# --------------------------------------------------------------------------------------------------------
# Motion curves
# --------------------------------------------------------------------------------------------------------


def _as_poses(poses: np.ndarray) -> np.ndarray:
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[-1] not in (2, 3):
        raise ValueError(f"poses must be (T, J, 2|3), got shape {poses.shape}")
    return poses


def _fill_nan_1d(signal: np.ndarray) -> np.ndarray:
    """Linear interpolation over NaN samples of a 1-D signal (all NaN -> zeros)."""
    signal = np.asarray(signal, dtype=np.float64)
    bad = ~np.isfinite(signal)
    if not bad.any():
        return signal
    if bad.all():
        return np.zeros_like(signal)
    idx = np.arange(len(signal))
    out = signal.copy()
    out[bad] = np.interp(idx[bad], idx[~bad], signal[~bad])
    return out


@contextlib.contextmanager
def _quiet_nanmean() -> Iterator[None]:
    """Silence numpy's 'Mean of empty slice' warnings (all-NaN rows are handled by the callers)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)
        yield


def joint_speeds(poses: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Per-joint speed between consecutive frames, units per second.

    poses (T, J, D) -> (T-1, J); sample i is the speed between frames i and i+1 (time (i + 0.5) / fps).
    """
    poses = _as_poses(poses)
    return np.linalg.norm(np.diff(poses, axis=0), axis=-1) * fps


def mean_joint_speed(poses: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Mean over joints of the frame-to-frame speed (Bailando's motion curve), units/s: (T, J, D) -> (T-1,).

    Missing (NaN) joints are left out of the mean; frames with no joint at all are interpolated.
    """
    speeds = joint_speeds(poses, fps)
    if speeds.shape[0] == 0:
        return np.zeros(0)
    with np.errstate(invalid="ignore"), _quiet_nanmean():
        curve = np.nanmean(speeds, axis=1)
    return _fill_nan_1d(curve)


def _parabolic_offset(y_prev: np.ndarray, y_mid: np.ndarray, y_next: np.ndarray) -> np.ndarray:
    """Sub-sample position (-0.5..0.5) of the extremum of the parabola through three samples."""
    denom = y_prev - 2 * y_mid + y_next
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(np.abs(denom) > 1e-12, 0.5 * (y_prev - y_next) / denom, 0.0)
    return np.clip(off, -0.5, 0.5)


def motion_beats(
    poses: np.ndarray,
    fps: float = FPS,
    sigma: float = MOTION_SMOOTH_S,
    min_prominence: float = 0.0,
    flat_speed: float = 0.001,
) -> np.ndarray:
    """Dance beats: times (s) where the movement sharply slows down.

    Bailando's recipe: the mean over joints of the frame-to-frame displacement, smoothed with a Gaussian
    (sigma 5 frames at 60 fps: ``sigma`` = 83 ms, in seconds, = 2.5 frames at 30 fps), and its local minima.
    Guard against flat and frozen stretches, where float noise would make a "beat" every few frames:
    a minimum counts only if the curve rises on both sides by at least ``flat_speed`` (units/s; torso/s
    in model space) and by ``min_prominence`` x the curve's median (0 by default, as Bailando); a flat
    stretch gives one beat at its middle (Bailando's strict ``argrelextrema`` gives none). Times are
    refined to sub-frame precision with a parabola through the minimum and its neighbours.
    On the pack's real dances ~3 % of Bailando's minima are ripples shallower than 0.001 torso/s (the
    default floor); ``min_prominence=0.05`` would drop about a third of them and lower every BAS, own and
    shifted alike.

    poses (T, J, 2|3) -> (B,) seconds, sorted.
    """
    curve = mean_joint_speed(poses, fps)
    if len(curve) < 3:
        return np.zeros(0)
    smooth = gaussian_filter1d(curve, sigma * fps, mode="nearest") if sigma > 0 else curve
    threshold = max(min_prominence * float(np.median(smooth)), flat_speed)
    idx, _ = find_peaks(-smooth, prominence=threshold)
    idx = idx[(idx > 0) & (idx < len(smooth) - 1)]
    offsets = _parabolic_offset(smooth[idx - 1], smooth[idx], smooth[idx + 1])
    return (idx + offsets + 0.5) / fps  # speed sample i sits between frames i and i+1


def split_windows(
    poses: np.ndarray, window_s: float = 4.0, hop_s: Optional[float] = None, fps: float = FPS, keep_short: bool = True
) -> list[np.ndarray]:
    """Cut a dance (T, J, 2) into windows of ``window_s`` seconds every ``hop_s`` (default: no overlap).

    A dance shorter than one window gives itself as the only window (``keep_short``) or nothing.
    """
    return cut_windows(poses, int(round(window_s * fps)), int(round((hop_s or window_s) * fps)), keep_short)


def cut_windows(poses: np.ndarray, size: int, hop: Optional[int] = None, keep_short: bool = True) -> list[np.ndarray]:
    """The one window cutter: windows of ``size`` frames starting every ``hop`` frames (default ``size``:
    no overlap) at frame 0, the tail that does not fill a window left out; a dance shorter than ``size``
    frames gives itself as the only window when ``keep_short``, else nothing. (T, ...) -> list of views."""
    hop = max(1, int(hop or size))
    if len(poses) < size:
        return [np.asarray(poses)] if keep_short else []
    return [np.asarray(poses[s : s + size]) for s in range(0, len(poses) - size + 1, hop)]



def _nanmean(values: Sequence[float]) -> float:
    values = np.asarray([v for v in values if v is not None], dtype=np.float64)
    return float(np.nanmean(values)) if np.isfinite(values).any() else float("nan")


def _mean_pairwise_distance(a: np.ndarray, b: np.ndarray, exclude_self: bool) -> float:
    diff = a[:, None, :] - b[None, :, :]
    dist = np.sqrt((diff**2).sum(-1))  # (N, M)
    if exclude_self:
        n = len(a)
        if n < 2:
            return float("nan")
        return float((dist.sum() - np.trace(dist)) / (n * (n - 1)))
    return float(dist.mean())
