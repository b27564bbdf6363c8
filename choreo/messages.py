"""Plain sentences for what goes wrong, and text from files made safe to print.

- :func:`os_error_sentence`: every ``OSError`` as "X: no space left on the disk", "X: file name too
  long", never "[Errno 28] ..." or "756000 requested and 524256 written".
- :func:`describe_failure`: any exception of one input (a batch's song, clip or dance) as that input's
  one line, the file named; what choreo did not foresee still says which file it was.
- :func:`clean`: a name or text read from a file (a style's description, a song's file name) without
  the control characters that a terminal would obey (``\\x1b]0;...\\x07`` retitles it, ``\\x1b[2J``
  clears it); :func:`safe` also escapes rich markup, for text printed through a rich console.
"""

from __future__ import annotations

import errno
import os
import re
from typing import Optional

_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def clean(text: object) -> str:
    """``text`` without control characters (tabs and newlines become spaces): safe on a terminal."""
    text = str(text).replace("\t", " ").replace("\n", " ")
    return _CONTROL.sub("?", text)


_CONTROL_BUT_NEWLINE = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")


def strip_controls(text: str) -> str:
    """``text`` with its control characters but newlines and tabs shown as ``?`` (a console's last filter)."""
    return _CONTROL_BUT_NEWLINE.sub("?", text)


def safe(text: object) -> str:
    """:func:`clean` plus rich's markup escape: for any file-derived text given to ``console.print``."""
    from rich.markup import escape

    return escape(clean(text))


_SENTENCES = {
    errno.ENOSPC: "no space left on the disk",
    errno.EDQUOT: "disk quota exceeded",
    errno.ENAMETOOLONG: "file name too long",
    errno.ENOENT: "no such file or folder",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "the disk is read-only",
    errno.EISDIR: "is a folder, not a file",
    errno.ENOTDIR: "a part of the path is not a folder",
    errno.EEXIST: "already exists",
    errno.ENOTEMPTY: "the folder is not empty",
    errno.EIO: "input/output error (a failing disk or a lost network mount?)",
    errno.EMFILE: "too many open files",
    errno.ENFILE: "too many open files on this machine",
    errno.ENOMEM: "out of memory",
    errno.ELOOP: "too many levels of symbolic links",
    errno.EXDEV: "cannot move across disks",
    errno.EFBIG: "file too large for the disk",
    errno.ETXTBSY: "the file is busy",
    errno.EBUSY: "the file or folder is busy",
    errno.ENXIO: "no such device (a socket or a device file, not a regular file?)",
    errno.EAGAIN: "the resource is temporarily unavailable",
    errno.EPIPE: "the program reading the output went away",
    errno.ESTALE: "a stale network file handle",
}


def os_error_sentence(exc: OSError, where: object = None) -> str:
    """``<file>: <plain sentence>`` for an OSError (``where`` is named when the error names no file)."""
    sentence = _SENTENCES.get(exc.errno or -1)
    if sentence is None and _short_disk_write(exc):
        sentence = "no space left on the disk (a write was cut short)"
    if sentence is None:
        sentence = (exc.strerror or str(exc) or type(exc).__name__).rstrip(".")
        sentence = sentence[0].lower() + sentence[1:] if sentence else type(exc).__name__
    name = exc.filename if exc.filename is not None else where
    if name is None:
        return sentence
    name = os.fsdecode(name) if isinstance(name, bytes) else str(name)
    if exc.filename2 is not None:
        return f"{clean(name)} -> {clean(os.fsdecode(exc.filename2))}: {sentence}"
    return f"{clean(name)}: {sentence}"


def _short_disk_write(exc: BaseException) -> bool:
    text = str(exc)
    return "requested and" in text and "written" in text  # numpy's tofile / np.save on a full disk


def describe_failure(exc: BaseException, name: Optional[object] = None) -> str:
    """One line for the failure of one input ``name``, whatever ``exc`` is (the batch runner's words)."""
    from .errors import ChoreoError

    prefix = f"{clean(name)}: " if name is not None else ""
    if isinstance(exc, ChoreoError):
        text = clean(exc)
        return text if name is None or text.startswith(clean(name)) else prefix + text
    if isinstance(exc, OSError):
        sentence = os_error_sentence(exc)
        if exc.filename is None and name is not None:
            return prefix + sentence
        return sentence if name is None or sentence.startswith(clean(name)) else f"{prefix}{sentence}"
    if isinstance(exc, RecursionError):
        return f"{prefix}nested too deeply to read (a file this deep is not one choreo writes or reads)"
    if isinstance(exc, MemoryError):
        return f"{prefix}too large to read into memory"
    if isinstance(exc, UnicodeError):
        return f"{prefix}not text in a known encoding ({clean(exc)})"
    if _short_disk_write(exc):
        return f"{prefix}no space left on the disk (a write was cut short)"
    what = clean(exc) or "no details"
    return f"{prefix}unexpected {type(exc).__name__}: {what} (set CHOREO_DEBUG=1 for the traceback)"
