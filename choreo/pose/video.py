"""Reading a video: what it is (:func:`probe`), its frames (:func:`frames`) and its soundtrack (:func:`write_soundtrack`).

Frames are decoded by OpenCV's FFmpeg backend; the soundtrack is read and written by the ffmpeg that
``imageio-ffmpeg`` bundles. Every failure is a one-line :class:`~choreo.errors.MotionError` naming the file.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from ..errors import MotionError

VIDEO_SUFFIXES = frozenset({".mp4", ".mov", ".m4v", ".webm", ".mkv", ".avi", ".mpg", ".mpeg", ".wmv", ".flv"})
IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".gif", ".webp", ".tif", ".tiff", ".heic"})
TRUNCATED_SHARE = 0.75  # fewer decodable frames than this share of the container's count: a damaged file
#                        (not 0.9: a cut made by stream copy keeps frames before its first keyframe in the count)


def is_video(path: os.PathLike | str) -> bool:
    """Whether ``path`` is named like a video (its suffix)."""
    return Path(path).suffix.lower() in VIDEO_SUFFIXES


@dataclass(frozen=True)
class VideoInfo:
    path: Path
    fps: float
    n_frames: int  # the container's count (an estimate for some formats; 0 when unknown)
    width: int
    height: int
    audio_codec: Optional[str]  # None: no soundtrack

    @property
    def seconds(self) -> float:
        return self.n_frames / self.fps if self.n_frames else 0.0


@contextlib.contextmanager
def quiet_stderr():
    """Silence what native code (FFmpeg, OpenCV, MediaPipe's C++) prints on stderr while it runs:
    choreo says what went wrong in one line of its own."""
    try:
        fd = os.dup(2)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(fd, 2)
        os.close(fd)


def _capture(path: Path):
    import cv2

    with quiet_stderr():
        cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    if not cap.isOpened():
        cap.release()
        raise MotionError(f"{path}: not a readable video (damaged, truncated, or not a video: FFmpeg cannot open it)")
    return cap


def _audio_codec(path: Path) -> Optional[str]:
    """The first audio stream's codec name from ``ffmpeg -i`` (None: no audio stream)."""
    import imageio_ffmpeg

    try:
        out = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
                             capture_output=True, text=True, errors="replace", timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return None
    match = re.search(r"Stream #\S+.*?: Audio: (\w+)", out.stderr)
    return match.group(1) if match else None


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
    return VideoInfo(path, fps, max(count, 0), int(w), int(h), _audio_codec(path))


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

    Frames that are skipped are grabbed, not converted. A video that decodes to fewer than 75 % of the
    frames its container states (with no ``stop``) raises MotionError at the end: truncated or damaged.
    """
    cap = _capture(info.path)
    index = -1
    try:
        while stop is None or index + 1 < stop:
            index += 1
            wanted = index >= first and (index - first) % every == 0
            if not wanted:
                if not cap.grab():
                    break
                continue
            ok, frame = cap.read()
            if not ok or frame is None:
                break
            yield index, frame
    finally:
        cap.release()
    decoded = index  # frames 0 .. index-1 were decoded
    if stop is None and info.n_frames and decoded < TRUNCATED_SHARE * info.n_frames:
        raise MotionError(
            f"{info.path}: truncated or damaged video: only {decoded} of its {info.n_frames} frames could be decoded"
        )


def write_soundtrack(info: VideoInfo, out_path: Path) -> Path:
    """The video's whole soundtrack into ``out_path`` (atomic): an AAC track is copied into ``.m4a`` as it
    is; any other codec is written losslessly as ``.flac``. Returns the path written (its suffix says which)."""
    import imageio_ffmpeg

    copy = info.audio_codec == "aac"
    out_path = Path(out_path).with_suffix(".m4a" if copy else ".flac")
    tmp = out_path.with_name(f".{out_path.stem}.{os.getpid()}.part{out_path.suffix}")
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-nostdin", "-loglevel", "error", "-y", "-i", str(info.path),
           "-vn", "-map", "0:a:0", *(["-c:a", "copy"] if copy else ["-c:a", "flac"]), str(tmp)]
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        result = subprocess.run(cmd, capture_output=True, text=True, errors="replace")
        if result.returncode != 0 or not tmp.is_file():
            reason = (result.stderr.strip().splitlines() or ["ffmpeg failed"])[-1]
            raise MotionError(f"{info.path}: cannot extract its soundtrack ({reason})")
        os.replace(tmp, out_path)
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()
    return out_path
