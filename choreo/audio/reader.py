"""Songs' music features read in a second process, ahead of the dances that need them.

Reading a song (decoding, resampling, librosa's features) keeps one core busy for about 2 s for a
3-minute song, while the other core would sit idle: the model is loading, or the previous song's video
is being encoded. :class:`MusicReader` forks one helper process at the start; :meth:`MusicReader.ahead`
queues a song there, and :meth:`MusicReader.read` returns its features (the same
:class:`~choreo.audio.MusicFeatures` as ``read_music(song)`` in this process), passing on its progress
and its errors (an :class:`~choreo.errors.AudioError` stays one). Where no helper can run (not
Linux, one core, other threads running in this process, or the helper died), songs are simply read
here.

The helper ignores Ctrl-C (the main process handles it and ends the helper), and ends by itself when
the main process goes away.
"""

from __future__ import annotations

import importlib
import itertools
import multiprocessing
import pickle
import signal
import sys
import threading
from pathlib import Path
from typing import Callable, Optional

from ..media import usable_cores

Progress = Optional[Callable[[int, int], None]]

# Modules that both processes import anyway (librosa's features here, the motion metrics of the model
# there): imported before the fork, they are loaded once instead of twice (0.6 s of the helper's ~2.5 s).
SHARED_MODULES = ("scipy.signal", "scipy.ndimage")


def _serve(conn, parent_end, read_music, add_harmony) -> None:
    """The helper's loop. In: (id, "read", song, harmony) with harmony True, False or None (not known yet:
    read without it, and keep the result for a later (id, "harmony", read id, None)). Out, tagged with the
    request's id: ("progress", id, done, total)... then ("done", id, features) or ("error", id, exception).

    Every message to the helper is small, so the main process never blocks sending while the helper
    blocks sending it a result (both pipe buffers full: a deadlock)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    parent_end.close()  # else the helper holds the main process's end open and never sees it go away
    kept: dict[int, object] = {}  # the latest result read with harmony unknown, for a harmony request
    while True:
        try:
            ident, kind, what, harmony = conn.recv()
        except (EOFError, OSError):  # the main process is gone
            return
        try:
            def progress(done, total, ident=ident):
                conn.send(("progress", ident, done, total))

            if kind == "read":
                music = read_music(what, progress=progress, harmony=bool(harmony))
                if harmony is None:
                    kept.clear()
                    kept[ident] = music
            else:
                if what not in kept:
                    raise LookupError(f"request {what} is not kept here")
                music = add_harmony(kept.pop(what), progress=progress)
            conn.send(("done", ident, music))
        except (BrokenPipeError, ConnectionResetError):  # the main process is gone
            return
        except BaseException as exc:  # noqa: BLE001 - every failure goes back to the main process
            try:
                conn.send(("error", ident, _picklable(exc, what)))
            except OSError:  # the main process is gone
                return


def _picklable(exc: BaseException, what) -> BaseException:
    """``exc`` if it survives the pipe, else a RuntimeError that says what it was."""
    try:
        pickle.dumps(exc)
        return exc
    except Exception:  # noqa: BLE001 - any exception that cannot be pickled
        return RuntimeError(f"{what}: {type(exc).__name__}: {exc}")


class MusicReader:
    """``read_music(song, progress=, harmony=)`` run in a second process, one or more songs ahead.

    A song queued with :meth:`ahead` is read there; :meth:`read` waits for it (a song never queued is
    read in this process). A song queued with ``harmony=None`` (before the model was known) and read with
    harmony gets its chroma and pitch from ``add_harmony(features, progress=)``, in the helper too. Use it
    as a context manager (or call :meth:`close`): the helper is ended.
    """

    def __init__(self, read_music: Callable, add_harmony: Optional[Callable] = None, enabled: Optional[bool] = None):
        self._read, self._add_harmony = read_music, add_harmony
        self._queued: dict[Path, int] = {}  # song -> id of its read request
        self._results: dict[int, tuple[str, object]] = {}  # id -> ("done" | "error", value), not yet asked for
        self._ids = itertools.count()
        self._proc = self._conn = None
        if enabled is None:  # fork only a process without other threads (a Python-level check), on Linux:
            # macOS's system libraries are not fork-safe (Python itself starts processes by spawning there)
            enabled = sys.platform.startswith("linux") and usable_cores() >= 2 and threading.active_count() == 1
        if enabled and "fork" in multiprocessing.get_all_start_methods():
            for module in SHARED_MODULES:  # imported once, for both processes
                importlib.import_module(module)
            context = multiprocessing.get_context("fork")  # the helper starts in ms, with choreo already imported
            self._conn, child = context.Pipe()
            self._proc = context.Process(target=_serve, args=(child, self._conn, read_music, add_harmony),
                                         name="choreo-music", daemon=True)  # fmt: skip
            self._proc.start()
            child.close()

    @property
    def running(self) -> bool:
        return self._proc is not None

    def is_queued(self, song) -> bool:
        """Whether ``song`` is being read (or was read) in the helper and not yet asked for."""
        return Path(song) in self._queued

    def ahead(self, song, harmony: Optional[bool] = True) -> None:
        """Start reading ``song`` in the helper (a no-op without one, or when it is queued already).
        ``harmony=None``: not known yet (the model is still loading): the rhythm channels now, and the
        harmony later in the helper if :meth:`read` asks for it."""
        song = Path(song)
        if song not in self._queued:
            ident = self._send("read", str(song), harmony)
            if ident is not None:
                self._queued[song] = ident

    def read(self, song, progress: Progress = None, harmony: bool = True):
        """The features of ``song``: from the helper when it was queued there, else read here."""
        song = Path(song)
        ident = self._queued.pop(song, None)
        if ident is not None:
            result = self._wait(ident, progress)
            if result is not None:  # else the helper died: read here
                music = self._value(result)
                if harmony and not getattr(music, "harmony", True):
                    return self._harmony(ident, music, progress)
                return music
        return self._read(song, progress=progress, harmony=harmony)

    def _harmony(self, read_ident: int, music, progress: Progress):
        """``music`` completed with its harmony: in the helper, which kept it (read with harmony None) and
        has librosa loaded; else here."""
        if self._add_harmony is None:
            raise ValueError("MusicReader: a song read without harmony, and no add_harmony to complete it")
        ident = self._send("harmony", read_ident, None)
        if ident is not None:
            result = self._wait(ident, progress)
            if result is not None and not (result[0] == "error" and isinstance(result[1], LookupError)):
                return self._value(result)
        return self._add_harmony(music, progress=progress)

    @staticmethod
    def _value(result):
        kind, value = result
        if kind == "error":
            raise value
        return value

    def _send(self, kind: str, what, harmony: Optional[bool]) -> Optional[int]:
        if self._proc is None:
            return None
        ident = next(self._ids)
        try:
            self._conn.send((ident, kind, what, harmony))
        except OSError:
            self._stop()
            return None
        return ident

    def _wait(self, ident: int, progress: Progress):
        """The result of request ``ident`` (keeping others that arrive first), or None if the helper died."""
        try:
            while ident not in self._results:
                message = self._conn.recv()
                if message[0] == "progress":
                    if progress and message[1] == ident:
                        progress(message[2], message[3])
                    continue
                self._results[message[1]] = (message[0], message[2])
        except (EOFError, OSError):
            self._stop()
            return None
        return self._results.pop(ident)

    def _stop(self) -> None:
        proc, self._proc = self._proc, None
        self._queued.clear()
        self._results.clear()
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if proc is not None:
            if proc.is_alive():
                proc.terminate()
                proc.join(2)
                if proc.is_alive():
                    proc.kill()
                    proc.join()
            proc.close()

    def close(self) -> None:
        self._stop()

    def __enter__(self) -> "MusicReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
