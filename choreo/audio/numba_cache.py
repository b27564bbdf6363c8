"""numba's on-disk cache in the user's cache folder, so a fresh process loads the compiled kernels of
librosa and :mod:`choreo.audio.beats` instead of compiling them again.

:func:`configure` sets ``NUMBA_CACHE_DIR`` to ``$XDG_CACHE_HOME/choreo/numba`` (default
``~/.cache/choreo/numba``) before numba is imported, creating it (mode 0700) when needed. A
``NUMBA_CACHE_DIR`` the user set is kept. When the folder cannot be created or written (a read-only home,
a sandbox), nothing is set and numba does what it does without us: cache next to the installed sources
when that is writable, else in its own user-wide folder, else compile in memory each time.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Optional

_configured: Optional[Path] = None
_done = False


def cache_dir() -> Path:
    """Where choreo keeps numba's cache: ``$XDG_CACHE_HOME/choreo/numba`` or ``~/.cache/choreo/numba``."""
    base = os.environ.get("XDG_CACHE_HOME") or ""
    root = Path(base) if os.path.isabs(base) else Path.home() / ".cache"
    return root / "choreo" / "numba"


def _usable(folder: Path) -> bool:
    """Create ``folder`` (0700) if needed and check that a file can be written in it."""
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        if not folder.is_dir():
            return False
        with tempfile.TemporaryFile(dir=folder):
            pass
        return True
    except (OSError, RuntimeError, ValueError):  # RuntimeError: Path.home() without a home
        return False


def configure() -> Optional[Path]:
    """Point numba's cache at :func:`cache_dir` (once per process; before numba is imported, since numba
    reads ``NUMBA_CACHE_DIR`` then; if it is imported already, its config is updated). Returns the cache folder in use, or None if numba is left alone."""
    global _configured, _done
    if _done:
        return _configured
    _done = True
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        _configured = Path(given)
        return _configured
    folder = cache_dir()
    if _usable(folder):
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
        numba = sys.modules.get("numba")
        if numba is not None:  # imported already (by the user): numba reads its config at import
            numba.config.CACHE_DIR = str(folder)
        _configured = folder
    return _configured


def _warm_marker() -> Optional[Path]:
    """The file that says numba's cache holds the kernels of this librosa install (a new environment, a
    new Python or a new numba compiles them again); None when numba is left alone."""
    import hashlib
    import importlib.metadata
    import importlib.util

    folder = configure()
    if folder is None:
        return None
    try:
        spec = importlib.util.find_spec("librosa")
        numba_version = importlib.metadata.version("numba")
    except (ImportError, ValueError, importlib.metadata.PackageNotFoundError):
        return None
    where = spec.origin if spec is not None else ""
    key = hashlib.sha1(f"{where}|{sys.version}|{numba_version}".encode()).hexdigest()[:16]
    return folder / f"choreo-warm-{key}"


def is_warm() -> bool:
    """Whether a song has been read with this librosa/numba/Python since the cache was made (True when it
    cannot tell: no note is better than a wrong one)."""
    marker = _warm_marker()
    return marker is None or marker.exists()


def mark_warm() -> None:
    """Record that the kernels are in the cache (after a song was read); silently nothing if it cannot."""
    marker = _warm_marker()
    if marker is not None and not marker.exists():
        try:
            marker.touch()
        except OSError:
            pass


# Measured on this project's 2-core machine at load 2.5-6.8, five times, with an empty cache and then warm:
#     NUMBA_CACHE_DIR=$(mktemp -d) /usr/bin/time choreo generate examples/song.wav --style waltz -o x.npy --force
# cold 42-106 s wall (33-34 s user in the two timed), warm 6-20 s (5 s user): about 30 s of CPU, 35-100 s of waiting.
FIRST_RUN_NOTE = ("the first run compiles librosa's numba kernels into {folder}, once for this install (about 30 s of CPU: "
                  "35-100 s on a busy 2-core machine); later runs load them")


def first_run_note() -> Optional[str]:
    """A line for the CLI when the kernels are not cached yet, else None."""
    if is_warm():
        return None
    return FIRST_RUN_NOTE.format(folder=configure())


def _from_numba_cache(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while numba loaded its on-disk cache (a cut or overwritten index/data file)."""
    import pickle
    import traceback

    if not isinstance(exc, (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError, ImportError, OSError)):
        return False
    frames = traceback.extract_tb(exc.__traceback__)
    return any("numba" in frame.filename and "caching" in frame.filename for frame in frames)


def clear() -> bool:
    """Remove choreo's numba cache (never a cache folder the user set with NUMBA_CACHE_DIR): True if done."""
    import shutil

    folder = configure()
    if folder is None or folder != cache_dir():
        return False
    shutil.rmtree(folder, ignore_errors=True)
    return _usable(folder)


def healing(fn, *args, **kwargs):
    """``fn(*args, **kwargs)``; when numba's cache turns out corrupt (it broke every later run: "unexpected
    UnpicklingError"), the cache is removed, a note says so, and ``fn`` runs once more (numba compiles
    again)."""
    try:
        return fn(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001 - only numba's cache errors are healed; the rest is raised
        if not _from_numba_cache(exc) or not clear():
            raise
    from ..cache_entry import note

    note(f"numba's cache in {cache_dir()} was corrupt: removed; its kernels are compiled again (about 30 s of CPU, once)")
    return fn(*args, **kwargs)
