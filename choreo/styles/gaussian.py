"""A dance style as a Gaussian over the style learner's attention weights: the log-ratio map, fitting
(covariance shrinkage), sampling, distances and mixing.

Why a Gaussian in log-ratio space, not on the weights themselves
-----------------------------------------------------------------
Each head's row lives on the probability simplex (positive, sums to 1). A Gaussian fitted directly on
the weights puts mass outside it: negative weights and rows that do not sum to 1, often for small
weights, which are exactly the ones a peaked attention has most of. Clipping and renormalising such
samples piles mass on the simplex's faces and shifts the mean, so the samples are no longer the fitted
style. Instead every head's ``P`` weights are mapped to ``P - 1`` unconstrained coordinates with the
isometric log-ratio transform (ILR, an orthonormal Helmert basis of the centred log-ratios), the
coordinates of all heads are concatenated (``K = H * (P - 1)``, 36 for 4 x 10) and the Gaussian is fitted
there, with a full covariance so correlations across heads are kept. Any point of that space maps back
through a softmax to a valid row, so every sample is valid attention weights by construction: the
distribution is a logistic normal, the natural Gaussian of the simplex. ILR rather than ALR because ILR
is an isometry of the centred log-ratios: no prototype is singled out as the reference, so the
isotropic shrinkage target below treats all prototypes alike, whatever their order.

Weights are clamped to at least ``WEIGHT_FLOOR`` (1e-6) before the log, so an (almost) zero weight
gives a large but finite coordinate (log 1e-6 ~ -13.8) instead of -inf; that changes a weight by at
most 1e-6.

Few windows
-----------
The covariance is shrunk towards a scaled identity with the Oracle Approximating Shrinkage intensity
(Chen et al. 2010, the refinement of Ledoit-Wolf for Gaussian data, which unlike plain Ledoit-Wolf
still shrinks strongly when there are only 2 or 3 windows), and its eigenvalues are floored, so 1 or 2
windows, or identical windows, still give a valid positive-definite covariance.

numpy only; the model is never imported here (pass its attention weights and embeddings in).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ..errors import StyleError
from ..io_utils import save_json

STYLE_FORMAT_VERSION = 1  # of the style files (.store); bump when the layout changes; older files are refused
LOG_RATIO = "ilr-helmert"  # which log-ratio transform the mean/cov live in (stored in the file)
WEIGHT_FLOOR = 1e-6  # attention weights are clamped to >= this before the log
SIMPLEX_TOLERANCE = 1e-3  # |row sum - 1| allowed in input attention weights (float32 softmax, fp16, ...)
DEFAULT_MIN_VARIANCE = 1e-4  # absolute floor on the covariance eigenvalues (log-ratio units; std 1%)
RELATIVE_FLOOR = 1e-3  # eigenvalue floor relative to the mean variance: caps the condition number


# ----------------------------------------------------------------------------------------------------
# The log-ratio map
# ----------------------------------------------------------------------------------------------------


def helmert_basis(prototypes: int) -> np.ndarray:
    """Orthonormal basis ``(P, P-1)`` of the plane orthogonal to the all-ones vector (ILR contrasts)."""
    basis = np.zeros((prototypes, prototypes - 1))
    for j in range(1, prototypes):
        basis[:j, j - 1] = 1.0 / j
        basis[j, j - 1] = -1.0
        basis[:, j - 1] *= math.sqrt(j / (j + 1.0))
    return basis


def to_log_ratio(attention: np.ndarray) -> np.ndarray:
    """Attention weights ``(N, H, P)`` (rows on the simplex) -> ILR coordinates ``(N, H*(P-1))``.

    Weights are clamped to ``WEIGHT_FLOOR`` before the log; rows need not be exactly normalised
    (log-ratios ignore a common scale).
    """
    attention = np.asarray(attention, dtype=np.float64)
    n, heads, prototypes = attention.shape
    logs = np.log(np.maximum(attention, WEIGHT_FLOOR))
    centred = logs - logs.mean(axis=-1, keepdims=True)  # (N, H, P) centred log-ratios
    coords = centred @ helmert_basis(prototypes)  # (N, H, P-1)
    return coords.reshape(n, heads * (prototypes - 1))


def from_log_ratio(coords: np.ndarray, heads: int, prototypes: int) -> np.ndarray:
    """ILR coordinates ``(N, H*(P-1))`` -> attention weights ``(N, H, P)``, each row on the simplex."""
    coords = np.asarray(coords, dtype=np.float64)
    n = coords.shape[0]
    centred = coords.reshape(n, heads, prototypes - 1) @ helmert_basis(prototypes).T  # (N, H, P)
    centred = centred - centred.max(axis=-1, keepdims=True)  # stable softmax
    weights = np.exp(centred)
    return weights / weights.sum(axis=-1, keepdims=True)


# ----------------------------------------------------------------------------------------------------
# The style
# ----------------------------------------------------------------------------------------------------


@dataclass(eq=False)
class Style:
    """A dance style: a Gaussian over attention weights in ILR space, bound to one model."""

    name: str  # the style's name (e.g. "popping")
    mean: np.ndarray  # (K,) Gaussian mean in ILR space, K = heads * (prototypes - 1)
    cov: np.ndarray  # (K, K) positive-definite covariance in ILR space
    heads: int  # H, attention heads of the style learner
    prototypes: int  # P, codebook size
    mean_attention: np.ndarray  # (H, P) arithmetic mean of the fitted windows' attention weights
    mean_embedding: np.ndarray | None  # (D,) mean style embedding of the fitted windows, if given
    n_windows: int  # number of coach windows fitted (for a mix: the sum over its parts)
    clips: list[dict] = field(default_factory=list)  # [{"name": str, "sha256": str}] of the coach clips
    model_fingerprint: str = ""  # fingerprint of the model whose attention weights these are
    description: str = ""  # one line for `choreo styles`
    fit_info: dict = field(default_factory=dict)  # how it was made (shrinkage used, floors, mix parts)
    format_version: int = STYLE_FORMAT_VERSION  # file layout version
    moves: list[dict] = field(default_factory=list)  # the clips' own motion, for families that dance real moves

    @property
    def dim(self) -> int:
        """K, the dimension of the log-ratio space."""
        return self.heads * (self.prototypes - 1)

    # -- sampling ------------------------------------------------------------------------------------

    def sample(self, n: int, rng: np.random.Generator | int | None, spread: float = 1.0) -> np.ndarray:
        """Draw ``n`` attention weights ``(n, H, P)`` float64, every row strictly positive, summing to 1.

        ``spread`` scales the standard deviation: 0 gives ``mean_weights()`` n times, 1 the fitted
        spread, 2 twice as adventurous. ``rng`` is a ``np.random.Generator`` (or a seed for one); the
        same generator state gives the same samples.
        """
        if not isinstance(n, (int, np.integer)) or n < 0:
            raise StyleError(f"style '{self.name}': the number of samples must be a whole number >= 0, got {n!r}")
        spread = float(spread)
        if not math.isfinite(spread) or spread < 0:
            raise StyleError(f"style '{self.name}': spread must be a finite number >= 0, got {spread}")
        if not isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(rng)
        noise = rng.standard_normal((int(n), self.dim))  # (n, K)
        chol = np.linalg.cholesky(self.cov)  # (K, K) lower
        coords = self.mean + spread * noise @ chol.T  # (n, K)
        return from_log_ratio(coords, self.heads, self.prototypes)

    def mean_weights(self) -> np.ndarray:
        """The Gaussian's centre mapped to the simplex ``(H, P)`` (what ``sample(spread=0)`` returns).

        This is the closed geometric mean of the fitted windows' weights; ``mean_attention`` is their
        arithmetic mean (the two differ a little: the arithmetic one is pulled towards the flatter rows).
        """
        return from_log_ratio(self.mean[None], self.heads, self.prototypes)[0]

    def distance(self, attention: np.ndarray) -> np.ndarray:
        """Mahalanobis distance ``(N,)`` of attention weights ``(N, H, P)`` to this style, in ILR space."""
        attention = np.asarray(attention, dtype=np.float64)
        if attention.ndim != 3 or attention.shape[1:] != (self.heads, self.prototypes):
            raise StyleError(
                f"style '{self.name}': expected attention weights of shape (N, {self.heads}, {self.prototypes}), "
                f"got {attention.shape}"
            )
        diff = to_log_ratio(attention) - self.mean  # (N, K)
        chol = np.linalg.cholesky(self.cov)
        whitened = np.linalg.solve(chol, diff.T)  # (K, N)
        return np.sqrt((whitened**2).sum(axis=0))
    # -- files (read and written by choreo.styles.store) ------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (floats kept exactly, so ``from_dict(to_dict())`` is the same style)."""
        from .store import _style_to_dict

        return _style_to_dict(self)

    @classmethod
    def from_dict(cls, data: Any, source: str = "style") -> "Style":
        """Rebuild and validate a style from ``to_dict()`` output; ``source`` names it in error messages."""
        from .store import _style_from_dict

        return _style_from_dict(data, str(source))

    def save(self, path: str | os.PathLike, force: bool = False) -> Path:
        """Write the style as JSON, atomically; an existing file is refused unless ``force``."""
        return save_json(path, self.to_dict(), force=force)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Style":
        """Read a style file; anything wrong with it -> :class:`StyleError` naming the file."""
        from .store import _read_style_file

        return _read_style_file(path)


def _clip_entry(clip: dict) -> dict:
    """A coach clip of a style file: name and sha256, and the path it was read from when known (a family
    that dances real moves, the motion graph, reads a style's own clips from there)."""
    entry = {"name": str(clip["name"]), "sha256": str(clip["sha256"])}
    if isinstance(clip.get("path"), str):
        entry["path"] = clip["path"]
    return entry


def is_clip_entry(clip: Any) -> bool:
    """Whether ``clip`` is a coach clip as a style records it: a dict with a str name and sha256."""
    return isinstance(clip, dict) and isinstance(clip.get("name"), str) and isinstance(clip.get("sha256"), str)


def style_from_parts(name: str, mean: np.ndarray, cov: np.ndarray, mean_attention: np.ndarray, mean_embedding: np.ndarray | None,
                     n_windows: int, clips: Sequence[dict], model_fingerprint: str, description: str, fit_info: dict,
                     **rest: Any) -> Style:
    """The one way a :class:`Style` is built from its parts (by fitting, mixing and reading a file): its shape
    (heads, prototypes) is that of ``mean_attention (H, P)``, each clip is kept as its file entry
    (:func:`_clip_entry`); ``rest``: ``format_version``, ``moves``."""
    heads, prototypes = np.shape(mean_attention)
    return Style(name=name, mean=mean, cov=cov, heads=heads, prototypes=prototypes, mean_attention=mean_attention,
                 mean_embedding=mean_embedding, n_windows=n_windows, clips=[_clip_entry(c) for c in clips],
                 model_fingerprint=model_fingerprint, description=description, fit_info=fit_info, **rest)  # fmt: skip


# ----------------------------------------------------------------------------------------------------
# Fitting and mixing
# ----------------------------------------------------------------------------------------------------


def _check_attention(attention: Any, what: str) -> np.ndarray:
    try:
        attention = np.asarray(attention, dtype=np.float64)
    except (TypeError, ValueError):
        raise StyleError(f"{what}: attention weights must be numbers of shape (N, heads, prototypes)") from None
    if attention.ndim != 3:
        raise StyleError(f"{what}: attention weights must have shape (N, heads, prototypes), got {attention.shape}")
    if attention.shape[0] == 0:
        raise StyleError(f"{what}: no windows to fit (give coach clips at least one window long)")
    if attention.shape[1] < 1 or attention.shape[2] < 2:
        raise StyleError(f"{what}: need >= 1 head and >= 2 prototypes, got shape {attention.shape}")
    if not np.isfinite(attention).all():
        bad = int((~np.isfinite(attention)).any(axis=(1, 2)).sum())
        raise StyleError(f"{what}: {bad} window(s) have NaN or infinite attention weights")
    sums = attention.sum(axis=-1)
    off = (attention < -WEIGHT_FLOOR).any(axis=-1) | (np.abs(sums - 1.0) > SIMPLEX_TOLERANCE)
    if off.any():
        worst = sums.flat[np.argmax(np.abs(sums - 1))]
        raise StyleError(
            f"{what}: {int(off.any(axis=1).sum())} window(s) have attention rows off the simplex "
            f"(each head's weights must be >= 0 and sum to 1; worst row sum {worst:.4g})"
        )
    attention = np.clip(attention, 0.0, None)
    return attention / attention.sum(axis=-1, keepdims=True)


def _oas_shrinkage(centred: np.ndarray) -> float:
    """Oracle Approximating Shrinkage intensity (Chen et al. 2010, eq. 23) for centred data ``(N, K)``."""
    n, dim = centred.shape
    sample_cov = centred.T @ centred / n
    mu = np.trace(sample_cov) / dim
    alpha = np.mean(sample_cov**2)
    numerator = alpha + mu**2
    denominator = (n + 1.0) * (alpha - mu**2 / dim)
    if denominator <= 0 or mu <= 0:
        return 1.0
    return float(min(1.0, numerator / denominator))


def regularised_covariance(
    coords: np.ndarray, shrinkage: float | str = "auto", min_variance: float = DEFAULT_MIN_VARIANCE
) -> tuple[np.ndarray, dict]:
    """Covariance ``(K, K)`` of ``coords (N, K)``, shrunk towards ``mu * I`` and eigenvalue-floored.

    ``shrinkage``: "auto" (OAS intensity, strong for few windows, ~0 for many) or a fixed number in
    [0, 1]. ``mu`` is the mean variance (trace / K). Eigenvalues are floored at
    ``max(min_variance, RELATIVE_FLOOR * mu)``, so the result is positive definite for any N >= 1.
    Returns the covariance and the numbers used (for ``fit_info``).
    """
    n, dim = coords.shape
    centred = coords - coords.mean(axis=0)
    sample_cov = centred.T @ centred / n  # (K, K) maximum-likelihood estimate
    mu = float(np.trace(sample_cov) / dim)
    if isinstance(shrinkage, str):
        if shrinkage != "auto":
            raise StyleError(f"shrinkage must be 'auto' or a number in [0, 1], got {shrinkage!r}")
        intensity = _oas_shrinkage(centred)
    else:
        intensity = float(shrinkage)
        if not 0.0 <= intensity <= 1.0:
            raise StyleError(f"shrinkage must be 'auto' or a number in [0, 1], got {shrinkage!r}")
    if not (math.isfinite(min_variance) and min_variance > 0):
        raise StyleError(f"min_variance must be a positive number, got {min_variance!r}")
    cov = (1.0 - intensity) * sample_cov + intensity * mu * np.eye(dim)
    floor = max(float(min_variance), RELATIVE_FLOOR * mu)
    eigenvalues, eigenvectors = np.linalg.eigh(cov)
    floored = int((eigenvalues < floor).sum())
    cov = (eigenvectors * np.maximum(eigenvalues, floor)) @ eigenvectors.T
    cov = (cov + cov.T) / 2.0
    info = {
        "shrinkage": intensity,
        "shrinkage_rule": "oas" if isinstance(shrinkage, str) else "fixed",
        "mean_variance": mu,
        "eigenvalue_floor": floor,
        "floored_eigenvalues": floored,
    }
    return cov, info


def fit_style(
    attention: np.ndarray,
    name: str,
    model_fingerprint: str,
    embeddings: np.ndarray | None = None,
    clips: Iterable[dict] = (),
    description: str = "",
    shrinkage: float | str = "auto",
    min_variance: float = DEFAULT_MIN_VARIANCE,
) -> Style:
    """Fit a style's Gaussian to the attention weights of its coach windows.

    attention: ``(N, H, P)`` each head's row on the simplex (N >= 1 windows).
    embeddings: optional ``(N, D)`` style embeddings of the same windows; their mean is stored.
    clips: ``[{"name": str, "sha256": str}]`` of the coach clips (see :func:`file_sha256`).
    shrinkage / min_variance: see :func:`regularised_covariance`.
    Bad input (no windows, NaN/inf, rows off the simplex, mismatched embeddings) -> StyleError.
    """
    if not isinstance(name, str) or not name.strip():
        raise StyleError("a style needs a non-empty name")
    if not isinstance(model_fingerprint, str) or not model_fingerprint:
        raise StyleError(f"style '{name}': a model fingerprint is required")
    what = f"style '{name}'"
    attention = _check_attention(attention, what)
    n, heads, prototypes = attention.shape
    mean_embedding = None
    if embeddings is not None:
        try:
            embeddings = np.asarray(embeddings, dtype=np.float64)
        except (TypeError, ValueError):
            raise StyleError(f"{what}: embeddings must be numbers of shape (N, D)") from None
        if embeddings.ndim != 2 or embeddings.shape[0] != n:
            raise StyleError(
                f"{what}: embeddings must have shape ({n}, D) to match the attention, got {embeddings.shape}"
            )
        if not np.isfinite(embeddings).all():
            raise StyleError(f"{what}: embeddings hold NaN or infinite values")
        mean_embedding = embeddings.mean(axis=0)
    for clip in clips:
        if not is_clip_entry(clip):
            raise StyleError(f"{what}: each clip must be {{'name': str, 'sha256': str}}, got {clip!r}")
    coords = to_log_ratio(attention)  # (N, K)
    cov, info = regularised_covariance(coords, shrinkage, min_variance)
    return style_from_parts(name, coords.mean(axis=0), cov, attention.mean(axis=0), mean_embedding, n, list(clips), model_fingerprint,
                            description, info)  # fmt: skip


def mix(
    styles: Sequence[Style], weights: Sequence[float], name: str | None = None, description: str | None = None
) -> Style:
    """Blend styles: weights are normalised to sum 1, then in ILR space

        mean = sum_i w_i * mean_i,     cov = sum_i w_i * cov_i.

    This is a blend, not a mixture: a 0.7/0.3 mix is one style 30% of the way from the first to the
    second (in attention space: the normalised weighted geometric mean of the styles' centres), with
    their typical spread. A moment-matched mixture would instead add the spread *between* the styles
    to the covariance, so its samples would range from one style to the other and beyond: that is
    "sometimes popping, sometimes locking", not "popping with a touch of locking".
    ``mean_attention`` and ``mean_embedding`` are the weighted means of the parts' (the embedding is
    linear in the attention weights, paper eq. 1). Weights must be finite, >= 0, with a positive sum;
    all styles must share the model fingerprint and shape.
    """
    styles = list(styles)
    weights = list(weights)
    if not styles:
        raise StyleError("mix: no styles given")
    if len(styles) != len(weights):
        raise StyleError(f"mix: {len(styles)} styles but {len(weights)} weights")
    try:
        w = np.asarray(weights, dtype=np.float64)
    except (TypeError, ValueError):
        raise StyleError(f"mix: weights must be numbers, got {weights!r}") from None
    if not np.isfinite(w).all() or (w < 0).any():
        raise StyleError(f"mix: weights must be finite and >= 0, got {weights!r}")
    if w.sum() <= 0:
        raise StyleError("mix: the weights sum to 0; give at least one style a positive weight")
    w = w / w.sum()
    first = styles[0]
    for style in styles[1:]:
        if style.model_fingerprint != first.model_fingerprint:
            raise StyleError(
                f"mix: style '{style.name}' belongs to another model than '{first.name}' "
                "(styles can only be mixed when fitted with the same model)"
            )
        if (style.heads, style.prototypes) != (first.heads, first.prototypes):
            raise StyleError(f"mix: style '{style.name}' has another shape than '{first.name}'")
    parts = [(s, float(wi)) for s, wi in zip(styles, w) if wi > 0]
    mean = sum(wi * s.mean for s, wi in parts)
    cov = sum(wi * s.cov for s, wi in parts)
    cov = (cov + cov.T) / 2.0
    mean_attention = sum(wi * s.mean_attention for s, wi in parts)
    embeddings = [s.mean_embedding for s, _ in parts]
    mean_embedding = None
    if all(e is not None for e in embeddings) and len({e.shape for e in embeddings}) == 1:
        mean_embedding = sum(wi * s.mean_embedding for s, wi in parts)
    label = ",".join(f"{s.name}={wi:.3g}" for s, wi in parts)
    clips, seen = [], set()
    for s, _ in parts:
        for clip in s.clips:
            key = (clip["name"], clip["sha256"])
            if key not in seen:
                seen.add(key)
                clips.append(dict(clip))
    fit_info = {"rule": "blend: weighted mean and weighted covariance in ILR space",
                "parts": [{"name": s.name, "weight": wi} for s, wi in parts]}  # fmt: skip
    return style_from_parts(name or label, mean, cov, mean_attention, mean_embedding, sum(s.n_windows for s, _ in parts), clips,
                            first.model_fingerprint, description if description is not None else f"mix of {label}", fit_info)  # fmt: skip


def parse_mix(text: str) -> list[tuple[str, float]]:
    """Parse ``"popping=0.7,locking=0.3"`` -> ``[("popping", 0.7), ("locking", 0.3)]``.

    Names may also be style file paths (split at the last ``=``). Weights are returned as given
    (``mix`` normalises them); they must be finite, >= 0, not all 0, and names must not repeat.
    """
    if not isinstance(text, str) or not text.strip():
        raise StyleError('--mix is empty; expected NAME=WEIGHT pairs like "popping=0.7,locking=0.3"')
    pairs: list[tuple[str, float]] = []
    for raw in text.split(","):
        item = raw.strip()
        if not item:
            raise StyleError(f"--mix {text!r}: empty entry (stray comma?); expected NAME=WEIGHT pairs")
        if "=" not in item:
            raise StyleError(f"--mix {text!r}: {item!r} has no weight; expected NAME=WEIGHT, e.g. popping=0.7")
        name, _, weight_text = item.rpartition("=")
        name = name.strip()
        if not name:
            raise StyleError(f"--mix {text!r}: {item!r} has no style name before '='")
        try:
            weight = float(weight_text.strip())
        except ValueError:
            raise StyleError(f"--mix {text!r}: weight {weight_text.strip()!r} of '{name}' is not a number") from None
        if not math.isfinite(weight):
            raise StyleError(f"--mix {text!r}: weight of '{name}' must be a finite number")
        if weight < 0:
            raise StyleError(f"--mix {text!r}: weight of '{name}' is negative ({weight:g}); weights must be >= 0")
        if any(name == seen for seen, _ in pairs):
            raise StyleError(f"--mix {text!r}: style '{name}' is given twice")
        pairs.append((name, weight))
    if sum(w for _, w in pairs) <= 0:
        raise StyleError(f"--mix {text!r}: the weights sum to 0; give at least one style a positive weight")
    return pairs
