"""Stick-figure video of a dance, with the music muxed in, and contact sheets of frames.

=============  ============================================================================================
module         what it does
=============  ============================================================================================
``draw``       colours, the fit of a whole dance into a frame, one frame drawn, a video's frames (I420) fast
``ffmpeg``     the ffmpeg binary (imageio-ffmpeg's) and the pieces of every command
``soundtrack`` ``probe_audio``, the AAC settings, a :class:`Soundtrack` encoded beside other work
``encode``     the H.264 pipe writer (:func:`encode_h264`): x264 processes at once, pieces and concat
``render``     :func:`render_video`: a dance -> MP4 with its song, written atomically
``sheet``      :func:`render_sheet`: a contact sheet PNG
=============  ============================================================================================

Poses are ``(T, 21, 2)`` y-up in any units: one scale for all frames, so the figure does not pulse.
(The package is ``choreo.video``, not ``choreo.render``: ``choreo.render`` is the API's function.)
"""

from .draw import (DEFAULT_BACKGROUND, DEFAULT_COLORS, HEAD_RADIUS, MARGIN, RGB, Frame, check_size, default_line_width,
                   draw_frame, fit_frame, parse_color, render_frame)  # fmt: skip
from .encode import STICK_X264, X264_PRESETS, auto_parts, encode_h264, part_bounds
from .ffmpeg import ffmpeg_exe
from .render import render_video
from .sheet import render_sheet
from .soundtrack import Soundtrack, probe_audio

__all__ = [
    "DEFAULT_BACKGROUND", "DEFAULT_COLORS", "HEAD_RADIUS", "MARGIN", "RGB", "STICK_X264", "X264_PRESETS", "Frame", "Soundtrack",
    "auto_parts", "check_size", "default_line_width", "draw_frame", "encode_h264", "ffmpeg_exe", "fit_frame", "parse_color",
    "part_bounds", "probe_audio", "render_frame", "render_sheet", "render_video",
]
