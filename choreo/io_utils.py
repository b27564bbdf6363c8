"""Small file helpers shared by every writer: atomic writes and overwrite protection."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .errors import OutputError  # noqa: F401 - callers import it from here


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


def check_writable(path: str | os.PathLike, force: bool = False) -> Path:
    """Refuse to overwrite an existing file unless ``force``; make sure its folder can be made and written.

    Nothing is created here (a refused or failed run leaves no empty folder behind): the folder is made
    when the file is written. See :func:`choreo.outputs.check_target`."""
    from .outputs import check_target

    return check_target(path, force)


def atomic_path(path: str | os.PathLike, force: bool = False):
    """A context manager yielding a temporary path beside ``path``; on success the file appears at
    ``path`` exclusively (an existing one is replaced only with ``force``, also when another run made
    it meanwhile). An interrupted or failed write leaves neither. The temp name keeps the suffix, so
    writers that pick a format from the extension (numpy, OpenCV, ffmpeg) still work; it carries this
    process's id, so a killed run's leftover is swept by the next (:mod:`choreo.outputs`)."""
    from .outputs import atomic_file

    return atomic_file(path, force)


def atomic_paths(paths: list[str | os.PathLike], force: bool = False):
    """:func:`atomic_path` for files that belong together: yields one temp path per path; on success all
    of them appear, in the given order (put the file that marks "finished" last), or none of them."""
    from .outputs import atomic_files

    return atomic_files(paths, force)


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
    from .errors import ChoreoError
    from .inputs import check_arrays

    check_arrays(path, ChoreoError)  # a regular file whose arrays fit the cap, or one line saying why not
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
