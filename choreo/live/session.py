"""One live run: a source's audio through the dancer to the outputs (the page, OSC, the record), with a
status line and keys in the terminal. ``choreo live`` is this, with its options checked first."""

from __future__ import annotations

import contextlib
import os
import sys
import time
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from ..constants import FPS

KEYS_HELP = "keys: n/p next/previous style, m a quarter of the way to the next style (a mix), +/- style strength, q quit"


class Keys:
    """Single key presses from the terminal (cbreak mode, restored on exit); nothing when stdin is not a
    terminal or carries the audio."""

    def __init__(self, enabled: bool):
        self.fd = None
        if not enabled or not sys.stdin.isatty() or os.name != "posix":
            return
        import termios
        import tty

        self.fd = sys.stdin.fileno()
        self.saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)

    def read(self) -> str:
        if self.fd is None:
            return ""
        import select

        chars = ""
        while select.select([self.fd], [], [], 0)[0]:
            chars += os.read(self.fd, 32).decode(errors="ignore")
        return chars

    def close(self) -> None:
        if self.fd is not None:
            import termios

            termios.tcsetattr(self.fd, termios.TCSADRAIN, self.saved)
            self.fd = None


def status_text(status: dict, frames: int) -> str:
    """The terminal's status line: tempo, beat lock, latency, style."""
    lock = "locked" if status.get("locked") else "listening"
    strength = f" x{status.get('strength', 1):g}" if status.get("strength", 1) != 1 else ""
    return (f"{frames / FPS:6.1f} s  {status.get('tempo', 0):5.1f} BPM  {lock:9s}  latency {status.get('latency_ms', 0):5.1f} ms  "
            f"style {status.get('style', '?')}{strength}")


class Session:
    """``dancer`` danced to ``source`` into ``sinks`` (objects with ``send(frame)``); ``seconds`` stops it
    early; ``on_status(text)`` gets the status line a few times a second; ``styles`` are what n/p cycle."""

    def __init__(self, dancer, source, sinks: Sequence = (), *, seconds: Optional[float] = None, keys: bool = False,
                 on_status: Optional[Callable[[str], None]] = None, styles: Sequence[str] = ()):
        self.dancer, self.source, self.sinks = dancer, source, list(sinks)
        self.seconds, self.on_status, self.styles = seconds, on_status, list(styles)
        self.keys = Keys(keys)
        self.poses: list[np.ndarray] = []
        self.late = 0  # frames given later than their time (real-time pace only)
        self.quit = False
        self.wall_start = 0.0
        self._mixing: Optional[tuple[str, str, float]] = None  # the m key's mix in progress: (from, to, weight)

    def _key(self, chars: str) -> None:
        d = self.dancer
        for c in chars:
            if c == "q":
                self.quit = True
            elif c in "+=-_":
                d.control({"strength": max(0.0, round(d.strength + (0.25 if c in "+=" else -0.25), 2))})
            elif c in "np" and self.styles:
                name = self._mixing[0] if self._mixing else d.style_label if d.style_label in self.styles else self.styles[0]
                step = 1 if c == "n" else -1
                self._mixing = None
                d.control({"style": self.styles[(self.styles.index(name) + step) % len(self.styles)]})
            elif c == "m" and len(self.styles) > 1:
                d.control(self.mix_step())

    def mix_step(self) -> dict:
        """The control of the m key: the dance a quarter of the way from its style to the next one in
        ``styles``, as a mix (``a=0.75,b=0.25``, then 0.5/0.5, 0.25/0.75), and then the next style itself."""
        d = self.dancer
        if self._mixing is None:
            name = d.style_label if d.style_label in self.styles else self.styles[0]
            self._mixing = (name, self.styles[(self.styles.index(name) + 1) % len(self.styles)], 0.0)
        a, b, w = self._mixing
        w += 0.25
        if w >= 1.0:
            self._mixing = None
            return {"style": b}
        self._mixing = (a, b, w)
        return {"mix": f"{a}={1 - w:g},{b}={w:g}"}

    def run(self) -> dict:
        """Dance until the source ends, ``seconds`` have passed, or q; the summary of the run."""
        last_status = 0.0
        self.wall_start = time.perf_counter()
        limit = int(self.seconds * FPS) if self.seconds else None
        try:
            for block in self.source:
                for frame in self.dancer.push(block):
                    if limit is not None and frame.index >= limit:
                        self.quit = True
                        break
                    self.poses.append(frame.pose)
                    for sink in self.sinks:
                        sink.send(frame)
                    if frame.status.get("latency_ms", 0) > 1000.0 / FPS:
                        self.late += 1
                now = time.perf_counter()
                if self.on_status is not None and now - last_status > 0.25 and self.poses:
                    self.on_status(status_text(frame.status, len(self.poses)))
                    last_status = now
                self._key(self.keys.read())
                if self.quit:
                    break
        finally:
            self.keys.close()
            with contextlib.suppress(Exception):
                self.source.close()
        return self.summary()

    def summary(self) -> dict:
        latency = np.asarray(self.dancer.latency_ms) if self.dancer.latency_ms else np.zeros(1)
        return {"frames": len(self.poses), "seconds": round(len(self.poses) / FPS, 2),
                "wall_seconds": round(time.perf_counter() - self.wall_start, 2),
                "latency_p95_ms": round(float(np.percentile(latency, 95)), 2), "late_frames": self.late}

    def record(self, path: Path, force: bool = False, song: Optional[Path] = None) -> list[Path]:
        """Write the dance as danced: ``path`` (.npy) and its .json, and ``<stem>.wav`` of the audio heard when
        the source was a stream or the mic (``song``: the file danced to, named in the .json otherwise)."""
        from ..io_utils import write_json, write_npy
        from ..outputs import atomic_files

        path = Path(path)
        poses = np.stack(self.poses) if self.poses else np.zeros((0, 21, 2), np.float32)
        meta = self.dancer.metadata()
        meta["frames"] = int(len(poses))
        recorded = getattr(self.source, "recorded", None)
        targets = [path.with_suffix(".json"), path]
        if recorded is not None:
            wav = path.with_suffix(".wav")
            targets.insert(0, wav)
            meta["song"] = wav.name
        elif song is not None:
            meta["song"] = str(Path(song).resolve())
        with atomic_files(targets, force) as temps:
            if recorded is not None:
                import soundfile

                audio = recorded.audio()[: int(round(len(poses) / FPS * self.source.sr))]
                soundfile.write(str(temps[0]), audio, self.source.sr, format="WAV", subtype="FLOAT")
            write_json(temps[-2], meta)
            write_npy(temps[-1], poses.astype(np.float32))
        return targets
