"""Rhythm: beat alignment (paper Eq. 6) with its shifted-beat control, tempo following, the beat-folded speed."""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..constants import FPS
from .motion import _as_poses, _parabolic_offset, _quiet_nanmean, joint_speeds, mean_joint_speed, motion_beats

# Bailando's BAS: exp(-d^2 / (2 * 3^2)) with d in frames at 60 fps -> sigma = 3/60 s = 50 ms.
BEAT_SIGMA_S = 3 / 60


# --------------------------------------------------------------------------------------------------------
# Beat alignment (paper Eq. 6)
# --------------------------------------------------------------------------------------------------------


def _nearest_distance(queries: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """For each query time, the distance to the nearest target time: (Q,), (K,) -> (Q,)."""
    targets = np.sort(targets)
    pos = np.searchsorted(targets, queries)
    left = targets[np.clip(pos - 1, 0, len(targets) - 1)]
    right = targets[np.clip(pos, 0, len(targets) - 1)]
    return np.minimum(np.abs(queries - left), np.abs(queries - right))


def beat_alignment(
    music_beats: np.ndarray,
    dance_beats: np.ndarray,
    sigma: float = BEAT_SIGMA_S,
    direction: str = "music_to_dance",
) -> float:
    """Beat alignment score, paper Eq. 6: mean over beats of exp(-d^2 / (2 sigma^2)).

    ``direction="music_to_dance"`` (the paper's and Bailando's): for every music beat, d = the distance to
    its nearest dance beat. ``"dance_to_music"`` is FACT's variant (every dance beat to its nearest music
    beat); the two give different numbers. ``sigma`` in seconds (50 ms = Bailando's 3 frames at 60 fps).
    Times in seconds; crop the music beats to the dance's span before calling (see
    :func:`beat_alignment_report`). Returns NaN when there is no query beat, 0 when there is no target.
    """
    music_beats = np.asarray(music_beats, dtype=np.float64).ravel()
    dance_beats = np.asarray(dance_beats, dtype=np.float64).ravel()
    if direction == "music_to_dance":
        queries, targets = music_beats, dance_beats
    elif direction == "dance_to_music":
        queries, targets = dance_beats, music_beats
    else:
        raise ValueError(f"direction must be 'music_to_dance' or 'dance_to_music', got {direction!r}")
    if len(queries) == 0:
        return float("nan")
    if len(targets) == 0:
        return 0.0
    d = _nearest_distance(queries, targets)
    return float(np.mean(np.exp(-(d**2) / (2 * sigma**2))))


def beat_f_measure(estimated, reference, tolerance: float = 0.07) -> float:
    """mir_eval's beat F-measure: each reference beat matched at most once, within ``tolerance`` s."""
    estimated, reference = np.sort(np.asarray(estimated, np.float64)), np.sort(np.asarray(reference, np.float64))
    if len(estimated) == 0 or len(reference) == 0:
        return 0.0
    used, hits = np.zeros(len(reference), dtype=bool), 0
    for t in estimated:
        d = np.where(used, np.inf, np.abs(reference - t))
        j = int(np.argmin(d))
        if d[j] <= tolerance:
            used[j], hits = True, hits + 1
    return 0.0 if hits == 0 else 2.0 * hits / (len(estimated) + len(reference))


def local_beat_periods(beat_times: np.ndarray) -> np.ndarray:
    """Period (s) at each beat: the interval to the next beat (the previous one for the last): (B,) -> (B,)."""
    beat_times = np.asarray(beat_times, dtype=np.float64)
    if len(beat_times) < 2:
        return np.full(len(beat_times), np.nan)
    intervals = np.diff(beat_times)
    return np.append(intervals, intervals[-1])


def shift_beats(beat_times: np.ndarray, fraction: float) -> np.ndarray:
    """Each beat moved later by ``fraction`` of its local beat period: (B,) -> (B,) seconds."""
    beat_times = np.asarray(beat_times, dtype=np.float64)
    return beat_times + fraction * local_beat_periods(beat_times)


def beat_alignment_report(
    poses: np.ndarray,
    music_beats: np.ndarray,
    fps: float = FPS,
    sigma: float = BEAT_SIGMA_S,
    direction: str = "music_to_dance",
    n_shifts: int = 8,
    seed: Optional[int] = 0,
    dance_beats: Optional[np.ndarray] = None,
) -> dict[str, float]:
    """BAS of a dance on its own music, beside the control: the same music's beats shifted off the beat.

    The control averages BAS over ``n_shifts`` shifts of 1/4..3/4 of the local beat period (stratified:
    one random fraction in each of ``n_shifts`` equal parts of [0.25, 0.75], from ``seed``). Only music
    beats inside the dance's span [0, T/fps] count, for the own and the shifted beats alike.

    poses (T, J, 2|3), music_beats (B,) seconds -> dict with ``own``, ``shifted``, ``gain`` = own / shifted
    (NaN when undefined), ``n_music_beats``, ``n_dance_beats``.
    """
    poses = _as_poses(poses)
    duration = poses.shape[0] / fps
    music_beats = np.sort(np.asarray(music_beats, dtype=np.float64).ravel())
    if dance_beats is None:
        dance_beats = motion_beats(poses, fps)

    def crop(beats: np.ndarray) -> np.ndarray:
        return beats[(beats >= 0) & (beats <= duration)]

    own = beat_alignment(crop(music_beats), dance_beats, sigma, direction)
    rng = np.random.default_rng(seed)
    fractions = 0.25 + 0.5 * (np.arange(n_shifts) + rng.random(n_shifts)) / n_shifts
    shifted_scores = [beat_alignment(crop(shift_beats(music_beats, f)), dance_beats, sigma, direction) for f in fractions]
    shifted = float(np.nanmean(shifted_scores)) if np.isfinite(shifted_scores).any() else float("nan")
    gain = own / shifted if np.isfinite(own) and np.isfinite(shifted) and shifted > 0 else float("nan")
    return {
        "own": own,
        "shifted": shifted,
        "gain": float(gain),
        "n_music_beats": int(len(crop(music_beats))),
        "n_dance_beats": int(len(dance_beats)),
    }


# --------------------------------------------------------------------------------------------------------
# Tempo following
# --------------------------------------------------------------------------------------------------------

# Dance period / beat period ratios accepted as following the music: half-time, on the beat, double-time.
TEMPO_MULTIPLES = (0.5, 1.0, 2.0)


def dominant_period(poses: np.ndarray, fps: float = FPS, min_bpm: float = 40, max_bpm: float = 240) -> float:
    """The dominant period (s) of the dance's joint-speed signal, between 60/max_bpm and 60/min_bpm.

    The autocorrelation of each joint's speed (mean removed) is summed over joints, so joints moving at
    different phases reinforce instead of cancelling; the highest autocorrelation peak in the lag range
    wins, refined to sub-frame precision. Note this is the period of the slow-downs: a limb swinging back
    and forth with period 2P slows down twice per swing and gives P.
    poses (T, J, 2|3) -> seconds; NaN for a frozen dance or one too short for the range (< 2 periods).
    """
    speeds = joint_speeds(poses, fps)  # (T-1, J)
    speeds = np.where(np.isfinite(speeds), speeds, np.nan)
    with _quiet_nanmean():
        speeds = speeds - np.nanmean(speeds, axis=0, keepdims=True)
    speeds = np.nan_to_num(speeds)
    n = speeds.shape[0]
    min_lag = max(2, int(math.floor(60.0 / max_bpm * fps)))
    max_lag = min(int(math.ceil(60.0 / min_bpm * fps)), n // 2)
    if n < 8 or max_lag <= min_lag:
        return float("nan")
    size = 1 << int(math.ceil(math.log2(2 * n)))
    spectrum = np.fft.rfft(speeds, size, axis=0)
    autocorr = np.fft.irfft(np.abs(spectrum) ** 2, size, axis=0)[:n].sum(axis=1)  # biased, (n,)
    if autocorr[0] <= 1e-12:
        return float("nan")
    autocorr = autocorr / autocorr[0]
    lags = np.arange(min_lag, max_lag + 1)
    is_peak = (autocorr[lags] >= autocorr[lags - 1]) & (autocorr[lags] > autocorr[np.minimum(lags + 1, n - 1)])
    peaks = lags[is_peak]
    if len(peaks) == 0:
        return float("nan")
    best = peaks[np.argmax(autocorr[peaks])]
    if autocorr[best] <= 0:
        return float("nan")
    offset = _parabolic_offset(autocorr[best - 1], autocorr[best], autocorr[best + 1])
    return float((best + offset) / fps)


def tempo_following(
    dance_period: float,
    beat_period: float,
    multiples: Sequence[float] = TEMPO_MULTIPLES,
    tolerance: float = 0.08,
) -> tuple[bool, float]:
    """Does the dance's period follow the music's beat period (or a simple multiple of it)?

    ratio = dance_period / beat_period; accepted when ratio is within ``tolerance`` (relative) of one of
    ``multiples`` (default half-time, on the beat, double-time: 0.5, 1, 2; add 1/3, 3 for music in 3/4).
    With the defaults a ratio drawn at random (log-uniform) between 1/4 and 4 passes ~17 % of the time.
    Returns (ok, ratio); (False, NaN) when either period is undefined.
    """
    if not (np.isfinite(dance_period) and np.isfinite(beat_period)) or beat_period <= 0 or dance_period <= 0:
        return False, float("nan")
    ratio = float(dance_period / beat_period)
    ok = any(abs(ratio / m - 1.0) <= tolerance for m in multiples)
    return bool(ok), ratio


def beat_period(beat_times: np.ndarray) -> float:
    """The music's beat period (s): the median inter-beat interval; NaN with fewer than 2 beats."""
    beat_times = np.sort(np.asarray(beat_times, dtype=np.float64).ravel())
    if len(beat_times) < 2:
        return float("nan")
    return float(np.median(np.diff(beat_times)))


# --------------------------------------------------------------------------------------------------------
# The joint speed folded on the beat grid
# --------------------------------------------------------------------------------------------------------

SWING_BINS = 12  # beat-phase bins of the folded speed


def beat_phase(times: np.ndarray, beat_times: np.ndarray) -> np.ndarray:
    """Phase in [0, 1) of each time on the beat grid as given (linear between consecutive beats).

    times (N,) s, beat_times (B,) s (sorted here) -> (N,); NaN before the first beat, from the last beat
    on, and everywhere when there are fewer than 2 beats. No grid regularisation: the song's own beats.
    """
    times = np.asarray(times, dtype=np.float64).ravel()
    beats = np.sort(np.asarray(beat_times, dtype=np.float64).ravel())
    beats = beats[np.isfinite(beats)]
    phase = np.full(len(times), np.nan)
    if len(beats) < 2:
        return phase
    index = np.searchsorted(beats, times, side="right") - 1
    ok = (index >= 0) & (index < len(beats) - 1)
    k = index[ok]
    width = beats[k + 1] - beats[k]
    good = width > 0
    values = np.full(len(k), np.nan)
    values[good] = (times[ok][good] - beats[k][good]) / width[good]
    phase[ok] = values
    return phase


def folded_speed(poses: np.ndarray, beat_times: np.ndarray, fps: float = FPS, bins: int = SWING_BINS) -> np.ndarray:
    """The mean joint speed folded on the song's beat grid: its mean in each of ``bins`` beat-phase bins.

    Speed sample i (between frames i and i+1, time (i + 0.5) / fps, :func:`mean_joint_speed`, no smoothing)
    goes to bin floor(phase * bins) of :func:`beat_phase`; samples outside the grid are left out.
    poses (T, J, 2), beat_times (B,) s from frame 0 -> (bins,) units/s; NaN for a bin with no sample.
    """
    curve = mean_joint_speed(poses, fps)
    phase = beat_phase((np.arange(len(curve)) + 0.5) / fps, beat_times)
    inside = np.isfinite(phase)
    which = np.minimum((phase[inside] * bins).astype(int), bins - 1)
    sums = np.bincount(which, weights=curve[inside], minlength=bins)
    counts = np.bincount(which, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def speed_swing(poses: np.ndarray, beat_times: np.ndarray, fps: float = FPS, bins: int = SWING_BINS) -> float:
    """Beat-folded speed swing: (max - min) / mean of :func:`folded_speed` over its ``bins`` phase bins.

    0 = every beat phase equally fast (no pulse); a dance that stops dead on every beat and moves
    between beats gives a large swing (a speed of |sin(pi phase)| gives 1.35 with 12 bins). Real dances with known
    sync swing ~0.2-0.4. NaN when a bin is empty (fewer than ~2 beats in the dance) or the dance is still.
    """
    folded = folded_speed(poses, beat_times, fps, bins)
    mean = float(np.mean(folded)) if np.isfinite(folded).all() else float("nan")
    if not np.isfinite(mean) or mean <= 1e-9:
        return float("nan")
    return float((folded.max() - folded.min()) / mean)
