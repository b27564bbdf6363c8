"""The one gate every input file passes before choreo reads it.

- **Only regular files** (or the folders a format is made of): a FIFO, ``/dev/zero``, a socket or a
  directory where a file is expected is refused at once, instead of hanging or reading forever.
- **Caps on what a file may expand to**, checked before the expansion: array bytes before an
  ``.npy``/``.npz`` is loaded (a 1.5-MB archive of 1.5 GB of zeros), frames after resampling (a 20-KB
  clip that says ``fps=0.001``), bytes of a text format (JSON, BVH) before it is parsed. Beyond a cap:
  one line, naming the file and the cap.

The caps are far above any real input (two hours of 60-fps motion capture, a 3-hour song) and far
below what would exhaust a laptop.
"""

from __future__ import annotations

import os
import stat
import zipfile
from pathlib import Path
from typing import Optional

from .errors import ChoreoError, MotionError

MAX_FRAMES = 30 * 60 * 60 * 3  # 3 hours at 30 fps: after resampling, no clip or dance is longer
MAX_ARRAY_BYTES = 512 * 1024 * 1024  # what the arrays of one .npy/.npz may hold once loaded
MAX_TEXT_BYTES = 256 * 1024 * 1024  # a JSON, BVH or CSV file read into memory


def _mb(n: float) -> str:
    return f"{n / 1e6:,.0f} MB" if n >= 1e6 else f"{n / 1e3:,.0f} KB"


def special_kind(mode: int) -> Optional[str]:
    """What a non-regular file is, in words (None for a regular file)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_file(path: "str | os.PathLike", error: type = ChoreoError, max_bytes: Optional[int] = None,
               what: str = "file") -> Path:
    """``path`` if it is a regular file (a symlink to one counts) of at most ``max_bytes``; else ``error``
    in one line. Never opens the file, so a FIFO cannot block here."""
    path = Path(path)
    try:
        st = os.stat(path)
    except OSError as exc:
        from .messages import os_error_sentence

        raise error(os_error_sentence(exc, path)) from None
    kind = special_kind(st.st_mode)
    if kind is not None:
        raise error(f"{path}: is {kind}, not a {what}; give a regular file")
    if max_bytes is not None and st.st_size > max_bytes:
        raise error(f"{path}: {_mb(st.st_size)}, more than the {_mb(max_bytes)} a {what} may have")
    return path


def check_arrays(path: "str | os.PathLike", error: type = MotionError, max_bytes: int = MAX_ARRAY_BYTES) -> None:
    """Refuse an ``.npy``/``.npz`` whose arrays would take more than ``max_bytes`` once loaded, from the
    headers alone (a zip member's declared size is what numpy can read of it at most)."""
    path = check_file(path, error)
    with open(path, "rb") as f:
        head = f.read(4)
    if head.startswith(b"PK"):
        try:
            with zipfile.ZipFile(path) as z:
                total = sum(info.file_size for info in z.infolist())
        except (zipfile.BadZipFile, OSError, ValueError, EOFError):
            return  # not a readable archive: the loader says so
        if total > max_bytes:
            raise error(f"{path}: its arrays would take {_mb(total)} once loaded, more than the {_mb(max_bytes)} "
                        "an input may expand to (is it really a clip?)")
        return
    size = path.stat().st_size
    if size > max_bytes:
        raise error(f"{path}: {_mb(size)}, more than the {_mb(max_bytes)} an array input may have")


def check_frames(n_frames: int, where: object = None, error: type = MotionError, max_frames: int = MAX_FRAMES) -> int:
    """Refuse a clip that would have more than ``max_frames`` frames (at 30 fps, after resampling)."""
    if n_frames > max_frames:
        prefix = f"{where}: " if where is not None else ""
        raise error(f"{prefix}would be {n_frames:,} frames at 30 fps ({n_frames / 108000:,.1f} hours), more than the "
                    f"{max_frames:,} a clip may have (is its frame rate right?)")
    return n_frames


def file_version(path: "str | os.PathLike") -> Optional[tuple]:
    """What says "the same bytes" without reading them: (device, inode, size, mtime in ns); None if the
    file cannot be looked at. A file truncated, rewritten or replaced meanwhile has another version."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def check_unchanged(path: "str | os.PathLike", version: Optional[tuple], error: type = ChoreoError,
                    what: str = "read") -> None:
    """Refuse, in one line, an input whose :func:`file_version` is no longer ``version`` (it changed while
    it was being read: a song still being downloaded or cut, a clip being rewritten)."""
    if version is None:
        return
    now = file_version(path)
    if now == version:
        return
    if now is None:
        change = "it is gone"
    elif now[2] != version[2]:
        change = f"{_mb(version[2])} when the reading began, {_mb(now[2])} now"
    else:
        change = "it was rewritten"
    raise error(f"{path}: changed while it was {what} ({change}); run again once the file is complete")
