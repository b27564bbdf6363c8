"""The ffmpeg binary (imageio-ffmpeg's) and the pieces of every ffmpeg command choreo runs."""

from __future__ import annotations

import errno
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Iterable

from ..errors import OutputError


def ffmpeg_exe() -> str:
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as exc:  # noqa: BLE001 - a missing binary is one clear message
        raise OutputError(f"no ffmpeg binary available (install imageio-ffmpeg): {exc}") from None


def ffmpeg_command() -> list[str]:
    """The start of every ffmpeg command here: no banner, no stdin, errors only, overwrite the temp output."""
    return [ffmpeg_exe(), "-hide_banner", "-nostdin", "-loglevel", "error", "-y"]


def song_offset_args(offset: float) -> tuple[list[str], list[str]]:
    """ffmpeg arguments that put frame 0 at ``offset`` s of a song: (before its ``-i``: a seek, after: a
    delay filter for a negative offset)."""
    seek = ["-ss", f"{offset:.6f}"] if offset > 0 else []
    delay = ["-af", f"adelay=delays={int(round(-offset * 1000))}:all=1"] if offset < 0 else []
    return seek, delay


def last_error(errors, code: int, folders: Iterable = ()) -> str:
    """ffmpeg's last stderr line (from the temp file ``errors``), else what its exit code says.

    ffmpeg ends with an error number as its exit code (a full disk: 228, that is -ENOSPC), and a full
    TMPDIR also swallows its message (``errors`` lives there): then the code is said in words, and for a
    full disk, which of ``folders`` (where it wrote; TMPDIR is always one) has no room."""
    lines = []
    try:
        errors.seek(0)
        lines = [x.strip() for x in errors.read().decode(errors="replace").splitlines() if x.strip()]
    except (OSError, ValueError):
        pass
    if lines:
        line = re.sub(r"\[[^\]]*@ 0x[0-9a-f]+\]\s*", "", lines[-1]).strip()  # no "[out#0/mp4 @ 0x55ec...]"
        full = re.search(r"No space left on device|Disk quota exceeded", line)
        if full:
            return line[: full.start()] + disk_full_where(folders)
        return line
    number = 256 - code if 128 < code < 256 else None
    if number in (errno.ENOSPC, errno.EDQUOT):
        return f"exit code {code}: {disk_full_where(folders)}"
    if number is not None and number in errno.errorcode:
        from ..messages import os_error_sentence

        return f"exit code {code}: {os_error_sentence(OSError(number, os.strerror(number)))}"
    return f"exit code {code}"


def _user_folder(folder: Path) -> Path:
    """A folder as the user knows it: a command's private TMPDIR (``choreo-<pid>-<token>``) is its TMPDIR."""
    from ..temporaries import _OWN_TMPDIR

    while _OWN_TMPDIR.match(folder.name) or folder.name.endswith(".stage"):
        folder = folder.parent
    return folder


def disk_full_where(folders: Iterable) -> str:
    """"no space left on the disk of X (N MB free)" for the fullest of ``folders`` and TMPDIR (and, when
    that is TMPDIR, how to use another)."""
    free = {}
    for folder in [*folders, tempfile.gettempdir()]:
        folder = _user_folder(Path(folder).absolute())
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        try:
            free[folder] = shutil.disk_usage(folder).free
        except OSError:
            continue
    if not free:
        return "no space left on the disk"
    folder = min(free, key=free.get)
    temp = _user_folder(Path(tempfile.gettempdir()).absolute())
    what = "the temporary folder " if folder == temp else ""
    hint = " (set TMPDIR to a folder on a disk with room)" if folder == temp else ""
    return f"no space left on the disk of {what}{folder} ({free[folder] / 1e6:,.1f} MB free){hint}"
