"""Export folders: ``<out_dir>/<stem>-<format>/``, written into a temp folder and renamed at the end
(complete or absent); the name of a frame's file in it."""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path
from typing import Iterator

from ..errors import OutputError
from ..temporaries import remove, sweep_stale, temp_name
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
    replaced only with ``force``). A failure or interruption leaves neither the folder nor the temp.

    The temp ``.<name>.choreo-<pid>-<token>.part`` (and the old folder's ``....old`` while it is replaced)
    carry this process's id (choreo/temporaries.py): a run killed with SIGKILL leaves one, and the next
    run in that folder sweeps it."""
    folder = check_folder_writable(folder, force)
    if folder.is_symlink() and folder.is_dir():  # replace the folder the link points to; the link stays (as OutputSet)
        folder = folder.resolve()
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        sweep_stale(folder.parent)
        tmp = folder.parent / temp_name(folder.name, "part", keep_suffix=False)
        tmp.mkdir()  # the umask's mode, as the final folder would get
    except OSError as exc:
        raise OutputError(f"{folder.parent}: cannot create the output folder ({exc.strerror or exc})") from None
    try:
        yield tmp
        old = None
        if folder.exists():
            old = folder.parent / temp_name(folder.name, "old", keep_suffix=False)
            os.replace(folder, old)
        os.replace(tmp, folder)
        if old is not None:
            remove(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def frame_name(stem: str, t: int, ext: str) -> str:
    """``<stem>_<12-digit frame><ext>``, as OpenPose names its files."""
    return f"{stem}_{t:012d}{ext}"
