"""Small file helpers shared by every writer: atomic writes and overwrite protection."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .errors import OutputError


def update_sha256(digest, path: str | os.PathLike, chunk: int = 1 << 20):
    """Feed a file's bytes into ``digest`` block by block (bounded memory); returns ``digest``."""
    with open(path, "rb") as f:
        while block := f.read(chunk):
            digest.update(block)
    return digest


def sha256_file(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes: the one hasher behind the registry, style files and caches."""
    import hashlib

    return update_sha256(hashlib.sha256(), path).hexdigest()


def clip_hash(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a coach clip, a file or a folder (OpenPose: one JSON per frame): every file's name
    and bytes in sorted order. Style files record it for each clip they were fitted from."""
    import hashlib

    path = Path(path)
    digest = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for file in files:
        digest.update(file.name.encode())
        update_sha256(digest, file)
    return digest.hexdigest()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_writable(path: str | os.PathLike, force: bool = False) -> Path:
    """Refuse to overwrite an existing file unless ``force``; make sure its folder can be made and written.

    Nothing is created here (a refused or failed run leaves no empty folder behind): the folder is made
    by :func:`atomic_path` when the file is written.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a directory, expected a file name")
    if path.exists() and not path.is_file():
        raise OutputError(f"{path}: exists and is not a regular file; choose another output name")
    if path.exists() and not force:
        raise OutputError(f"{path}: already exists (use --force to overwrite, or choose another -o)")
    parent = path.parent if str(path.parent) else Path(".")
    existing = parent
    while not existing.exists() and existing != existing.parent:  # the nearest folder that exists
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{existing}: is not a folder, so {path} cannot be written there")
    if not os.access(existing, os.W_OK | os.X_OK):
        where = "" if existing == parent else f" ({existing}, where it would be created)"
        raise OutputError(f"{parent}: output folder is not writable{where}")
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    An interrupted or failed write leaves no file at ``path`` (and no temp file behind), so a
    half-written output can never look finished. The temp name keeps the suffix, so writers that
    pick a format from the extension (numpy, OpenCV, ffmpeg) still work.
    """
    path = check_writable(path, force)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{path.parent}: cannot create output folder ({exc.strerror or exc})") from None
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".part{path.suffix}", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual mode
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise


@contextlib.contextmanager
def atomic_paths(paths: list[str | os.PathLike], force: bool = False) -> Iterator[list[Path]]:
    """:func:`atomic_path` for files that belong together: yields one temp path per path; on success
    they are renamed in the given order (put the file that marks "finished" last); any failure leaves
    none of them and no temp file behind."""
    with contextlib.ExitStack() as stack:
        temps = [stack.enter_context(atomic_path(p, force)) for p in reversed(paths)]  # exits run LIFO
        yield temps[::-1]


def write_npy(path: Path, array: np.ndarray) -> None:
    with open(path, "wb") as f:
        np.save(f, array)


def write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(obj, indent=2, sort_keys=False) + "\n")


def save_npy(path: str | os.PathLike, array: np.ndarray, force: bool = False) -> Path:
    with atomic_path(path, force) as tmp:
        write_npy(tmp, array)
    return Path(path)


def save_npz(path: str | os.PathLike, force: bool = False, **arrays: Any) -> Path:
    with atomic_path(path, force) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
    return Path(path)


def save_json(path: str | os.PathLike, obj: Any, force: bool = False) -> Path:
    with atomic_path(path, force) as tmp:
        write_json(tmp, obj)
    return Path(path)


_NUMPY_MAGIC = (b"\x93NUMPY", b"PK\x03\x04", b"PK\x05\x06")  # .npy header; .npz = a zip (or an empty one)


def load_numpy(path: str | os.PathLike, archive: bool | None = None):
    """``np.load(path, allow_pickle=False)`` that says what is wrong with a file that is not NumPy's.

    numpy reads anything without a .npy/.npz header as a pickle and, as pickles are refused, blames
    "pickled (object) data" and suggests loading it unsafely; here such a file (text renamed to .npy,
    an empty file) raises ``ValueError("empty file")`` or ``ValueError("not a NumPy .npy/.npz file ...")``
    instead. ``archive=True`` / ``False`` also insists on an .npz / a .npy. Callers turn OSError and
    ValueError into their own ChoreoError naming the file.
    """
    with open(path, "rb") as f:
        head = f.read(6)
    if not head:
        raise ValueError("empty file")
    if not head.startswith(_NUMPY_MAGIC):
        raise ValueError("not a NumPy .npy/.npz file: it has no NumPy header")
    is_archive = not head.startswith(_NUMPY_MAGIC[0])
    if archive is not None and archive != is_archive:
        raise ValueError("a .npz archive, expected a .npy array" if is_archive else "a .npy array, expected a .npz archive")
    return np.load(path, allow_pickle=False)
