"""What ffmpeg says of a media file (``ffmpeg -i``), asked once per file version, and how many cores
this process may use. Shared by the song checks (:mod:`choreo.video`) and the video reader
(:mod:`choreo.pose.video`): the CLI's input check, the reader, the soundtrack's bitrate and the offset
check all read one answer."""

from __future__ import annotations

import functools
import os
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Optional


@dataclass(frozen=True)
class Streams:
    video: bool  # moving pictures (a cover image is not)
    audio_codec: Optional[str]  # the first audio stream's codec, None without sound
    duration: Optional[float]  # seconds, as the container states it
    comment: str = ""  # the comment tag
    audio: Optional[str] = None  # the first audio stream as ffmpeg describes it: "aac (LC), 44100 Hz, stereo, ..."
    any_stream: bool = False  # ffmpeg found streams of any kind
    last_line: str = ""  # ffmpeg's last line: why it could not read the file, when it could not


def streams(path: os.PathLike | str) -> Streams:
    """What ``ffmpeg -i`` says of ``path``, asked once per file version (path, size, mtime)."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError:
        return Streams(False, None, None)
    return _streams_of(str(path), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=64)
def _streams_of(path: str, size: int, mtime_ns: int) -> Streams:
    import imageio_ffmpeg

    try:
        text = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-nostdin", "-i", str(path)],
                              capture_output=True, text=True, errors="replace", timeout=60).stderr
    except (OSError, subprocess.TimeoutExpired):
        return Streams(False, None, None)
    audio = re.search(r"Stream #\S+.*?: Audio: (\w+)(.*)", text)
    video = re.search(r"Stream #\S+.*?: Video: (\w+)", text)
    still = video is not None and video.group(1) in ("png", "mjpeg", "bmp", "gif", "webp", "tiff") and "attached pic" in text
    duration = re.search(r"Duration: (\d+):(\d+):(\d+(?:\.\d+)?)", text)
    seconds = None if duration is None else int(duration.group(1)) * 3600 + int(duration.group(2)) * 60 + float(duration.group(3))
    comment = re.search(r"^\s*comment\s*:\s*(.*)$", text, re.MULTILINE)
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return Streams(video is not None and not still, audio.group(1) if audio else None, seconds,
                   comment.group(1).strip() if comment else "",
                   (audio.group(1) + audio.group(2)).strip() if audio else None, "Stream #" in text,
                   lines[-1] if lines else "")  # fmt: skip


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system says, else all)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
