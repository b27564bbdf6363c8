"""Cache entries that check themselves: a checksum, the hash of what they were made from, a schema.

A cache entry is only a faster way to get something choreo can make again, so it is never trusted:
:func:`read_entry` returns its arrays only when the schema is the one expected, the source hash is the
input's, and the checksum of the arrays matches the one recorded when it was written. Anything else (a
cut file, a poisoned entry, an old layout) is removed, a one-line note says so, and the caller makes
it again.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from pathlib import Path
from typing import Callable, Optional

import numpy as np

note_sink: Optional[Callable[[str], None]] = None  # the CLI prints these notes (library code prints nothing)


def note(text: str) -> None:
    if note_sink is not None:
        with contextlib.suppress(Exception):
            note_sink(text)


def _checksum(arrays: dict) -> str:
    digest = hashlib.sha256()
    for key in sorted(arrays):
        value = np.ascontiguousarray(arrays[key])
        digest.update(key.encode())
        digest.update(str(value.dtype).encode())
        digest.update(str(value.shape).encode())
        digest.update(value.tobytes())
    return digest.hexdigest()


def write_entry(path: "str | os.PathLike", arrays: dict, source_sha256: str, schema: str) -> None:
    """Write ``arrays`` (str -> array) as a self-checking ``.npz`` entry (atomically); a cache that cannot be
    written is only slower next time, so failures are ignored."""
    from .errors import OutputError
    from .io_utils import atomic_path

    header = {"schema": schema, "source_sha256": source_sha256, "checksum": _checksum(arrays)}
    with contextlib.suppress(OSError, OutputError):
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path, force=True) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, __entry__=np.array(json.dumps(header)), **arrays)


def read_entry(path: "str | os.PathLike", source_sha256: str, schema: str, what: str = "cache entry") -> Optional[dict]:
    """The arrays of a valid entry, or None (a missing entry; a bad one is removed, with a note)."""
    path = Path(path)
    if not path.is_file():
        return None
    reason = None
    try:
        from .io_utils import load_numpy

        with load_numpy(path, archive=True) as z:
            arrays = {k: np.asarray(z[k]) for k in z.files}
        header = json.loads(str(arrays.pop("__entry__")))
        if header.get("schema") != schema:
            reason = f"of another version ({header.get('schema')!r}, expected {schema!r})"
        elif header.get("source_sha256") != source_sha256:
            reason = "made from another file"
        elif header.get("checksum") != _checksum(arrays):
            reason = "corrupt (its checksum does not match)"
    except Exception as exc:  # noqa: BLE001 - any unreadable entry is made again
        reason = f"unreadable ({type(exc).__name__})"
    if reason is None:
        return arrays
    with contextlib.suppress(OSError):
        path.unlink()
    note(f"the {what} {path.name} was {reason}: removed, and made again")
    return None
