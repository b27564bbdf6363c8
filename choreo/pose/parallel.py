"""Running the two passes of a video's pose extraction on the free cores: how many threads, the parts a
pass is cut into, one progress counter for all threads (:mod:`.extract` uses them)."""

from __future__ import annotations

import os
import threading
import time

PARTS = 2  # a pass is always cut into this many parts (more with $CHOREO_VIDEO_WORKERS above it)


def workers() -> int:
    """Threads for the two passes: one per free core, at most 2 (``$CHOREO_VIDEO_WORKERS`` overrides).
    MediaPipe runs its models without Python's lock, so each thread keeps a core busy; a core that other
    programs keep busy is not free, and two threads on one core are slower than one."""
    try:
        return max(1, int(os.environ["CHOREO_VIDEO_WORKERS"]))
    except (KeyError, ValueError):
        pass
    cores = os.cpu_count() or 1
    return max(1, min(2, cores, int(round(cores - _busy_cores()))))


def _busy_cores(seconds: float = 0.2) -> float:
    """How many cores other programs keep busy now: /proc/stat sampled over ``seconds`` while this
    process sleeps (elsewhere, or if /proc cannot be read: the 1-minute load average)."""
    def sample() -> tuple[int, int]:
        with open("/proc/stat") as f:
            values = [int(v) for v in f.readline().split()[1:]]
        idle = values[3] + (values[4] if len(values) > 4 else 0)  # idle + iowait
        return sum(values) - idle, sum(values)

    try:
        busy0, total0 = sample()
        time.sleep(seconds)
        busy1, total1 = sample()
        return (busy1 - busy0) / max(total1 - total0, 1) * (os.cpu_count() or 1)
    except (OSError, ValueError, IndexError):
        try:
            return os.getloadavg()[0]
        except (AttributeError, OSError):
            return 0.0


class _Counter:
    """Frames done by all threads, reported as one progress stage."""

    def __init__(self, progress, stage: str, total: int):  # progress: extract's StageProgress, or None
        self.progress, self.stage, self.total, self.done = progress, stage, total, 0
        self.lock = threading.Lock()

    def add(self, n: int = 1) -> None:
        if self.progress is None:
            return
        with self.lock:
            self.done += n
            self.progress(self.stage, self.done, max(self.total, self.done))


def _segments(first: int, stop: int, n: int, align: int = 1) -> list[tuple[int, int]]:
    """``[first, stop)`` cut into ``n`` contiguous parts (boundaries on multiples of ``align`` from ``first``)."""
    cuts = [first + int(round((stop - first) * i / n / align)) * align for i in range(n)] + [stop]
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


def _parts(threads: int) -> int:
    """Parts a pass is cut into: never fewer than :data:`PARTS`, whatever the free cores, so that the
    poses of a video do not depend on how busy the machine was (each part starts its own trackers)."""
    return max(PARTS, threads)


def _in_threads(fn, parts: list, threads: int = 1):
    """``[fn(*part) for part in parts]`` on up to ``threads`` threads (exceptions re-raised here)."""
    if len(parts) == 1 or threads <= 1:
        return [fn(*part) for part in parts]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(min(threads, len(parts))) as pool:
        futures = [pool.submit(fn, *part) for part in parts]
        return [f.result() for f in futures]
