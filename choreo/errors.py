"""The one exception family choreo raises.

Library code raises a :class:`ChoreoError` (or a subclass) whose message says what went wrong and,
where there is one, how to fix it. Only the CLI turns it into a one-line red message and exit code 1.
"""

from __future__ import annotations


class ChoreoError(Exception):
    """Base class: a user-facing error with a one-line message."""


class AudioError(ChoreoError):
    """A music file that cannot be read or is unusable (too short, corrupt, not audio)."""


class MotionError(ChoreoError):
    """A dance/coach clip that cannot be read or converted to the 21-joint layout."""


class ModelError(ChoreoError):
    """A model checkpoint that is missing, corrupt, of another format version or config."""


class StyleError(ChoreoError):
    """A style file or style name that is missing, malformed or belongs to another model."""


class DataError(ChoreoError):
    """A training data directory that holds nothing usable."""


class OutputError(ChoreoError):
    """An output that cannot be written, or that exists and would be overwritten without --force."""
