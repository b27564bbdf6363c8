"""Export folders: ``<out_dir>/<stem>-<format>/``, written into a temp folder and renamed at the end
(complete or absent); the name of a frame's file in it."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from ..errors import OutputError
from .source import PathLike


def export_folder(out_dir: PathLike, name: str, fmt: str) -> Path:
    """``<out_dir>/<name>-<format>``: the folder one export writes."""
    return Path(out_dir) / f"{name}-{fmt}"


def check_folder_writable(folder: PathLike, force: bool = False) -> Path:
    """Refuse an existing output folder unless ``force``; make sure it can be created where it goes."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder}: exists and is not a folder; choose another -o")
    if folder.exists() and not force:
        raise OutputError(f"{folder}: already exists (use --force to replace it, or choose another -o)")
    existing = folder.parent
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{existing}: is not a folder, so {folder} cannot be written there")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{folder.parent}: output folder is not writable")
    return folder


@contextlib.contextmanager
def atomic_folder(folder: PathLike, force: bool = False) -> Iterator[Path]:
    """Yield a temp folder beside ``folder``; on success it is renamed onto ``folder`` (an old one is
    replaced only with ``force``). A failure or interruption leaves neither the folder nor the temp."""
    folder = check_folder_writable(folder, force)
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".part", dir=folder.parent))
    except OSError as exc:
        raise OutputError(f"{folder.parent}: cannot create the output folder ({exc.strerror or exc})") from None
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        old = None
        if folder.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".old", dir=folder.parent))
            os.rmdir(old)
            os.replace(folder, old)
        os.replace(tmp, folder)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def frame_name(stem: str, t: int, ext: str) -> str:
    """``<stem>_<12-digit frame><ext>``, as OpenPose names its files."""
    return f"{stem}_{t:012d}{ext}"
