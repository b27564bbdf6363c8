"""Reading a video: what it is (:func:`probe`), its frames (:func:`frames`) and its soundtrack (:func:`write_soundtrack`).

Frames are decoded by OpenCV's FFmpeg backend; the soundtrack is read and written by the ffmpeg that
``imageio-ffmpeg`` bundles. Every failure is a one-line :class:`~choreo.errors.MotionError` naming the file.
"""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from ..errors import MotionError
from ..media import streams as _streams

VIDEO_SUFFIXES = frozenset({".mp4", ".mov", ".m4v", ".webm", ".mkv", ".avi", ".mpg", ".mpeg", ".wmv", ".flv"})
IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".gif", ".webp", ".tif", ".tiff", ".heic"})
TRUNCATED_SECONDS = 0.5  # decoding that stops this long (or 5 %) before the stated duration: a damaged file
MIN_CLIP_SECONDS = 1.0  # a dancer found for less than this is not a clip


def is_video(path: os.PathLike | str) -> bool:
    """Whether ``path`` is named like a video (its suffix) and is a file (or not there yet)."""
    path = Path(path)
    return path.suffix.lower() in VIDEO_SUFFIXES and not path.is_dir()


def is_dance_video(path: os.PathLike | str) -> bool:
    """A file for the video reader: named like a video, and holding moving pictures or at least no sound
    (so the reader says what is wrong with it). An ``.mp4`` of music only is a song."""
    path = Path(path)
    if not (is_video(path) and path.is_file()):
        return False
    streams = _streams(path)
    return streams.video or streams.audio_codec is None


@dataclass(frozen=True)
class VideoInfo:
    path: Path
    fps: float
    n_frames: int  # the container's count (an estimate for some formats; 0 when unknown)
    width: int
    height: int
    audio_codec: Optional[str]  # None: no soundtrack
    duration: Optional[float] = None  # seconds, as the container states it

    @property
    def seconds(self) -> float:
        return self.n_frames / self.fps if self.n_frames else 0.0


_DEVNULL: Optional[int] = None


@contextlib.contextmanager
def quiet_stderr():
    """Silence what native code (FFmpeg, OpenCV, MediaPipe's C++) prints on stderr while it runs:
    choreo says what went wrong in one line of its own. Cheap (two dup2 calls), so it wraps single
    decoder and model calls, and the progress bar keeps drawing between them."""
    global _DEVNULL
    try:
        if _DEVNULL is None:
            _DEVNULL = os.open(os.devnull, os.O_WRONLY)
        saved = os.dup(2)
    except OSError:
        yield
        return
    try:
        os.dup2(_DEVNULL, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


@contextlib.contextmanager
def native_stderr_silenced():
    """For a long native run (the pose models): file descriptor 2 goes to /dev/null, so whatever the C++
    code prints, from any of its threads and at any time, is dropped; Python's ``sys.stderr`` (the
    progress bar, messages) keeps writing to the real stderr through a copy of it."""
    global _DEVNULL
    try:
        real = sys.stderr.fileno() == 2
    except (AttributeError, OSError, ValueError):
        real = False  # a test runner's capture: leave Python's stderr alone
    try:
        if _DEVNULL is None:
            _DEVNULL = os.open(os.devnull, os.O_WRONLY)
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    python_stderr = sys.stderr
    copy = os.fdopen(os.dup(saved), "w", buffering=1, encoding=getattr(python_stderr, "encoding", None) or "utf-8",
                     errors="replace") if real else None
    try:
        os.dup2(_DEVNULL, 2)
        if copy is not None:
            sys.stderr = copy
        yield
    finally:
        if copy is not None:
            sys.stderr = python_stderr
            with contextlib.suppress(OSError, ValueError):
                copy.close()
        os.dup2(saved, 2)
        os.close(saved)


def _capture(path: Path):
    import cv2

    with quiet_stderr():
        cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    if not cap.isOpened():
        cap.release()
        raise MotionError(f"{path}: not a readable video (damaged, truncated, or not a video: FFmpeg cannot open it)")
    return cap


def probe(path: os.PathLike | str) -> VideoInfo:
    """Open ``path`` and read its first frame: a :class:`VideoInfo`, or a MotionError saying why not."""
    import cv2

    path = Path(path)
    if not path.exists():
        raise MotionError(f"{path}: no such file")
    if path.is_dir():
        raise MotionError(f"{path}: a folder, not a video")
    if path.suffix.lower() in IMAGE_SUFFIXES:
        raise MotionError(f"{path}: a still image, not a video (a dance needs moving frames)")
    from ..inputs import check_file

    check_file(path, MotionError, what="video")  # the input gate: a FIFO or device named .mp4 is never opened
    streams = _streams(path)
    if not streams.video and streams.audio_codec:
        raise MotionError(f"{path}: no video stream (sound only): a song, not a dance video")
    cap = _capture(path)
    try:
        with quiet_stderr():
            ok, frame = cap.read()
        if not ok or frame is None:
            raise MotionError(f"{path}: not a readable video (no frame could be decoded)")
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        if count == 1 or (count <= 0 and not cap.grab()):
            raise MotionError(f"{path}: a still image (one frame), not a video")
    finally:
        cap.release()
    if not math.isfinite(fps) or fps <= 0 or fps > 1000:
        raise MotionError(f"{path}: the video states no usable frame rate ({fps})")
    h, w = frame.shape[:2]
    return VideoInfo(path, fps, max(count, 0), int(w), int(h), streams.audio_codec, streams.duration)


def frame_range(info: VideoInfo, start: Optional[float], end: Optional[float]) -> tuple[int, Optional[int]]:
    """``--start``/``--end`` seconds -> (first frame, end frame or None for the end of the video)."""
    first = int(round((start or 0.0) * info.fps))
    stop = None if end is None else int(round(end * info.fps))
    if start is not None and start < 0 or end is not None and end < 0:
        raise MotionError(f"{info.path}: --start and --end must be >= 0 seconds")
    if stop is not None and stop <= first:
        raise MotionError(f"{info.path}: --end {end} s is not after --start {start or 0} s")
    if info.n_frames and first >= info.n_frames:
        raise MotionError(f"{info.path}: --start {start} s is past the end of the video ({info.seconds:.1f} s)")
    return first, stop


def frames(info: VideoInfo, first: int = 0, stop: Optional[int] = None, every: int = 1) -> Iterator[tuple[int, np.ndarray]]:
    """``(index, BGR frame)`` for frames ``first <= index < stop`` (every ``every``-th, from ``first``).

    Frames that are skipped are grabbed, not converted. When decoding stops more than 0.5 s (or 5 %)
    before the end the container states (or before ``stop``), the video is truncated or damaged: a
    MotionError at the end.
    """

    cap = _capture(info.path)
    index = -1
    try:
        while stop is None or index + 1 < stop:
            index += 1
            wanted = index >= first and (index - first) % every == 0
            if not wanted:
                with quiet_stderr():
                    grabbed = cap.grab()
                if not grabbed:
                    break
                continue
            with quiet_stderr():
                ok, frame = cap.read()
            if not ok or frame is None:
                break
            yield index, frame
        else:
            return  # reached stop
        reached = index / info.fps  # frames 0 .. index-1 were decoded: the video ran to here
    finally:
        cap.release()
    stated = info.duration if info.duration else (info.n_frames / info.fps if info.n_frames else None)
    expected = stated
    if stop is not None:  # this read (a worker's part, or --end) ends there
        expected = min(expected, stop / info.fps) if expected else stop / info.fps
    if expected and reached < expected - max(TRUNCATED_SECONDS, 0.05 * expected):
        # what the video states, not where this read was to stop (one worker's part: half of it)
        of = f"the {stated:.1f} s it states" if stated else f"the {expected:.1f} s asked for"
        raise MotionError(f"{info.path}: truncated or damaged video: it decodes to {reached:.1f} s of {of}")


SOURCE_TAG = "choreo-source-sha256="


def soundtrack_source(path: os.PathLike | str) -> str:
    """The sha256 of the video a soundtrack written by :func:`write_soundtrack` came from ("" if none)."""
    comment = _streams(Path(path)).comment
    return comment[len(SOURCE_TAG):] if comment.startswith(SOURCE_TAG) else ""


def write_soundtrack(info: VideoInfo, out_path: Path, source_sha256: str, force: bool = False) -> Path:
    """The video's whole soundtrack into ``out_path`` (atomic; tagged with the video's sha256): an AAC
    track is copied into ``.m4a`` as it is; any other codec is written losslessly as ``.flac``.
    Returns the path written (its suffix says which)."""
    import imageio_ffmpeg

    from ..io_utils import atomic_path

    copy = info.audio_codec == "aac"
    out_path = Path(out_path).with_suffix(".m4a" if copy else ".flac")
    with atomic_path(out_path, force) as tmp:
        cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-nostdin", "-loglevel", "error", "-y", "-i",
               str(info.path), "-vn", "-map", "0:a:0", *(["-c:a", "copy"] if copy else ["-c:a", "flac"]),
               "-metadata", f"comment={SOURCE_TAG}{source_sha256}", str(tmp)]
        result = subprocess.run(cmd, capture_output=True, text=True, errors="replace")
        if result.returncode != 0:
            reason = (result.stderr.strip().splitlines() or ["ffmpeg failed"])[-1]
            raise MotionError(f"{info.path}: cannot extract its soundtrack ({reason})")
    return out_path
