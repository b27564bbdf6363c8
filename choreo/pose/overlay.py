"""The extracted skeleton drawn over its source video (``choreo render CLIP --over VIDEO``), to check an
extraction at a glance: an MP4 of the video with the stick figure on top, with the video's own sound."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..errors import MotionError, OutputError
from ..io_utils import atomic_path
from .video import VideoInfo, frames, probe

CLIP_FPS = 30.0


def _pixels(poses: np.ndarray) -> np.ndarray:
    """A clip's poses (pixels, y up, as the readers give them) -> pixels, y down."""
    p = np.asarray(poses, dtype=np.float64).copy()
    p[..., 1] = -p[..., 1]
    return p


def _check_clip(poses: np.ndarray, info: VideoInfo, image_size: Optional[tuple[int, int]], name: str) -> None:
    if image_size is None:
        raise MotionError(f"{name}: the clip has no image size, so it is not in a video's pixels "
                          "(--over needs a clip extracted from a video: choreo extract VIDEO)")
    if tuple(image_size) != (info.width, info.height):
        raise MotionError(f"{name}: extracted from a {image_size[0]}x{image_size[1]} video, but {info.path} is "
                          f"{info.width}x{info.height}: not its source video")


def overlay_frames(info: VideoInfo, clips: Sequence[tuple[np.ndarray, float]], line_width: Optional[int] = None,
                   colors=None, first: int = 0, stop: Optional[int] = None):
    """``(index, BGR frame)`` of the video from frame ``first`` with each clip ``(poses, offset_s)`` drawn
    on it: clip frame ``round((t - offset) * 30)`` at video time ``t``."""
    from ..video import draw_frame

    pixels = [(_pixels(p), off) for p, off in clips]
    lw = line_width or max(2, int(round(info.height / 240)))
    for index, frame in frames(info, first, stop if stop is not None else _clips_end(info, clips)):
        t = index / info.fps
        for p, off in pixels:
            k = int(round((t - off) * CLIP_FPS))
            if 0 <= k < len(p):
                draw_frame(frame, p[k], colors, lw)
        yield index, frame


def _clips_end(info: VideoInfo, clips) -> int:
    """The video frame after the last clip frame (the whole video when the clips run to its end)."""
    end = max(off + len(p) / CLIP_FPS for p, off in clips)
    return max(1, min(int(np.ceil(end * info.fps)), info.n_frames or int(np.ceil(end * info.fps))))


def render_overlay(video: Path, clips: Sequence[tuple[np.ndarray, float]], out_path: Path,
                   image_size: Optional[tuple[int, int]] = None, force: bool = False, progress=None,
                   preset: str = "veryfast", name: str = "clip", source_sha256: Optional[str] = None) -> Path:
    """Write ``out_path`` (.mp4, atomic): ``video`` with the clips' skeletons drawn on, and its sound,
    from the first clip frame to the last. ``source_sha256``: the hash of the video the clip was
    extracted from (a clip file records it): another video is refused."""
    from ..io_utils import sha256_file
    from ..video import encode_h264

    info = probe(video)
    for p, _ in clips:
        _check_clip(p, info, image_size, name)
    if source_sha256 and sha256_file(info.path) != source_sha256:
        raise MotionError(f"{name}: extracted from another video than {info.path} (its source_sha256 differs): "
                          "not its source video")
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".mp4":
        raise OutputError(f"{out_path}: the video must be an .mp4 file")
    first = max(0, int(np.floor(min(off for _, off in clips) * info.fps)))
    stop = _clips_end(info, clips)
    w, h = info.width - info.width % 2, info.height - info.height % 2  # H.264 4:2:0 needs even sizes

    def even():
        for _, frame in overlay_frames(info, clips, first=first, stop=stop):
            yield np.ascontiguousarray(frame[:h, :w])

    with atomic_path(out_path, force) as tmp:
        encode_h264(even(), tmp, (w, h), info.fps, stop - first, preset=preset,
                    music=info.path if info.audio_codec else None, music_offset=first / info.fps,
                    progress=progress, name=str(out_path))
    return out_path
