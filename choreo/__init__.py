"""choreo: style-controllable music-to-dance generation (Zhang et al., AAAI 2023), on the CPU.

    import choreo
    dance = choreo.generate("song.mp3", style="locking", seed=7)
    dance.save("song.locking.npy")
    choreo.render(dance, "song.locking.mp4", music="song.mp3")

The ``choreo`` command line is a thin layer over these functions (see :mod:`choreo.api`). Heavy
modules (torch, librosa) are imported on first use, so ``import choreo`` and ``choreo --help`` are fast.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import ChoreoError  # noqa: E402

_API = ("load_model", "load_style", "fit_style", "sample_style", "generate", "render", "load_music", "Dance")

__all__ = ["__version__", "ChoreoError", *_API]


def __getattr__(name: str):
    if name in _API:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'choreo' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The lazily imported API too, so tab completion offers ``choreo.generate`` and ``choreo.load_model``."""
    return sorted(set(globals()) | set(_API))
