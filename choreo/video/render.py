"""A dance -> a stick-figure MP4 with the music muxed in sync and trimmed to the dance's length, written
atomically (an interrupted render leaves nothing at the output path)."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Optional, Union

import numpy as np

from ..errors import AudioError, OutputError
from ..io_utils import atomic_path
from ..media import streams
from .draw import (DEFAULT_BACKGROUND, RGB, PathLike, Progress, _check_poses, _colors, _following, _video_frames, check_size,
                   default_line_width, fit_frame, parse_color)  # fmt: skip
from .encode import _x264_args, encode_h264
from .soundtrack import Soundtrack, probe_audio

def render_video(
    poses: np.ndarray,
    out_path: PathLike,
    music: Union[PathLike, Soundtrack, None] = None,
    fps: float = 30.0,
    size: tuple[int, int] = (640, 480),
    colors=None,
    background: Union[str, RGB] = DEFAULT_BACKGROUND,
    line_width: Optional[int] = None,
    force: bool = False,
    progress: Progress = None,
    music_offset: float = 0.0,
    follow: Union[bool, str] = "auto",
    preset: str = "stick",
    crf: int = 23,
    parts: Optional[int] = None,
) -> Path:
    """Render ``poses (T, 21, 2)`` (y up, at ``fps``) to an H.264 MP4 of T frames, T/fps seconds.

    ``music``: a song muxed in as AAC, in sync (frame 0 plays at ``music_offset`` seconds of the song;
    a negative offset delays the song), trimmed to the dance's length; or a :class:`Soundtrack` of it
    started earlier. ``colors``: left/right/centre
    RGB (mapping or 3-sequence, strings like '#ff8800' allowed); ``background`` RGB; ``line_width`` in
    pixels (default 3 at 480 lines). ``follow``: the camera. "auto" (default): it holds still, and pans
    lazily when a travelling dancer's hips leave the middle 1.5 torso lengths (:func:`pan_camera`), so a
    ballroom dancer crossing the floor stays large in the frame; "follow" (or True): the 1-second average
    of the hips stays centred; "fixed" (or False): the whole clip fits in the frame. One scale for the
    whole clip in every case. ``preset``: "stick" (x264 tuned for stick figures,
    :data:`STICK_X264`) or an x264 preset such as "ultrafast" for a quick preview. ``parts``: pieces
    encoded at once (:func:`encode_h264`; None: one per core, up to 2). Refuses to overwrite ``out_path`` unless ``force``. Calls
    ``progress(done, total)`` as frames are written. Returns ``out_path``.
    """
    p = _following(_check_poses(poses), fps, follow)
    w, h = check_size(size)
    if not (np.isfinite(fps) and 1 <= fps <= 240):
        raise OutputError(f"fps must be between 1 and 240, got {fps}")
    _x264_args(preset)  # an unknown preset fails before any work
    if isinstance(music, Soundtrack):
        if music_offset:
            raise OutputError("music_offset: give the offset to the Soundtrack, which applies it")
    elif music is not None:
        probe_audio(music)
        seconds = streams(music).duration if music_offset > 0 else None
        if seconds is not None and music_offset >= seconds:
            raise AudioError(f"{music}: the dance would start {music_offset:g} s into a song of {seconds:.1f} s: "
                             "past its end (give a smaller --music-offset)")
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".mp4":
        raise OutputError(f"{out_path}: the video must be an .mp4 file")
    rgb = _colors(colors)
    fit = fit_frame(p, (w, h))
    lw = line_width or default_line_width((w, h))
    pixels, bg = fit.to_pixels(p), parse_color(background)

    def frames(start: int, stop: int) -> Iterable[np.ndarray]:
        return _video_frames(pixels[start:stop], (w, h), rgb, bg, lw, fit.head_radius_px)

    with atomic_path(out_path, force) as tmp:
        encode_h264(frames, tmp, (w, h), fps, len(p), preset=preset, crf=crf, music=music,
                    music_offset=music_offset, progress=progress, name=str(out_path), i420=True, parts=parts)
    return out_path
