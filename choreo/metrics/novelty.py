"""New dances or replays: how far a window of a dance is from its nearest window of the training data.

A design that replays the coach clips has generated windows almost on top of training windows, nearer
than held-out real dances ever come; a design that dances anew is about as far from them as held-out
real dancing is. :func:`novelty_ratio` is the median nearest-training-window distance of the generated
windows over the same median of held-out real windows: ~1 = as new as unseen real dancing, below 0.5 =
replaying the training clips.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from ..constants import FPS
from .motion import cut_windows

NOVELTY_WINDOW_S = 2.0  # window length
NOVELTY_FRAME_STEP = 2  # every 2nd frame of a window enters its feature (15 fps is plenty for a distance)


def novelty_features(
    dances: Sequence[np.ndarray],
    window_s: float = NOVELTY_WINDOW_S,
    hop_s: Optional[float] = None,
    fps: float = FPS,
    frame_step: int = NOVELTY_FRAME_STEP,
) -> np.ndarray:
    """One feature vector per window of ``window_s`` seconds every ``hop_s`` (default: no overlap).

    A window (n, 21, 2) model space is moved so its centroid (mean over its frames and joints) is at 0,
    which keeps posture and movement but drops where the dancer stands; every ``frame_step``-th frame is
    kept and flattened, divided by sqrt(its length) so that the Euclidean distance of two features is
    the RMS distance of their coordinates (torso units). Dances shorter than a window give nothing.
    dances: list of (T, 21, 2) -> (N, F) float32.
    """
    size = int(round(window_s * fps))
    hop = max(1, int(round((hop_s or window_s) * fps)))
    rows = []
    for dance in dances:
        dance = np.asarray(dance, dtype=np.float64)[..., :2]
        for window in cut_windows(dance, size, hop, keep_short=False):
            window = window[::frame_step]
            window = window - window.reshape(-1, 2).mean(axis=0)
            rows.append(window.ravel())
    if not rows:
        return np.zeros((0, 0), np.float32)
    feats = np.stack(rows)
    return (feats / np.sqrt(feats.shape[1])).astype(np.float32)


def nearest_distances(queries: np.ndarray, reference: np.ndarray, batch: int = 512) -> np.ndarray:
    """For every query row, the Euclidean distance to its nearest reference row: (N, F), (M, F) -> (N,).

    Exact (|q|^2 + |r|^2 - 2 q.r in float64 batches, clipped at 0); NaN rows are not allowed.
    """
    queries = np.asarray(queries, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    if len(queries) == 0:
        return np.zeros(0)
    if len(reference) == 0:
        return np.full(len(queries), np.nan)
    if queries.shape[1] != reference.shape[1]:
        raise ValueError(f"feature sizes differ: {queries.shape[1]} vs {reference.shape[1]}")
    ref_sq = (reference**2).sum(axis=1)
    out = np.empty(len(queries))
    for start in range(0, len(queries), batch):
        q = queries[start : start + batch]
        d2 = (q**2).sum(axis=1)[:, None] + ref_sq[None, :] - 2.0 * q @ reference.T
        out[start : start + batch] = np.sqrt(np.clip(d2.min(axis=1), 0.0, None))
    return out


def novelty_ratio(generated: np.ndarray, real: np.ndarray, train: np.ndarray) -> dict[str, float]:
    """Median distance of each generated window to its nearest training window, over the same median
    for held-out real windows (all are :func:`novelty_features`; ``train`` is the training split's windows
    of every style, subsampled with a fixed hop for speed).

    Returns ``{"ratio", "generated", "real", "windows"}``: the ratio (NaN when undefined), the two medians
    (torso units, RMS per coordinate) and the number of generated windows.
    """
    gen = float(np.median(nearest_distances(generated, train))) if len(generated) else float("nan")
    ref = float(np.median(nearest_distances(real, train))) if len(real) else float("nan")
    ratio = gen / ref if np.isfinite(gen) and np.isfinite(ref) and ref > 0 else float("nan")
    return {"ratio": float(ratio), "generated": gen, "real": ref, "windows": int(len(generated))}
