"""Style knowledge: a dance style as a Gaussian over the style learner's attention weights.

The paper (sections 4.1 and 5.4) writes a style embedding as attention-weighted prototypes: for each of
the ``H`` heads the style learner puts a softmax row of ``P`` weights over the codebook, and "a style is
how much it favours each prototype". Fitting a style = collecting the attention weights of many coach
windows of that style and modelling them as a Gaussian; sampling that Gaussian gives endless new,
in-style attention weights, hence style embeddings, hence dances (Figure 4).

Modules: ``gaussian`` (the log-ratio map, :class:`Style` and its sampling, :func:`fit_style` with the
covariance shrinkage, :func:`mix`) and ``store`` (style files: to and from a dict, reading, the model
check, the style folders, :func:`list_styles` and :func:`resolve_style`). Everything is importable from
``choreo.styles`` itself.

numpy only; the model is never imported here (pass its attention weights and embeddings in).
"""

from __future__ import annotations

from ..errors import StyleError
from .gaussian import (
    DEFAULT_MIN_VARIANCE,
    LOG_RATIO,
    RELATIVE_FLOOR,
    SIMPLEX_TOLERANCE,
    STYLE_FORMAT_VERSION,
    WEIGHT_FLOOR,
    Style,
    fit_style,
    from_log_ratio,
    helmert_basis,
    mix,
    parse_mix,
    regularised_covariance,
    to_log_ratio,
)
from .store import (
    STYLE_FORMAT,
    check_model,
    default_style_dirs,
    file_sha256,
    legacy_user_styles,
    list_styles,
    load_style,
    migrate_user_styles,
    model_style_dir,
    resolve_style,
    shipped_style_dir,
    user_model_dirs,
    user_style_dir,
)

__all__ = [
    "DEFAULT_MIN_VARIANCE",
    "LOG_RATIO",
    "RELATIVE_FLOOR",
    "SIMPLEX_TOLERANCE",
    "STYLE_FORMAT",
    "STYLE_FORMAT_VERSION",
    "Style",
    "StyleError",
    "WEIGHT_FLOOR",
    "check_model",
    "default_style_dirs",
    "file_sha256",
    "fit_style",
    "from_log_ratio",
    "helmert_basis",
    "legacy_user_styles",
    "list_styles",
    "load_style",
    "migrate_user_styles",
    "mix",
    "model_style_dir",
    "parse_mix",
    "regularised_covariance",
    "resolve_style",
    "shipped_style_dir",
    "to_log_ratio",
    "user_model_dirs",
    "user_style_dir",
]
