"""Every applicable metric for a set of dances (what ``choreo evaluate`` prints)."""

from __future__ import annotations

from typing import Any, Callable, Optional, Sequence

import numpy as np

from ..constants import FPS
from .classifier import StyleClassifier
from .motion import _as_poses, _nanmean, cut_windows
from .realism import FeatureStats, bone_length_stability, diversity, frechet_distance, frozen_share, jitter, kinetic_features
from .rhythm import beat_alignment_report, beat_period, dominant_period, tempo_following


# --------------------------------------------------------------------------------------------------------
# Everything for a set of dances
# --------------------------------------------------------------------------------------------------------


def dance_metrics(
    poses: np.ndarray,
    music_beats: Optional[np.ndarray] = None,
    fps: float = FPS,
    seed: Optional[int] = 0,
) -> dict[str, Any]:
    """The per-dance numbers of :func:`evaluate_dances` for one dance (T, 21, 2) and its music beats (s)."""
    poses = _as_poses(poses)
    row: dict[str, Any] = {
        "frames": int(poses.shape[0]),
        "seconds": poses.shape[0] / fps,
        "dance_period_s": dominant_period(poses, fps),
        "jitter": jitter(poses, fps),
        "frozen_share": frozen_share(poses, fps=fps),
        "bone_cv": bone_length_stability(poses),
    }
    if music_beats is not None:
        report = beat_alignment_report(poses, music_beats, fps=fps, seed=seed)
        row.update(bas_own=report["own"], bas_shifted=report["shifted"], bas_gain=report["gain"],
                   n_music_beats=report["n_music_beats"], n_dance_beats=report["n_dance_beats"])  # fmt: skip
        inside = np.asarray(music_beats, dtype=np.float64)
        inside = inside[(inside >= 0) & (inside <= poses.shape[0] / fps)]
        row["beat_period_s"] = beat_period(inside)
        ok, ratio = tempo_following(row["dance_period_s"], row["beat_period_s"])
        row.update(tempo_ratio=ratio, tempo_ok=ok)
    return row


def _segments(dances: Sequence[np.ndarray], length: int) -> list[np.ndarray]:
    return [window for dance in dances for window in cut_windows(dance, length)]


def evaluate_dances(
    dances: Sequence[np.ndarray],
    music_beats: Optional[Sequence[Optional[np.ndarray]]] = None,
    reference: Optional[Sequence[np.ndarray]] = None,
    fps: float = FPS,
    seed: Optional[int] = 0,
    classifier: Optional[StyleClassifier] = None,
    styles: Optional[Sequence[str]] = None,
    segment_s: float = 10.0,
    progress: Optional[Callable[[int, int], None]] = None,
) -> dict[str, Any]:
    """All the applicable metrics for a set of dances.

    dances: list of (T, 21, 2) poses in model space; music_beats: one beat-time array (s) per dance, or
    None (per dance or for all): then rhythm and tempo are skipped; reference: real dances (T, 21, 2) to
    compare with: FID_k / Div_k on kinetic features of segments of ``segment_s`` seconds (shorter when a
    dance is shorter) cut from both sets (reference clips shorter than a segment are left out), the
    real-vs-real FID_k (the reference clips split in two halves, even / odd clips) and the reference's own
    jitter / frozen share / bone CV; classifier + styles: recognised style per dance and the accuracy.
    ``progress(done, total)`` is called after each dance.

    Returns {"dances": [per-dance dict, ...], "summary": {...}, "reference": {...} (with a reference)}.
    The summary's ``bas_gain`` is mean own / mean shifted (a ratio of means, steadier than a mean of ratios).
    """
    dances = [_as_poses(d)[..., :2] for d in dances]
    if music_beats is None:
        music_beats = [None] * len(dances)
    if len(music_beats) != len(dances):
        raise ValueError(f"{len(dances)} dances but {len(music_beats)} music beat lists")
    rows = []
    for i, (dance, beats) in enumerate(zip(dances, music_beats)):
        rows.append(dance_metrics(dance, beats, fps, seed))
        if progress:
            progress(i + 1, len(dances))

    summary: dict[str, Any] = {"n_dances": len(dances)}
    for key in ("seconds", "jitter", "frozen_share", "bone_cv", "dance_period_s", "bas_own", "bas_shifted", "beat_period_s"):
        values = [r[key] for r in rows if key in r]
        if values:
            summary[key] = _nanmean(values)
    if "bas_own" in summary and "bas_shifted" in summary and summary["bas_shifted"] > 0:
        summary["bas_gain"] = summary["bas_own"] / summary["bas_shifted"]
    tempo = [r["tempo_ok"] for r in rows if "tempo_ok" in r]
    if tempo:
        summary["tempo_ok_share"] = float(np.mean(tempo))

    result: dict[str, Any] = {"dances": rows, "summary": summary}

    if classifier is not None and dances:
        predicted = classifier.predict(dances)
        for row, style in zip(rows, predicted):
            row["predicted_style"] = style
        if styles is not None:
            for row, style in zip(rows, styles):
                row["style"] = style
            summary["style_accuracy"] = classifier.accuracy_per_style(dances, list(styles))

    if reference is not None and len(reference) and dances:
        reference = [_as_poses(r)[..., :2] for r in reference]
        # Both sets are cut into segments of one length (kinetic means are compared like with like).
        length = int(max(fps, min(segment_s * fps, min(len(d) for d in dances))))
        long_enough = [r for r in reference if len(r) >= length] or reference
        ref_segments = _segments(long_enough, length)
        gen_segments = _segments(dances, length)
        ref_feats = np.stack([kinetic_features(s, fps) for s in ref_segments])
        gen_feats = np.stack([kinetic_features(s, fps) for s in gen_segments])
        stats = FeatureStats.of(ref_feats)
        summary["fid_k"] = frechet_distance(gen_feats, ref_feats, stats)
        summary["div_k"] = diversity(gen_feats, stats)
        ref_summary: dict[str, Any] = {
            "n_segments": len(ref_segments),
            "segment_frames": length,
            "div_k": diversity(ref_feats, stats),
            "jitter": _nanmean([jitter(s, fps) for s in ref_segments]),
            "frozen_share": _nanmean([frozen_share(s, fps=fps) for s in ref_segments]),
            "bone_cv": _nanmean([bone_length_stability(s) for s in ref_segments]),
        }
        # Real vs real: the reference split by clip (even / odd clips), so no clip sits on both sides.
        clip_of = np.array([i for i, r in enumerate(long_enough) for _ in _segments([r], length)])
        half = (clip_of % 2 == 0) if len(long_enough) >= 2 else (np.arange(len(ref_segments)) < len(ref_segments) // 2)
        if half.sum() >= 2 and (~half).sum() >= 2:
            ref_summary["fid_k_real_vs_real"] = frechet_distance(ref_feats[~half], ref_feats[half], stats)
        result["reference"] = ref_summary
    return result
