"""choreo: style-controllable music-to-dance generation (Zhang et al., AAAI 2023), on the CPU.

The public Python API lives here; the ``choreo`` command line is a thin layer over it.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import ChoreoError  # noqa: E402

__all__ = ["__version__", "ChoreoError"]
