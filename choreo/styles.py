"""Style knowledge: a dance style as a Gaussian over the style learner's attention weights.

The paper (sections 4.1 and 5.4) writes a style embedding as attention-weighted prototypes: for each of
the ``H`` heads the style learner puts a softmax row of ``P`` weights over the codebook, and "a style is
how much it favours each prototype". Fitting a style = collecting the attention weights of many coach
windows of that style and modelling them as a Gaussian; sampling that Gaussian gives endless new,
in-style attention weights, hence style embeddings, hence dances (Figure 4).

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

Files
-----
A style is a JSON file ``<name>.json`` (format ``choreo-style``, version ``STYLE_FORMAT_VERSION``) bound to
the model that produced its attention weights by the model's fingerprint. Style folders: the user's
(``user_style_dir()``) and the shipped one (``shipped_style_dir()``); a style's name in a folder is its
file name without ``.json``.

numpy only; the model is never imported here (pass its attention weights and embeddings in).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from .errors import StyleError
from .io_utils import save_json

STYLE_FORMAT = "choreo-style"  # the "format" field of every style file
STYLE_FORMAT_VERSION = 1  # bump when the file layout changes; older files are refused with a message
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

    # -- files -----------------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (floats kept exactly, so ``from_dict(to_dict())`` is the same style)."""
        return {
            "format": STYLE_FORMAT,
            "format_version": int(self.format_version),
            "name": self.name,
            "description": self.description,
            "model_fingerprint": self.model_fingerprint,
            "heads": int(self.heads),
            "prototypes": int(self.prototypes),
            "log_ratio": LOG_RATIO,
            "weight_floor": WEIGHT_FLOOR,
            "n_windows": int(self.n_windows),
            "clips": [{"name": str(c["name"]), "sha256": str(c["sha256"])} for c in self.clips],
            "mean_attention": np.asarray(self.mean_attention, dtype=np.float64).tolist(),
            "mean_embedding": None
            if self.mean_embedding is None
            else np.asarray(self.mean_embedding, dtype=np.float64).tolist(),
            "mean": np.asarray(self.mean, dtype=np.float64).tolist(),
            "cov": np.asarray(self.cov, dtype=np.float64).tolist(),
            "fit_info": self.fit_info,
        }

    @classmethod
    def from_dict(cls, data: Any, source: str = "style") -> "Style":
        """Rebuild and validate a style from ``to_dict()`` output; ``source`` names it in error messages."""
        return _style_from_dict(data, str(source))

    def save(self, path: str | os.PathLike, force: bool = False) -> Path:
        """Write the style as JSON, atomically; an existing file is refused unless ``force``."""
        return save_json(path, self.to_dict(), force=force)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Style":
        """Read a style file; anything wrong with it -> :class:`StyleError` naming the file."""
        path = Path(path)
        if path.is_dir():
            raise StyleError(f"{path}: is a folder, expected a style .json file")
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise StyleError(f"{path}: no such style file") from None
        except UnicodeDecodeError:
            raise StyleError(f"{path}: not a style file (binary, not JSON text)") from None
        except OSError as exc:
            raise StyleError(f"{path}: cannot read style file ({exc.strerror or exc})") from None
        if not text.strip():
            raise StyleError(f"{path}: empty style file (refit it with choreo fit-style)")
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise StyleError(
                f"{path}: malformed or truncated style file (invalid JSON at line {exc.lineno} column {exc.colno}: "
                f"{exc.msg}); refit it with choreo fit-style"
            ) from None
        return _style_from_dict(data, str(path))


def _fail(source: str, reason: str) -> StyleError:
    return StyleError(f"{source}: {reason}")


def _number_array(data: dict, key: str, shape: tuple[int, ...], source: str) -> np.ndarray:
    try:
        array = np.asarray(data[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise _fail(source, f"malformed style file: '{key}' must be numbers of shape {shape}") from None
    if array.shape != shape:
        raise _fail(source, f"malformed style file: '{key}' has shape {array.shape}, expected {shape}")
    if not np.isfinite(array).all():
        raise _fail(source, f"malformed style file: '{key}' holds NaN or infinite values")
    return array


def _style_from_dict(data: Any, source: str) -> Style:
    if not isinstance(data, dict):
        raise _fail(source, f"not a choreo style file (expected a JSON object with \"format\": \"{STYLE_FORMAT}\")")
    if data.get("format") != STYLE_FORMAT:
        found = data.get("format")
        what = "no 'format' field" if found is None else f"format is {found!r}"
        raise _fail(source, f"not a choreo style file ({what}, expected {STYLE_FORMAT!r})")
    version = data.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise _fail(source, f"malformed style file: 'format_version' is {version!r}, expected an integer")
    if version > STYLE_FORMAT_VERSION:
        raise _fail(
            source,
            f"style file format version {version} is newer than this choreo reads ({STYLE_FORMAT_VERSION}); "
            "upgrade choreo",
        )
    if version < STYLE_FORMAT_VERSION:
        raise _fail(
            source,
            f"style file format version {version} is older than this choreo reads ({STYLE_FORMAT_VERSION}); "
            "refit it with choreo fit-style",
        )
    missing = [
        key
        for key in ("name", "model_fingerprint", "heads", "prototypes", "n_windows", "mean", "cov", "mean_attention")
        if key not in data
    ]
    if missing:
        raise _fail(source, f"malformed style file: missing {', '.join(repr(k) for k in missing)}")
    if data.get("log_ratio", LOG_RATIO) != LOG_RATIO:
        raise _fail(source, f"unsupported log-ratio transform {data.get('log_ratio')!r} (expected {LOG_RATIO!r})")

    def positive_int(key: str, minimum: int) -> int:
        value = data[key]
        if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
            raise _fail(source, f"malformed style file: '{key}' is {value!r}, expected an integer >= {minimum}")
        return value

    heads, prototypes = positive_int("heads", 1), positive_int("prototypes", 2)
    n_windows = positive_int("n_windows", 1)
    for key in ("name", "model_fingerprint"):
        if not isinstance(data[key], str) or not data[key]:
            raise _fail(source, f"malformed style file: '{key}' must be a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _fail(source, "malformed style file: 'description' must be a string")
    dim = heads * (prototypes - 1)
    mean = _number_array(data, "mean", (dim,), source)
    cov = _number_array(data, "cov", (dim, dim), source)
    if not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-12):
        raise _fail(source, "malformed style file: 'cov' is not symmetric")
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        reason = "malformed style file: 'cov' is not positive definite (refit it with choreo fit-style)"
        raise _fail(source, reason) from None
    mean_attention = _number_array(data, "mean_attention", (heads, prototypes), source)
    if (mean_attention < 0).any() or np.abs(mean_attention.sum(axis=-1) - 1).max() > SIMPLEX_TOLERANCE:
        raise _fail(source, "malformed style file: 'mean_attention' rows are not on the simplex")
    mean_embedding = data.get("mean_embedding")
    if mean_embedding is not None:
        try:
            mean_embedding = np.asarray(mean_embedding, dtype=np.float64)
        except (TypeError, ValueError):
            raise _fail(source, "malformed style file: 'mean_embedding' must be a list of numbers or null") from None
        if mean_embedding.ndim != 1 or not np.isfinite(mean_embedding).all():
            raise _fail(source, "malformed style file: 'mean_embedding' must be a list of finite numbers or null")
    clips = data.get("clips", [])
    if not isinstance(clips, list) or not all(
        isinstance(c, dict) and isinstance(c.get("name"), str) and isinstance(c.get("sha256"), str) for c in clips
    ):
        raise _fail(source, "malformed style file: 'clips' must be a list of {\"name\", \"sha256\"} objects")
    fit_info = data.get("fit_info", {})
    if not isinstance(fit_info, dict):
        raise _fail(source, "malformed style file: 'fit_info' must be an object")
    return Style(
        name=data["name"],
        mean=mean,
        cov=cov,
        heads=heads,
        prototypes=prototypes,
        mean_attention=mean_attention,
        mean_embedding=mean_embedding,
        n_windows=n_windows,
        clips=[{"name": c["name"], "sha256": c["sha256"]} for c in clips],
        model_fingerprint=data["model_fingerprint"],
        description=description,
        fit_info=fit_info,
        format_version=version,
    )


# ----------------------------------------------------------------------------------------------------
# Fitting, checking, mixing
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
    clip_list = []
    for clip in clips:
        if not (isinstance(clip, dict) and isinstance(clip.get("name"), str) and isinstance(clip.get("sha256"), str)):
            raise StyleError(f"{what}: each clip must be {{'name': str, 'sha256': str}}, got {clip!r}")
        clip_list.append({"name": clip["name"], "sha256": clip["sha256"]})
    coords = to_log_ratio(attention)  # (N, K)
    cov, info = regularised_covariance(coords, shrinkage, min_variance)
    return Style(
        name=name,
        mean=coords.mean(axis=0),
        cov=cov,
        heads=heads,
        prototypes=prototypes,
        mean_attention=attention.mean(axis=0),
        mean_embedding=mean_embedding,
        n_windows=n,
        clips=clip_list,
        model_fingerprint=model_fingerprint,
        description=description,
        fit_info=info,
    )


def check_model(style: Style, fingerprint, path: str | os.PathLike | None = None) -> None:
    """Refuse a style fitted with another style encoder (its attention weights mean nothing to this one).

    ``fingerprint``: the encoder's fingerprint, or a collection of the fingerprints a model accepts
    (``Generator.style_fingerprints``: the encoder's and, for GenDance, its legacy whole-model one)."""
    accepted = {fingerprint} if isinstance(fingerprint, str) else set(fingerprint)
    if style.model_fingerprint not in accepted:
        fingerprint = fingerprint if isinstance(fingerprint, str) else sorted(accepted)[0]
        where = str(path) if path is not None else f"style '{style.name}'"
        raise StyleError(
            f"{where}: style '{style.name}' belongs to another model (fingerprint {style.model_fingerprint[:12]}, "
            f"this model is {str(fingerprint)[:12]}); refit it with choreo fit-style using this model"
        )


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
    return Style(
        name=name or label,
        mean=mean,
        cov=cov,
        heads=first.heads,
        prototypes=first.prototypes,
        mean_attention=mean_attention,
        mean_embedding=mean_embedding,
        n_windows=sum(s.n_windows for s, _ in parts),
        clips=clips,
        model_fingerprint=first.model_fingerprint,
        description=description if description is not None else f"mix of {label}",
        fit_info={"rule": "blend: weighted mean and weighted covariance in ILR space",
                  "parts": [{"name": s.name, "weight": wi} for s, wi in parts]},
    )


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


# ----------------------------------------------------------------------------------------------------
# Style folders
# ----------------------------------------------------------------------------------------------------


def user_style_dir() -> Path:
    """The user's style folder: ``$CHOREO_STYLE_DIR``, else ``$XDG_CONFIG_HOME/choreo/styles``, else
    ``~/.config/choreo/styles``. It need not exist yet."""
    explicit = os.environ.get("CHOREO_STYLE_DIR")
    if explicit:
        return Path(explicit).expanduser()
    config = os.environ.get("XDG_CONFIG_HOME")
    base = Path(config).expanduser() if config else Path.home() / ".config"
    return base / "choreo" / "styles"


def shipped_style_dir() -> Path | None:
    """The folder of the styles shipped with choreo (the ``models/`` package), or None if absent."""
    import importlib.util

    try:
        spec = importlib.util.find_spec("choreo.models")
    except (ImportError, ValueError):
        return None
    locations = list(spec.submodule_search_locations or []) if spec else []
    return Path(locations[0]) if locations else None


def default_style_dirs() -> list[Path]:
    """The folders searched for style names, in order: the user's first (so a user's style of the same
    name shadows a shipped one), then the shipped one."""
    dirs = [user_style_dir()]
    shipped = shipped_style_dir()
    if shipped is not None:
        dirs.append(shipped)
    return dirs


def _is_style_candidate(path: Path) -> bool:
    """A ``.json`` that is a style file, or that cannot be parsed at all (so a broken style still shows up
    and fails with its own message); valid JSON of another kind (a model config, a registry) is skipped."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        return False
    except json.JSONDecodeError:
        return True
    return isinstance(data, dict) and data.get("format") == STYLE_FORMAT


def list_styles(dirs: Iterable[str | os.PathLike] | None = None) -> list[tuple[str, Path]]:
    """``[(name, path)]`` of the style files in ``dirs`` (default :func:`default_style_dirs`), sorted by
    name. A name is the file name without ``.json``; when several folders hold the same name, the
    earlier folder wins. Missing folders are skipped; hidden files (e.g. half-written temp files) too."""
    found: dict[str, Path] = {}
    for folder in default_style_dirs() if dirs is None else dirs:
        folder = Path(folder)
        if not folder.is_dir():
            continue
        for path in sorted(folder.glob("*.json")):
            if path.name.startswith(".") or not path.is_file() or path.stem in found:
                continue
            if _is_style_candidate(path):
                found[path.stem] = path
    return sorted(found.items())


def resolve_style(name_or_path: str | os.PathLike, dirs: Iterable[str | os.PathLike] | None = None) -> Path:
    """A style name (looked up in ``dirs``) or a path to a style ``.json`` -> the file's path.

    Anything ending in ``.json`` or containing a path separator is a path and must exist; a bare name
    is looked up in the folders first, then as a file; an unknown name -> StyleError listing the known
    ones and the folders searched.
    """
    text = str(name_or_path)
    dirs = default_style_dirs() if dirs is None else [Path(d) for d in dirs]
    looks_like_path = isinstance(name_or_path, os.PathLike) or text.endswith(".json") or os.sep in text or "/" in text
    if looks_like_path:
        path = Path(text).expanduser()
        if not path.is_file():
            raise StyleError(f"{path}: no such style file")
        return path
    styles = dict(list_styles(dirs))
    if text in styles:
        return styles[text]
    if Path(text).is_file():
        return Path(text)
    folders = ", ".join(str(d) for d in dirs) or "(none)"
    if styles:
        raise StyleError(f"unknown style '{text}' (available: {', '.join(sorted(styles))}; searched {folders})")
    raise StyleError(f"unknown style '{text}': no styles found in {folders} (fit one with choreo fit-style)")


def load_style(
    name_or_path: str | os.PathLike,
    dirs: Iterable[str | os.PathLike] | None = None,
    model_fingerprint: str | None = None,
) -> Style:
    """Resolve, load and (when ``model_fingerprint`` is given) check a style in one call."""
    path = resolve_style(name_or_path, dirs)
    style = Style.load(path)
    if model_fingerprint is not None:
        check_model(style, model_fingerprint, path)
    return style


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes (for the ``clips`` list of a style)."""
    from .io_utils import sha256_file

    try:
        return sha256_file(path)
    except OSError as exc:
        raise StyleError(f"{path}: cannot read to hash it ({exc.strerror or exc})") from None
