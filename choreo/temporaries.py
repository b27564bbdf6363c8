"""choreo's temporaries: named for the process that made them, and swept once it is gone.

Every temporary choreo makes carries its process id in its name:

- beside an output: ``.<name>.choreo-<pid>-<token>.part<suffix>`` (a file being written),
  ``.choreo-<pid>-<token>.stage`` (a set being staged), ``.<name>.choreo-<pid>-<token>.old`` (an old
  output kept until the new one is in place);
- in TMPDIR: ``choreo-<pid>-<token>`` and ``choreo-<pid>-<token>-<purpose>`` (a command's private
  TMPDIR, the parts of a video, a soundtrack, MediaPipe's model copy).

A run sweeps the ones of this naming whose process is gone (a SIGKILL, a power cut). A claim on making an
output, ``.<name>.choreo-claim`` (``choreo generate --skip-existing``: :func:`choreo.outputs.claim`), has
no pid: it is an advisory lock (``flock``), held while its run lives; one nobody holds is swept. Older choreo
versions named their temporaries without a pid (``.<stem>.<8 random>.part<suffix>``, the same with
``.part`` / ``.old`` for folders, ``choreo-parts-*``, ``choreo-soundtrack-*``, ``choreo-pose-*`` in
TMPDIR); nothing can say whether a process still owns one, so those are swept once nothing in them
has changed for :data:`LEGACY_QUIET_SECONDS`.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import tempfile
import time
from pathlib import Path
from typing import Iterator, Optional

NAME_MAX = 255  # bytes of one file name on every filesystem choreo is used on (ext4, APFS, NTFS: 255)
LEGACY_QUIET_SECONDS = 6 * 3600  # a pid-less temporary untouched this long belongs to no running choreo

# The names of choreo's own temporaries: the pid is the first group that matched.
_OWN_TEMP = re.compile(r"^\..*\.choreo-(\d+)-[0-9a-z]+\.(?:part|stage|old)(?:\.[^/]*)?$|^\.choreo-(\d+)-[0-9a-z]+\.(?:stage|part)$")
_OWN_TMPDIR = re.compile(r"^choreo-(\d+)-[0-9a-z]+(?:-[a-z]+)?$")
# Older choreo versions (before the pid was in the name): tempfile's 8 random characters (never all
# digits here, so that a user's ``.notes.20241201.old`` is not taken for one); ``.old`` was only a folder.
_LEGACY_PART = re.compile(r"^\..+\.(?!\d{8}\.)[a-z0-9_]{8}\.part(?:\.[A-Za-z0-9]{1,8})?$")
_LEGACY_OLD = re.compile(r"^\..+\.(?!\d{8}\.)[a-z0-9_]{8}\.old$")
_CLAIM = re.compile(r"^\..+\.choreo-claim$")
_LEGACY_TMPDIR = re.compile(r"^choreo-(?:parts|soundtrack|pose)-[a-z0-9_]{8}$")


def token() -> str:
    return secrets.token_hex(4)


def temp_name(name: str, kind: str = "part", keep_suffix: bool = True) -> str:
    """``.<stem>.choreo-<pid>-<token>.<kind><suffix>`` for a final file name: hidden, owned by this process,
    with the final suffix kept (numpy, OpenCV and ffmpeg pick the format from it), never longer than a
    file name may be (a long stem is shortened). ``keep_suffix`` False (a folder): the whole name is the stem."""
    path = Path(name)
    suffix = path.suffix if keep_suffix and len(path.suffix) <= 16 else ""
    stem = path.name[: len(path.name) - len(suffix)] if suffix else path.name
    tail = f".choreo-{os.getpid()}-{token()}.{kind}{suffix}"
    room = NAME_MAX - len(tail.encode()) - 1
    stem_bytes = stem.encode()[:max(room, 1)].decode("utf-8", "ignore")
    return f".{stem_bytes}{tail}"


def claim_name(name: str) -> str:
    """``.<name>.choreo-claim``: the claim on making the output ``name`` (a long name is shortened)."""
    tail = ".choreo-claim"
    room = NAME_MAX - len(tail.encode()) - 1
    return f".{name.encode()[:room].decode('utf-8', 'ignore')}{tail}"


def held(fd: int, path: "str | os.PathLike") -> "bool | None":
    """Take the claim lock on the open file ``fd`` (of ``path``) without waiting: True when it is ours (or
    cannot be taken at all: no ``flock`` here), False when another process holds it, None when ``path`` no
    longer names that file (its holder removed it between our open and our lock: open it again)."""
    import errno

    try:
        import fcntl
    except ImportError:  # Windows
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        return False if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES) else True
    try:
        mine, there = os.fstat(fd), os.stat(path, follow_symlinks=False)
    except OSError:
        return None
    return True if (mine.st_dev, mine.st_ino) == (there.st_dev, there.st_ino) else None


def _unclaimed(path: str) -> bool:
    """Whether the claim file ``path`` is held by no process (then it is removed here, under its lock)."""
    try:
        fd = os.open(path, os.O_RDWR)
    except OSError:
        return False
    try:
        if held(fd, path) is not True:
            return False
        os.unlink(path)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


def process_alive(pid: int) -> bool:
    """Whether a process with this id runs on this machine (another user's counts as alive)."""
    if pid <= 0:
        return False
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # PermissionError: another user's process
        return True
    return True


def remove(path: Path) -> None:
    with contextlib.suppress(OSError):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink()


def _last_change(entry: os.DirEntry) -> float:
    """The newest mtime of ``entry`` and, for a folder, of what is directly in it (a file growing in a
    folder does not touch the folder's own mtime)."""
    try:
        newest = entry.stat(follow_symlinks=False).st_mtime
        if entry.is_dir(follow_symlinks=False):
            with os.scandir(entry.path) as inside:
                for child in inside:
                    with contextlib.suppress(OSError):
                        newest = max(newest, child.stat(follow_symlinks=False).st_mtime)
    except OSError:
        return time.time()  # cannot tell: treat it as in use
    return newest


def _legacy(entry: os.DirEntry) -> bool:
    """A temporary of an older choreo's naming (see the module docstring)."""
    name = entry.name
    if _LEGACY_PART.match(name):
        return True
    with contextlib.suppress(OSError):
        folder = entry.is_dir(follow_symlinks=False)
        return folder and (_LEGACY_OLD.match(name) is not None or _LEGACY_TMPDIR.match(name) is not None)
    return False


_swept: set[str] = set()


def sweep_stale(folder: "str | os.PathLike", again: bool = False) -> list[Path]:
    """Remove the temporaries of choreo's naming in ``folder`` whose process is gone; -> what was removed.

    Only names that choreo makes are looked at, and only ones whose recorded process no longer runs: a
    temporary of a run going on right now (here or in another terminal) is never touched. Pid-less names
    of older versions go once untouched for :data:`LEGACY_QUIET_SECONDS`. Each folder is swept once per
    process unless ``again``."""
    folder = Path(folder)
    key = str(folder.resolve()) if folder.exists() else str(folder)
    if key in _swept and not again:
        return []
    _swept.add(key)
    removed = []
    try:
        with os.scandir(folder) as scan:
            entries = list(scan)
    except OSError:
        return []
    now = time.time()
    for entry in entries:
        if _CLAIM.match(entry.name):
            if _unclaimed(entry.path):
                removed.append(Path(entry.path))
            continue
        m = _OWN_TEMP.match(entry.name) or _OWN_TMPDIR.match(entry.name)
        if m:
            if process_alive(int(next(g for g in m.groups() if g is not None))):
                continue
        elif _legacy(entry):
            if now - _last_change(entry) < LEGACY_QUIET_SECONDS:
                continue
        else:
            continue
        remove(Path(entry.path))
        removed.append(Path(entry.path))
    return removed


def temporary_folder(purpose: str, parent: "str | os.PathLike | None" = None) -> Path:
    """A new folder ``choreo-<pid>-<token>-<purpose>`` in ``parent`` (default: TMPDIR), this process's to
    remove (a killed run's is swept by the next)."""
    base = Path(parent) if parent is not None else Path(tempfile.gettempdir())
    sweep_stale(base)
    while True:
        folder = base / f"choreo-{os.getpid()}-{token()}-{purpose}"
        try:
            folder.mkdir(mode=0o700)
            return folder
        except FileExistsError:
            continue


class TemporaryFolder:
    """:func:`temporary_folder` as ``tempfile.TemporaryDirectory`` is used: ``.name``, ``cleanup()``, ``with``."""

    def __init__(self, purpose: str, parent: "str | os.PathLike | None" = None):
        self.path = temporary_folder(purpose, parent)
        self.name = str(self.path)

    def cleanup(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self) -> str:
        return self.name

    def __exit__(self, *exc) -> None:
        self.cleanup()


@contextlib.contextmanager
def private_tempdir() -> Iterator[Optional[Path]]:
    """Every temporary of this command (choreo's, ffmpeg's, a helper process's) in one folder of this
    process, ``$TMPDIR/choreo-<pid>-<token>``, removed at the end; the folders of runs that were killed
    are swept at the start."""
    base = Path(tempfile.gettempdir())
    sweep_stale(base)
    try:
        folder = base / f"choreo-{os.getpid()}-{token()}"
        folder.mkdir(mode=0o700)
    except OSError:
        yield None  # TMPDIR is not writable: the commands say so where they need it
        return
    saved_tempdir, saved_env = tempfile.tempdir, os.environ.get("TMPDIR")
    tempfile.tempdir = str(folder)
    os.environ["TMPDIR"] = str(folder)
    try:
        yield folder
    finally:
        tempfile.tempdir = saved_tempdir
        if saved_env is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = saved_env
        shutil.rmtree(folder, ignore_errors=True)
