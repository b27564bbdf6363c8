"""Evaluation metrics for generated dances: rhythm, tempo, style and realism.

Every function works on plain numpy arrays, so it can score any dance, real or generated:

- poses: float ``(T, J, 2)`` (J = 21 in the choreo layout) at ``fps`` frames per second, y up, in model
  space (torso ~ 1); NaN joints are tolerated where it makes sense.
- beat times: float ``(B,)`` seconds from frame 0 of the dance.

What is here (and which published recipe each follows):

- Beat alignment score, paper Eq. 6, in Bailando's direction (for every music beat, its nearest dance
  beat), sigma 50 ms; dance beats are local minima of the Gaussian-smoothed mean joint speed (Bailando).
  :func:`beat_alignment_report` scores the same dance against the same music's beats shifted by 1/4..3/4
  of a beat, because BAS alone is weak (a dance with many slow-downs scores well against any music):
  the gain own / shifted is the figure that counts.
- Tempo following: :func:`dominant_period` of the joint-speed signal, :func:`tempo_following`.
- Style consistency / diversity, paper Eq. 7: :func:`fit_pca`, :func:`style_distance`.
- Realism (FID_k and Div_k of Bailando/AIST++): :func:`kinetic_features`, :func:`frechet_distance`,
  :func:`diversity`; plus :func:`bone_length_stability`, :func:`jitter`, :func:`frozen_share`.
- :class:`StyleClassifier`: an independent style classifier (hand-crafted window features + multinomial
  logistic regression), NOT the model's own style learner.
- :func:`evaluate_dances`: all the applicable metrics for a set of dances.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from dataclasses import asdict, dataclass
from typing import Any, Callable, Iterator, Optional, Sequence

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks

from .skeleton import BONES, JOINT_INDEX, MIRROR

FPS = 30

# The 21-joint choreo layout, bone list and left/right mirror map (for the classifier's augmentation):
# choreo.skeleton's own (numpy only, like everything here).
_J = JOINT_INDEX
_MIRROR = MIRROR
_MIDHIP = _J["MidHip"]

# Bailando smooths the motion curve with a Gaussian of sigma 5 frames at 60 fps = 83 ms; we keep the time.
MOTION_SMOOTH_S = 5 / 60
# Bailando's BAS: exp(-d^2 / (2 * 3^2)) with d in frames at 60 fps -> sigma = 3/60 s = 50 ms.
BEAT_SIGMA_S = 3 / 60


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
# Style consistency and diversity (paper Eq. 7)
# --------------------------------------------------------------------------------------------------------


@dataclass
class PCA:
    """A fitted principal component projection."""

    mean: np.ndarray  # (D,) mean of the fitted embeddings
    components: np.ndarray  # (K, D) orthonormal principal axes, by decreasing variance
    explained_variance: np.ndarray  # (K,) variance along each axis

    def transform(self, embeddings: np.ndarray) -> np.ndarray:
        """(N, D) -> (N, K) coordinates in the PCA space."""
        embeddings = np.atleast_2d(np.asarray(embeddings, dtype=np.float64))
        return (embeddings - self.mean) @ self.components.T


def fit_pca(embeddings: np.ndarray, n_components: int = 2) -> PCA:
    """Principal components of style embeddings (N, D), e.g. coach and generated together."""
    embeddings = np.atleast_2d(np.asarray(embeddings, dtype=np.float64))
    n, d = embeddings.shape
    if n < 2:
        raise ValueError("fit_pca needs at least 2 embeddings")
    k = int(min(n_components, d, n))
    mean = embeddings.mean(axis=0)
    _, singular, vt = np.linalg.svd(embeddings - mean, full_matrices=False)
    # Fix the sign of each axis (largest coordinate positive) so fits are reproducible.
    signs = np.sign(vt[np.arange(len(vt)), np.argmax(np.abs(vt), axis=1)])
    vt = vt * signs[:, None]
    return PCA(mean=mean, components=vt[:k], explained_variance=(singular[:k] ** 2) / (n - 1))


def _mean_pairwise_distance(a: np.ndarray, b: np.ndarray, exclude_self: bool) -> float:
    diff = a[:, None, :] - b[None, :, :]
    dist = np.sqrt((diff**2).sum(-1))  # (N, M)
    if exclude_self:
        n = len(a)
        if n < 2:
            return float("nan")
        return float((dist.sum() - np.trace(dist)) / (n * (n - 1)))
    return float(dist.mean())


def style_distance(
    a_embeddings: np.ndarray, b_embeddings: np.ndarray, pca: PCA, same_set: Optional[bool] = None
) -> float:
    """Paper Eq. 7: mean Euclidean distance between every a and every b in the PCA space.

    a = generated, b = coach: style consistency (lower is closer to the coach). a = b = generated: style
    diversity, with the self-pairs (distance 0) excluded. ``same_set`` defaults to "a and b are the same
    array". a (N, D), b (M, D) -> float.
    """
    a_embeddings = np.atleast_2d(np.asarray(a_embeddings, dtype=np.float64))
    b_embeddings = np.atleast_2d(np.asarray(b_embeddings, dtype=np.float64))
    if same_set is None:
        same_set = a_embeddings.shape == b_embeddings.shape and np.array_equal(a_embeddings, b_embeddings)
    return _mean_pairwise_distance(pca.transform(a_embeddings), pca.transform(b_embeddings), same_set)


# --------------------------------------------------------------------------------------------------------
# Realism: kinetic features (FID_k, Div_k) and sanity measures
# --------------------------------------------------------------------------------------------------------


def kinetic_features(poses: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Per joint: mean squared horizontal speed, mean squared vertical speed, mean acceleration norm.

    The 2D form of AIST++/Bailando's kinetic features (FID_k): velocities by central differences
    (units/s), accelerations by second differences (units/s^2). poses (T, J, 2) -> (3 J,) float64, ordered
    joint by joint ``[h0, v0, a0, h1, v1, a1, ...]``. NaN joints are left out of the means.
    """
    poses = _as_poses(poses)[..., :2]
    if poses.shape[0] < 3:
        raise ValueError(f"kinetic_features needs at least 3 frames, got {poses.shape[0]}")
    velocity = (poses[2:] - poses[:-2]) * (fps / 2)  # (T-2, J, 2)
    acceleration = (poses[2:] - 2 * poses[1:-1] + poses[:-2]) * fps**2
    with _quiet_nanmean():
        horizontal = np.nanmean(velocity[..., 0] ** 2, axis=0)
        vertical = np.nanmean(velocity[..., 1] ** 2, axis=0)
        accel = np.nanmean(np.linalg.norm(acceleration, axis=-1), axis=0)
    return np.stack([horizontal, vertical, accel], axis=1).ravel()


@dataclass
class FeatureStats:
    """Mean and spread of a reference (real) feature set, used to z-score every set compared with it."""

    mean: np.ndarray  # (F,)
    std: np.ndarray  # (F,) floored, never 0

    @classmethod
    def of(cls, feats: np.ndarray) -> "FeatureStats":
        feats = np.atleast_2d(np.asarray(feats, dtype=np.float64))
        std = feats.std(axis=0)
        floor = 1e-3 * float(np.median(std)) if np.median(std) > 0 else 1e-12
        return cls(mean=feats.mean(axis=0), std=np.maximum(std, max(floor, 1e-12)))

    @classmethod
    def coerce(cls, stats: Any) -> Optional["FeatureStats"]:
        """None, a FeatureStats or a (mean, std) pair -> FeatureStats (or None)."""
        if stats is None or isinstance(stats, cls):
            return stats
        mean, std = stats
        return cls(mean=np.asarray(mean, dtype=np.float64), std=np.maximum(np.asarray(std, dtype=np.float64), 1e-12))

    def apply(self, feats: np.ndarray) -> np.ndarray:
        return (np.atleast_2d(np.asarray(feats, dtype=np.float64)) - self.mean) / self.std


def _covariance(x: np.ndarray) -> np.ndarray:
    if len(x) < 2:
        return np.zeros((x.shape[1], x.shape[1]))
    return np.atleast_2d(np.cov(x, rowvar=False))


def _trace_sqrt_product(cov_a: np.ndarray, cov_b: np.ndarray) -> float:
    """tr(sqrtm(A B)) for symmetric PSD A, B, as tr(sqrt(sqrt(A) B sqrt(A))): symmetric, so stable."""
    w, v = np.linalg.eigh(cov_a)
    sqrt_a = (v * np.sqrt(np.clip(w, 0, None))) @ v.T
    middle = sqrt_a @ cov_b @ sqrt_a
    eig = np.linalg.eigvalsh((middle + middle.T) / 2)
    return float(np.sqrt(np.clip(eig, 0, None)).sum())


def frechet_distance(
    feats_a: np.ndarray,
    feats_b: np.ndarray,
    ref_stats: Optional[FeatureStats] = None,
    eps: float = 1e-6,
) -> float:
    """Frechet distance between two feature sets (FID_k when fed :func:`kinetic_features`).

    feats_a (N, F) (e.g. generated), feats_b (M, F) (the real set). Both are z-scored with ``ref_stats``
    (a :class:`FeatureStats` or a (mean, std) pair), by default the statistics of ``feats_b`` (as FID_k z-scores with the real set's). Covariances get
    ``eps`` x their mean variance on the diagonal, which keeps small sets (N < F, even N = 1) defined;
    tr(sqrtm(Sa Sb)) is computed as tr(sqrt(sqrt(Sa) Sb sqrt(Sa))), the same value as
    ``scipy.linalg.sqrtm`` on the product but without its complex round-off. Returns >= 0.
    """
    feats_a = np.atleast_2d(np.asarray(feats_a, dtype=np.float64))
    feats_b = np.atleast_2d(np.asarray(feats_b, dtype=np.float64))
    if feats_a.shape[1] != feats_b.shape[1]:
        raise ValueError(f"feature sizes differ: {feats_a.shape[1]} vs {feats_b.shape[1]}")
    stats = FeatureStats.coerce(ref_stats) or FeatureStats.of(feats_b)
    za, zb = stats.apply(feats_a), stats.apply(feats_b)
    mu_a, mu_b = za.mean(axis=0), zb.mean(axis=0)
    cov_a, cov_b = _covariance(za), _covariance(zb)
    f = za.shape[1]
    reg = eps * max(float(np.trace(cov_a) + np.trace(cov_b)) / (2 * f), 1.0) * np.eye(f)
    cov_a, cov_b = cov_a + reg, cov_b + reg
    value = float(np.sum((mu_a - mu_b) ** 2) + np.trace(cov_a) + np.trace(cov_b) - 2 * _trace_sqrt_product(cov_a, cov_b))
    return max(value, 0.0)


def diversity(feats: np.ndarray, ref_stats: Optional[FeatureStats] = None) -> float:
    """Div_k: mean pairwise Euclidean distance among feature vectors (N, F), i < j (NaN when N < 2).

    Pass the real set's ``ref_stats`` to measure it in the same z-scored space as :func:`frechet_distance`.
    """
    feats = np.atleast_2d(np.asarray(feats, dtype=np.float64))
    if ref_stats is not None:
        feats = FeatureStats.coerce(ref_stats).apply(feats)
    return _mean_pairwise_distance(feats, feats, exclude_self=True)


def bone_length_stability(poses: np.ndarray, bones: Sequence[tuple[int, int]] = BONES) -> float:
    """Mean over bones of the coefficient of variation (std / mean) of the 2D bone length over time.

    0 for rigid bones seen without foreshortening; real 2D projections of 3D dances have some (turns, leaning).
    Bones of (near) zero mean length, such as joints filled in from a neighbour, are skipped.
    poses (T, 21, 2) -> float (NaN if no bone qualifies).
    """
    poses = _as_poses(poses)
    lengths = np.stack([np.linalg.norm(poses[:, c] - poses[:, p], axis=-1) for p, c in bones], axis=1)  # (T, B)
    with _quiet_nanmean():
        mean, std = np.nanmean(lengths, axis=0), np.nanstd(lengths, axis=0)
    typical = np.nanmedian(mean) if np.isfinite(mean).any() else 0.0
    cvs = (std / mean)[np.isfinite(mean) & (mean > 1e-3 * typical) & (mean > 0)]
    return float(np.mean(cvs)) if len(cvs) else float("nan")


def jitter(poses: np.ndarray, fps: float = FPS) -> float:
    """Mean jerk magnitude (third time difference) over joints and frames, units/s^3: (T, J, 2) -> float.

    Jitter (frame-to-frame shaking) shows up as jerk far above that of real dances at the same frame rate.
    """
    poses = _as_poses(poses)
    if poses.shape[0] < 4:
        return float("nan")
    jerk = np.linalg.norm(np.diff(poses, n=3, axis=0), axis=-1) * fps**3
    with _quiet_nanmean():
        return float(np.nanmean(jerk))


def frozen_share(poses: np.ndarray, threshold: float = 0.05, fps: float = FPS) -> float:
    """Share of frame steps whose mean joint speed is below ``threshold`` (units/s; torso/s in model space).

    Real dances are almost never that still (see the reference row of :func:`evaluate_dances`).
    poses (T, J, 2) -> float in [0, 1].
    """
    curve = mean_joint_speed(poses, fps)
    if len(curve) == 0:
        return float("nan")
    return float(np.mean(curve < threshold))


# --------------------------------------------------------------------------------------------------------
# An independent style classifier
# --------------------------------------------------------------------------------------------------------

_LIMB_GROUPS = (
    ("head", ("Nose", "REar", "LEar")),
    ("right arm", ("RElbow", "RWrist", "RHand")),
    ("left arm", ("LElbow", "LWrist", "LHand")),
    ("right leg", ("RKnee", "RAnkle", "RToe")),
    ("left leg", ("LKnee", "LAnkle", "LToe")),
    ("trunk", ("Neck", "MidHip", "RShoulder", "LShoulder", "RHip", "LHip")),
)
_SPEED_BANDS_HZ = ((0.2, 0.7), (0.7, 1.5), (1.5, 3.0), (3.0, 6.0), (6.0, 15.0))


def _clean_window(poses: np.ndarray) -> np.ndarray:
    """NaN joints filled by interpolation over time (a joint missing throughout: copy of the MidHip)."""
    poses = np.array(poses, dtype=np.float64)[..., :2]
    for j in range(poses.shape[1]):
        for c in range(2):
            if not np.isfinite(poses[:, j, c]).all():
                if np.isfinite(poses[:, j, c]).any():
                    poses[:, j, c] = _fill_nan_1d(poses[:, j, c])
                else:
                    poses[:, j, c] = np.nan
    missing = ~np.isfinite(poses)
    if missing.any():
        hip = np.nan_to_num(poses[:, _MIDHIP : _MIDHIP + 1].repeat(poses.shape[1], axis=1))
        poses[missing] = hip[missing]
    return poses


def window_features(poses: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Hand-crafted style features of one window: (T, 21, 2) -> (F,) float64.

    Pose statistics (joint positions relative to the hip: mean and spread), joint speed (log mean, log
    spread) and acceleration (log mean), the spectrum of each limb group's speed in five bands
    (0.2-0.7-1.5-3-6-15 Hz, as shares of its energy), bone-direction statistics (circular mean and spread,
    angular speed), and a few global numbers (overall speed, vertical/horizontal balance, stillness).
    """
    poses = _clean_window(poses)
    t, j, _ = poses.shape
    if j != 21:
        raise ValueError(f"window_features expects the 21-joint layout, got {j} joints")
    if t < 8:
        raise ValueError(f"window too short for style features: {t} frames")
    relative = poses - poses[:, _MIDHIP : _MIDHIP + 1]
    feats = [relative.mean(axis=0).ravel(), relative.std(axis=0).ravel()]

    velocity = np.diff(poses, axis=0) * fps  # (T-1, J, 2)
    speed = np.linalg.norm(velocity, axis=-1)  # (T-1, J)
    accel = np.linalg.norm(np.diff(poses, n=2, axis=0), axis=-1) * fps**2
    feats += [np.log1p(speed.mean(axis=0)), np.log1p(speed.std(axis=0)), np.log1p(accel.mean(axis=0) / 10)]

    freqs = np.fft.rfftfreq(speed.shape[0], 1.0 / fps)
    for _, names in _LIMB_GROUPS:
        group_speed = speed[:, [_J[n] for n in names]].mean(axis=1)
        power = np.abs(np.fft.rfft(group_speed - group_speed.mean())) ** 2
        total = power[freqs >= _SPEED_BANDS_HZ[0][0]].sum() + 1e-12
        feats.append(np.array([power[(freqs >= lo) & (freqs < hi)].sum() / total for lo, hi in _SPEED_BANDS_HZ]))

    vectors = np.stack([poses[:, c] - poses[:, p] for p, c in BONES], axis=1)  # (T, B, 2)
    angles = np.arctan2(vectors[..., 1], vectors[..., 0])
    mean_cos, mean_sin = np.cos(angles).mean(axis=0), np.sin(angles).mean(axis=0)
    resultant = np.sqrt(mean_cos**2 + mean_sin**2)
    angular_speed = np.abs(np.angle(np.exp(1j * np.diff(angles, axis=0)))) * fps
    feats += [mean_cos, mean_sin, np.sqrt(np.clip(-2 * np.log(np.clip(resultant, 1e-6, 1)), 0, None)),
              np.log1p(angular_speed.mean(axis=0))]  # fmt: skip

    mean_speed = speed.mean(axis=1)
    vertical = np.abs(velocity[..., 1]).mean()
    horizontal = np.abs(velocity[..., 0]).mean()
    feats.append(
        np.array([
            np.log1p(mean_speed.mean()),
            np.log1p(mean_speed.std()),
            np.log((vertical + 1e-6) / (horizontal + 1e-6)),
            float(np.mean(mean_speed < 0.1 * (np.median(mean_speed) + 1e-9))),
            np.log1p(np.abs(np.diff(poses[:, _MIDHIP, 1])).mean() * fps),  # hip bounce
        ])
    )  # fmt: skip
    return np.concatenate(feats)


def mirror_poses(poses: np.ndarray) -> np.ndarray:
    """The dance seen in a mirror: x negated and left/right joints swapped. (T, 21, 2) -> (T, 21, 2)."""
    mirrored = np.array(poses, dtype=np.float64)[:, list(_MIRROR)]
    mirrored[..., 0] = -mirrored[..., 0]
    return mirrored


def split_windows(poses: np.ndarray, window_s: float = 4.0, hop_s: Optional[float] = None, fps: float = FPS) -> list[np.ndarray]:
    """Cut a dance (T, J, 2) into windows of ``window_s`` seconds every ``hop_s`` (default: no overlap).

    A dance shorter than one window gives itself as the only window.
    """
    return _cut(poses, int(round(window_s * fps)), int(round((hop_s or window_s) * fps)))


def _cut(poses: np.ndarray, size: int, hop: int) -> list[np.ndarray]:
    """Windows of ``size`` frames every ``hop`` frames; a dance of at most ``size`` frames is its only window."""
    if len(poses) <= size:
        return [np.asarray(poses)]
    return [np.asarray(poses[s : s + size]) for s in range(0, len(poses) - size + 1, hop)]


@dataclass
class ClassifierConfig:
    """Settings of :class:`StyleClassifier` (stored in its ``to_dict``)."""

    window_s: float = 4.0  # window length the classifier sees; longer dances are scored window by window
    fps: float = FPS  # frame rate of the poses
    weight_decay: float = 1e-2  # L2 penalty on the logistic-regression weights (features are z-scored)
    max_iter: int = 300  # L-BFGS iterations
    mirror: bool = True  # also train on mirrored windows: a style does not depend on the dancer's side


class StyleClassifier:
    """An independent style classifier: hand-crafted window features + multinomial logistic regression.

    Independent of the model's style learner (different inputs, features and training), so it can judge
    whether generated dances are recognisably in their style. Fit on real windows of a fixed length
    (default 4 s, see :func:`split_windows`); a longer dance is classified by averaging the log
    probabilities of its windows. Classes are weighted inversely to their counts, so a style with many
    clips does not swallow the others.
    """

    FORMAT = "choreo-style-classifier"
    VERSION = 1

    def __init__(self, config: Optional[ClassifierConfig] = None):
        self.config = config or ClassifierConfig()
        self.styles: list[str] = []
        self.feature_mean: Optional[np.ndarray] = None  # (F,)
        self.feature_std: Optional[np.ndarray] = None  # (F,)
        self.weights: Optional[np.ndarray] = None  # (F, C)
        self.bias: Optional[np.ndarray] = None  # (C,)

    # --- features -------------------------------------------------------------------------------------
    def _features(self, windows: Sequence[np.ndarray]) -> np.ndarray:
        return np.stack([window_features(w, self.config.fps) for w in windows])

    def _dance_features(self, dance: np.ndarray) -> np.ndarray:
        """(n_windows, F) for one dance of any length."""
        return self._features(split_windows(dance, self.config.window_s, fps=self.config.fps))

    # --- training -------------------------------------------------------------------------------------
    def fit(self, windows: Sequence[np.ndarray], labels: Sequence[str], seed: int = 0) -> "StyleClassifier":
        """Train on windows (each (T, 21, 2), ideally ``window_s`` long) with one style label each."""
        import torch

        if len(windows) != len(labels):
            raise ValueError(f"{len(windows)} windows but {len(labels)} labels")
        self.styles = sorted(set(labels))
        if len(self.styles) < 2:
            raise ValueError("a style classifier needs at least two styles")
        index = {s: i for i, s in enumerate(self.styles)}
        y = np.array([index[s] for s in labels])
        x = self._features(windows)
        if self.config.mirror:
            x = np.concatenate([x, self._features([mirror_poses(w) for w in windows])])
            y = np.concatenate([y, y])
        self.feature_mean = x.mean(axis=0)
        self.feature_std = np.maximum(x.std(axis=0), 1e-6)
        z = (x - self.feature_mean) / self.feature_std

        torch.manual_seed(seed)
        counts = np.bincount(y, minlength=len(self.styles)).astype(np.float64)
        class_weight = torch.tensor(len(y) / (len(self.styles) * np.maximum(counts, 1)), dtype=torch.float64)
        zt = torch.tensor(z, dtype=torch.float64)
        yt = torch.tensor(y, dtype=torch.long)
        weights = torch.zeros(z.shape[1], len(self.styles), dtype=torch.float64, requires_grad=True)
        bias = torch.zeros(len(self.styles), dtype=torch.float64, requires_grad=True)
        optimizer = torch.optim.LBFGS([weights, bias], max_iter=self.config.max_iter, line_search_fn="strong_wolfe")

        def closure():
            optimizer.zero_grad()
            logits = zt @ weights + bias
            loss = torch.nn.functional.cross_entropy(logits, yt, weight=class_weight)
            loss = loss + self.config.weight_decay * (weights**2).sum()
            loss.backward()
            return loss

        optimizer.step(closure)
        self.weights = weights.detach().numpy().copy()
        self.bias = bias.detach().numpy().copy()
        return self

    # --- inference ------------------------------------------------------------------------------------
    def _check_fitted(self) -> None:
        if self.weights is None:
            raise ValueError("the style classifier is not fitted")

    def _log_proba(self, feats: np.ndarray) -> np.ndarray:
        logits = ((feats - self.feature_mean) / self.feature_std) @ self.weights + self.bias
        logits = logits - logits.max(axis=1, keepdims=True)
        return logits - np.log(np.exp(logits).sum(axis=1, keepdims=True))

    def predict_proba(self, dances: Sequence[np.ndarray]) -> np.ndarray:
        """Style probabilities (N, C), columns in ``self.styles`` order; a dance longer than a window gets
        the normalised mean of its windows' log probabilities."""
        self._check_fitted()
        rows = []
        for dance in dances:
            mean_log = self._log_proba(self._dance_features(dance)).mean(axis=0)
            p = np.exp(mean_log - mean_log.max())
            rows.append(p / p.sum())
        return np.stack(rows) if rows else np.zeros((0, len(self.styles)))

    def predict(self, dances: Sequence[np.ndarray]) -> list[str]:
        """The most likely style of each dance or window."""
        proba = self.predict_proba(dances)
        return [self.styles[i] for i in np.argmax(proba, axis=1)]

    def accuracy_per_style(self, dances: Sequence[np.ndarray], labels: Sequence[str]) -> dict[str, float]:
        """Share of dances recognised as their label, per style, plus ``"overall"`` (all dances) and
        ``"balanced"`` (mean of the per-style accuracies). Styles the classifier does not know count as misses."""
        predictions = self.predict(dances)
        result: dict[str, float] = {}
        for style in sorted(set(labels)):
            hits = [p == style for p, lab in zip(predictions, labels) if lab == style]
            result[style] = float(np.mean(hits))
        per_style = list(result.values())
        result["overall"] = float(np.mean([p == lab for p, lab in zip(predictions, labels)])) if labels else float("nan")
        result["balanced"] = float(np.mean(per_style)) if per_style else float("nan")
        return result

    # --- persistence ----------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict (plain lists of floats) that :meth:`from_dict` turns back into the classifier."""
        self._check_fitted()
        return {
            "format": self.FORMAT,
            "version": self.VERSION,
            "config": asdict(self.config),
            "styles": list(self.styles),
            "feature_mean": self.feature_mean.tolist(),
            "feature_std": self.feature_std.tolist(),
            "weights": self.weights.tolist(),
            "bias": self.bias.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "StyleClassifier":
        if not isinstance(data, dict) or data.get("format") != cls.FORMAT:
            raise ValueError("not a choreo style classifier")
        if data.get("version") != cls.VERSION:
            raise ValueError(f"style classifier format version {data.get('version')} (this choreo reads {cls.VERSION})")
        clf = cls(ClassifierConfig(**data["config"]))
        clf.styles = list(data["styles"])
        clf.feature_mean = np.asarray(data["feature_mean"], dtype=np.float64)
        clf.feature_std = np.asarray(data["feature_std"], dtype=np.float64)
        clf.weights = np.asarray(data["weights"], dtype=np.float64)
        clf.bias = np.asarray(data["bias"], dtype=np.float64)
        if clf.weights.shape != (len(clf.feature_mean), len(clf.styles)):
            raise ValueError("style classifier weights do not match its features and styles")
        return clf


# --------------------------------------------------------------------------------------------------------
# Everything for a set of dances
# --------------------------------------------------------------------------------------------------------


def _nanmean(values: Sequence[float]) -> float:
    values = np.asarray([v for v in values if v is not None], dtype=np.float64)
    return float(np.nanmean(values)) if np.isfinite(values).any() else float("nan")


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
    return [window for dance in dances for window in _cut(dance, length, length)]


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
