"""Models: load one by registry name or path; where its shipped styles are; which style files it reads."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Optional, Union

Progress = Optional[Callable[[int, int], None]]


def load_model(name_or_path: Union[str, os.PathLike] = "default"):
    """A shipped model by registry name (``"default"``) or a ``.pt`` file / training run folder.

    The checkpoint is loaded with ``torch.load(weights_only=True)`` and rebuilt from the config stored
    inside it; a shipped file whose sha256 does not match the registry is refused.
    """
    from ..generators import load_generator
    from ..registry import resolve_model

    path, entry = resolve_model(name_or_path)
    model = load_generator(path)
    model.choreo_source = entry.name if entry else str(path)
    model.choreo_styles_dir = _styles_dir(path, entry)
    return model


def _styles_dir(path, entry) -> Path:
    return entry.styles_dir if entry else Path(path).parent / "styles"


def model_styles_dir(name_or_path: Union[str, os.PathLike] = "default") -> Path:
    """The folder of a model's shipped styles, without loading the model (no torch): what
    :func:`load_model` sets as ``choreo_styles_dir``. An unknown model is a ModelError, as there."""
    from ..registry import resolve_model

    return _styles_dir(*resolve_model(name_or_path))


def as_model(model):
    return load_model(model) if isinstance(model, (str, os.PathLike)) else model


def accepted_fingerprints(model) -> frozenset:
    """The style-file fingerprints a model reads: its style encoder's (and legacy ones, where it has them)."""
    return frozenset(getattr(model, "style_fingerprints", None) or {model.fingerprint})
