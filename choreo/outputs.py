"""The one way choreo puts files where the user will find them: whole, exclusively, and as a set.

Three promises, kept here for every command:

- **Exclusive create.** A finished output appears at its final name with ``os.link`` (or a directory's
  ``mkdir``), which fails when the name exists: two runs racing on one name cannot both win, and the
  loser says "already exists" instead of silently replacing the other's file. Only ``force`` replaces.
- **A set, or nothing.** The outputs of one dance (.npy, .json, .mp4, sheet, export folder) are written
  into a private staging folder beside them and moved to their final names together at the end. If any
  of them cannot be placed, those already placed are taken back and, with ``force``, the old ones put
  back: the old set stays whole.
- **No strays.** Every temporary choreo makes carries its process id in its name
  (``.<name>.choreo-<pid>-<token>.part<suffix>``, ``.choreo-<pid>-<token>.stage``, ``choreo-<pid>-<token>``
  in TMPDIR). A run sweeps the ones of its naming whose process is gone (a SIGKILL, a power cut):
  :mod:`choreo.temporaries`.
- **One maker per output while resuming.** ``generate --skip-existing`` claims each dance before it is
  made (:func:`claim`: a ``flock`` on ``.<name>.choreo-claim`` beside it, removed when released, released
  by the kernel when a run dies), so two runs resuming one batch share the work instead of both making it.
- **One commit at a time per folder.** Placing a set holds an advisory lock on each folder it goes to
  (``flock`` on the folder itself: no lock file, released when the process dies), so two runs that
  finish at the same moment cannot interleave their files into one mixed set.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Optional, Sequence

from .errors import ChoreoError, OutputError
from .temporaries import NAME_MAX, claim_name, held, private_tempdir, process_alive, sweep_stale, temp_name
from .temporaries import remove as _remove
from .temporaries import token as _token


__all__ = ["NAME_MAX", "OutputSet", "atomic_file", "atomic_files", "check_name", "claim", "check_target", "private_tempdir",
           "process_alive", "sweep_stale", "temp_name"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# ------------------------------------------------------------------------------ checks before the work


def check_name(path: "str | os.PathLike") -> Path:
    """Refuse a file name that no filesystem takes (over 255 bytes), in one plain line."""
    path = Path(path)
    n = len(path.name.encode("utf-8", "surrogateescape"))
    if n > NAME_MAX:
        raise OutputError(f"{path.name[:60]}...: file name too long ({n} bytes; a file name may have {NAME_MAX}); "
                          "choose a shorter -o or rename the input")
    return path


def _nearest_folder(path: Path) -> Path:
    existing = path.parent if str(path.parent) else Path(".")
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    return existing


def check_target(path: "str | os.PathLike", force: bool = False, folder: bool = False) -> Path:
    """Refuse, before any work, an output that exists (unless ``force``), is the wrong kind of thing, or
    cannot be made where it goes. Nothing is created."""
    path = check_name(path)
    if folder:
        if path.exists() and not path.is_dir():
            raise OutputError(f"{path}: exists and is not a folder; choose another -o")
    else:
        if path.is_dir():
            raise OutputError(f"{path}: is a directory, expected a file name")
        if path.exists() and not path.is_file():
            raise OutputError(f"{path}: exists and is not a regular file; choose another output name")
    if os.path.lexists(path) and not force:
        verb = "replace it" if folder else "overwrite"
        raise OutputError(f"{path}: already exists (use --force to {verb}, or choose another -o)")
    parent = path.parent if str(path.parent) else Path(".")
    existing = _nearest_folder(path)
    if not existing.is_dir():
        raise OutputError(f"{existing}: is not a folder, so {path} cannot be written there")
    if not os.access(existing, os.W_OK | os.X_OK):
        where = "" if existing == parent else f" ({existing}, where it would be created)"
        raise OutputError(f"{parent}: output folder is not writable{where}")
    return path


# ------------------------------------------------------------------------------------- placing files


class _Conflict(Exception):
    def __init__(self, final: Path):
        self.final = final


def _place_file(staged: Path, final: Path) -> None:
    """``staged`` at ``final``, only if ``final`` does not exist (atomic: os.link fails with EEXIST)."""
    try:
        os.link(staged, final)
    except FileExistsError:
        raise _Conflict(final) from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EMLINK, errno.EXDEV):
            raise
        # A filesystem without hard links (FAT, some network mounts): claim the name with O_EXCL, then
        # rename onto the claim (the claim is ours: nobody else can have made it).
        try:
            fd = os.open(final, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            raise _Conflict(final) from None
        os.close(fd)
        os.replace(staged, final)
        return
    with contextlib.suppress(OSError):
        os.unlink(staged)


def _place_folder(staged: Path, final: Path) -> None:
    """``staged`` (a folder) at ``final``, only if ``final`` does not exist: the ``mkdir`` is the exclusive
    claim, and a rename onto the empty folder just made is atomic."""
    try:
        os.mkdir(final)
    except FileExistsError:
        raise _Conflict(final) from None
    try:
        os.replace(staged, final)
    except BaseException:
        with contextlib.suppress(OSError):
            os.rmdir(final)
        raise


@dataclass
class _Entry:
    final: Path
    staged: Path
    folder: bool = False
    owned: Optional[Callable[[str], bool]] = None  # a folder's entries that --force may replace


def _foreign(entry: _Entry) -> list[str]:
    """The names in an existing output folder that this kind of output does not write."""
    if entry.owned is None:
        return []
    try:
        names = sorted(os.listdir(entry.final))
    except OSError:
        return []
    return [n for n in names if not entry.owned(n)]


def _commit(entries: Sequence[_Entry], force: bool, backup_dir: Callable[[Path], Path]) -> None:
    """Place every entry at its final name, or none: see :class:`OutputSet`."""
    placed: list[tuple[_Entry, Optional[Path]]] = []
    pending: Optional[tuple[Path, Path]] = None  # (old output moved away, its final) before the new one is there
    try:
        for entry in entries:
            backup = None
            if os.path.lexists(entry.final):
                if not force:
                    raise _Conflict(entry.final)
                backup = backup_dir(entry.final) / f"old-{len(placed)}"
                if entry.folder:
                    foreign = _foreign(entry)
                    if foreign:
                        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
                        raise OutputError(f"{entry.final}: holds {shown}, which choreo did not write; --force replaces "
                                          "only what choreo wrote: move them away or choose another -o")
                    os.replace(entry.final, backup)
                    pending = (backup, entry.final)
                    _place_folder(entry.staged, entry.final)
                    pending = None
                else:
                    try:  # a second name for the old file keeps it; the new one replaces it in one step
                        os.link(entry.final, backup, follow_symlinks=False)
                    except OSError:
                        os.replace(entry.final, backup)
                        pending = (backup, entry.final)
                    os.replace(entry.staged, entry.final)
                    pending = None
            else:
                try:
                    (_place_folder if entry.folder else _place_file)(entry.staged, entry.final)
                except _Conflict:
                    if not force or entry.folder:
                        raise
                    os.replace(entry.staged, entry.final)  # made meanwhile by another run: --force replaces it
            placed.append((entry, backup))
    except BaseException as exc:
        if pending is not None:  # moved away, not yet replaced: put it back first
            with contextlib.suppress(OSError):
                os.replace(*pending)
        for entry, old in reversed(placed):
            _remove(entry.final)
            if old is not None:
                with contextlib.suppress(OSError):
                    os.replace(old, entry.final)
        if isinstance(exc, _Conflict):
            raise OutputError(f"{exc.final}: already exists (another run wrote it meanwhile?); use --force to "
                              "overwrite, or choose another -o") from None
        if isinstance(exc, OSError):
            from .messages import os_error_sentence

            raise OutputError(os_error_sentence(exc, entries[min(len(placed), len(entries) - 1)].final)) from None
        raise


@contextlib.contextmanager
def _folders_locked(finals: Sequence[Path]) -> Iterator[None]:
    """An exclusive advisory lock (``flock``) on each folder the ``finals`` go to, in one order (no
    deadlock), for as long as a set is being placed: another choreo placing a set there waits. A folder
    or filesystem that takes no lock is placed unlocked (the exclusive create still refuses a clash)."""
    try:
        import fcntl
    except ImportError:  # Windows: no flock
        yield
        return
    fds = []
    try:
        for folder in sorted({os.path.realpath(f.parent if str(f.parent) else ".") for f in finals}):
            try:
                fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
            except OSError:
                continue
            fds.append(fd)
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        for fd in fds:
            os.close(fd)  # closing releases the lock


@contextlib.contextmanager
def claim(final: "str | os.PathLike") -> Iterator[bool]:
    """Claim making ``final`` (and the set it leads): yields True when this run holds the claim, False when
    another live run does (then leave it to that run). Where no claim can be made (a read-only folder, no
    ``flock``), yields True: the set's exclusive create still keeps two makers from both placing it."""
    final = Path(final)
    path = final.parent / claim_name(final.name)
    with contextlib.suppress(OSError):
        final.parent.mkdir(parents=True, exist_ok=True)  # where the set goes anyway: two runs into a new -o share it
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        except OSError:
            yield True
            return
        mine = held(fd, path)
        if mine:
            break
        os.close(fd)
        if mine is False:  # held by another run
            yield False
            return
    try:
        yield True
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)  # while it is still locked: a run that opened it meanwhile sees it gone
        os.close(fd)


def _make_folder(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        from .messages import os_error_sentence

        raise OutputError(f"cannot create the output folder: {os_error_sentence(exc, folder)}") from None


@contextlib.contextmanager
def atomic_file(path: "str | os.PathLike", force: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); on success it appears at ``path``
    exclusively (replacing an existing file only with ``force``). A failure or interruption leaves
    neither ``path`` nor the temporary."""
    with atomic_files([path], force) as (tmp,):
        yield tmp


@contextlib.contextmanager
def atomic_files(paths: Sequence["str | os.PathLike"], force: bool = False) -> Iterator[list[Path]]:
    """:func:`atomic_file` for files that belong together: all of them appear, in the order given, or none."""
    finals = [check_target(p, force) for p in paths]
    temps = []
    try:
        for final in finals:
            _make_folder(final.parent)
            sweep_stale(final.parent)
            tmp = final.parent / temp_name(final.name)
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666 & ~_umask())
            os.close(fd)
            temps.append(tmp)
        try:
            yield list(temps)
        except OSError as exc:  # a full disk while writing: the file named, in plain words
            from .messages import os_error_sentence

            raise OutputError(os_error_sentence(exc, None if exc.filename else finals[0])) from None
        backups: dict[Path, Path] = {}

        def backup_dir(final: Path) -> Path:
            if final.parent not in backups:
                folder = final.parent / temp_name("backup", "old")
                folder.mkdir()
                backups[final.parent] = folder
            return backups[final.parent]

        try:
            with _folders_locked(finals):
                _commit([_Entry(f, t) for f, t in zip(finals, temps)], force, backup_dir)
        finally:
            for folder in backups.values():
                shutil.rmtree(folder, ignore_errors=True)
    finally:
        for tmp in temps:
            with contextlib.suppress(OSError):
                tmp.unlink()


# ------------------------------------------------------------------------------------- output sets


@dataclass
class OutputSet:
    """The outputs of one job (one dance: .npy, .json, .mp4, sheet, export folder), written together.

    ``out.file(final)`` / ``out.folder(final)`` return where to write each one now: a path with the same
    name inside a private staging folder beside it (so formats picked from the name, and names written
    inside files, stay right). :meth:`commit` moves them all to their final names (see the module
    docstring); leaving the ``with`` block by an exception or a signal removes the staging folder and
    leaves the finals as they were. ``force`` replaces an existing output (a folder only when everything
    in it is of the kind ``owned`` names); without it an existing output fails the set, even one made by
    a run racing this one.
    """

    force: bool = False
    resume: bool = False  # --skip-existing: an incomplete old set is replaced; a complete one (made meanwhile) is kept
    _entries: list[_Entry] = field(default_factory=list)
    _stages: dict[Path, Path] = field(default_factory=dict)
    _committed: bool = False

    def _stage(self, parent: Path) -> Path:
        _make_folder(parent)  # made first, so that one folder has one key however its path is written ("../out")
        key = parent.resolve()
        if key not in self._stages:
            sweep_stale(parent)
            stage = parent / f".choreo-{os.getpid()}-{_token()}.stage"
            try:
                stage.mkdir()
            except OSError as exc:
                from .messages import os_error_sentence

                raise OutputError(os_error_sentence(exc, parent)) from None
            self._stages[key] = stage
        return self._stages[key]

    def _claimed(self, final: Path) -> None:
        for entry in self._entries:
            if entry.final.absolute() == final.absolute():
                raise OutputError(f"{final}: named twice among the outputs of one job")

    def file(self, final: "str | os.PathLike") -> Path:
        final = check_target(final, self.force or self.resume)
        self._claimed(final)
        staged = self._stage(final.parent) / final.name
        self._entries.append(_Entry(final, staged))
        return staged

    def folder(self, final: "str | os.PathLike", owned: Optional[Callable[[str], bool]] = None) -> Path:
        """A folder output; the staged path is not created (writers that make their folder atomically
        make it). ``owned(name)``: whether an entry of an existing folder is one this output writes."""
        final = Path(final)
        name = final.name  # the name the writer gives its folder, also when the final is a link
        if final.is_symlink() and final.is_dir():  # replace the folder the link points to; the link stays
            final = final.resolve()
        final = check_target(final, self.force or self.resume, folder=True)
        self._claimed(final)
        staged = self._stage(final.parent) / name
        self._entries.append(_Entry(final, staged, folder=True, owned=owned))
        return staged

    def stage_dir(self, final: "str | os.PathLike") -> Path:
        """The staging folder of ``final``'s folder (for a writer that derives its own name in a folder)."""
        return self._stage(Path(final).parent)

    @property
    def finals(self) -> list[Path]:
        return [e.final for e in self._entries]

    def complete(self) -> bool:
        """Whether every final output exists already (made by another run meanwhile)."""
        return bool(self._entries) and all(os.path.lexists(e.final) for e in self._entries)

    def commit(self) -> Optional[list[Path]]:
        """Move every staged output to its final name, in the order they were named, or none (OutputError).

        With ``resume``, a set that another run completed meanwhile is kept as it is: -> None."""
        missing = [e.staged for e in self._entries if not os.path.lexists(e.staged)]
        if missing:
            raise OutputError(f"{missing[0].name}: was not written")
        try:
            with _folders_locked(self.finals):  # the check and the placing as one step among choreo runs
                force = self.force
                if self.resume and not force:
                    if self.complete():
                        return None  # another run completed it meanwhile: kept as it is
                    force = True  # what is there is an incomplete set (an older run that failed): replaced
                _commit(self._entries, force, lambda final: self._stage(final.parent))
        finally:
            self.discard()
        self._committed = True
        return self.finals

    def discard(self) -> None:
        for stage in self._stages.values():
            shutil.rmtree(stage, ignore_errors=True)
        self._stages.clear()

    def __enter__(self) -> "OutputSet":
        return self

    def __exit__(self, kind, exc, tb) -> None:
        stages = list(self._stages.values())
        self.discard()
        if isinstance(exc, ChoreoError):  # a writer's message names its staged file: name the output instead
            text = original = str(exc)
            for entry in sorted(self._entries, key=lambda e: -len(str(e.staged))):
                text = text.replace(str(entry.staged), str(entry.final))
            for stage in stages:
                text = text.replace(str(stage), str(stage.parent))
            if text != original:
                raise type(exc)(text) from None
        if isinstance(exc, OSError) and not isinstance(exc, _Conflict):  # writing a staged output failed
            from .messages import os_error_sentence

            where = exc.filename
            if where is not None:  # name the output, not its staging folder
                for entry in self._entries:
                    if str(where).startswith(str(entry.staged)):
                        where = entry.final
                exc.filename = None
            where = where or (self._entries[-1].final if self._entries else None)
            raise OutputError(os_error_sentence(exc, where)) from None
