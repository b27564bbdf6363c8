"""Realism and style distance: paper Eq. 7 in a PCA space, kinetic features (FID_k, Div_k), sanity measures."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Sequence

import numpy as np

from ..constants import FPS
from ..skeleton import BONES
from .motion import _as_poses, _mean_pairwise_distance, _quiet_nanmean, mean_joint_speed


# --------------------------------------------------------------------------------------------------------
# Style consistency and diversity (paper Eq. 7)
# --------------------------------------------------------------------------------------------------------


@dataclass
class PCA:
    """A fitted principal component projection."""

    mean: np.ndarray  # (D,) mean of the fitted embeddings
    components: np.ndarray  # (K, D) orthonormal principal axes, by decreasing variance
    explained_variance: np.ndarray  # (K,) variance along each axis
    total_variance: float = float("nan")  # variance of the fitted embeddings over all D axes

    @property
    def explained_variance_ratio(self) -> np.ndarray:
        """(K,) share of the total variance along each axis (NaN when the total is unknown or 0)."""
        total = self.total_variance
        return self.explained_variance / total if np.isfinite(total) and total > 0 else np.full(len(self.explained_variance), np.nan)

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
    variance = singular**2 / (n - 1)
    return PCA(mean=mean, components=vt[:k], explained_variance=variance[:k], total_variance=float(variance.sum()))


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
