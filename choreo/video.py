"""Stick-figure video of a dance, with the music muxed in, and contact sheets of frames.

Poses are ``(T, 21, 2)`` y-up in any units (model space, metres or pixels): the whole clip is fitted
into the frame with one scale for all frames, so the figure does not pulse. Frames are drawn with
OpenCV and piped as raw I420 to the ffmpeg binary of imageio-ffmpeg (H.264, yuv420p, MP4): a long
video by two single-threaded x264 processes at once, in pieces joined without re-encoding
(:func:`encode_h264`). The song is muxed in sync (frame 0 = time ``music_offset`` of the song) and
trimmed to the dance's length; a :class:`Soundtrack` encodes it beforehand, beside other work. Files
are written atomically (an interrupted render leaves nothing at the output path).
"""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Mapping, Optional, Sequence, Union

import cv2
import numpy as np

from . import skeleton
from .errors import AudioError, MotionError, OutputError
from .io_utils import atomic_path
from .media import streams, usable_cores

RGB = tuple[int, int, int]
PathLike = Union[str, os.PathLike]
Progress = Optional[Callable[[int, int], None]]

# Colours are RGB. Left limbs orange, right limbs blue, centre (spine, neck, head) light grey.
DEFAULT_COLORS: dict[str, RGB] = {"left": (255, 140, 30), "right": (40, 150, 255), "center": (235, 235, 235)}
DEFAULT_BACKGROUND: RGB = (16, 16, 24)
HEAD_RADIUS = 0.22  # head circle radius, in torso lengths
MARGIN = 0.06  # fraction of the frame kept free on every side
_SHIFT = 4  # OpenCV fixed-point bits: sub-pixel positions, so slow motion does not jitter
_NAMED = {
    "black": (0, 0, 0), "white": (255, 255, 255), "red": (230, 40, 40), "green": (40, 200, 60),
    "blue": (40, 110, 255), "orange": (255, 140, 30), "yellow": (250, 220, 40), "cyan": (40, 220, 230),
    "magenta": (230, 60, 220), "grey": (128, 128, 128), "gray": (128, 128, 128), "navy": (16, 16, 60),
}  # fmt: skip


def parse_color(text: Union[str, Sequence[int]]) -> RGB:
    """'#ff8800', 'ff8800', '255,136,0' or a colour name (or an (r, g, b) tuple) -> (r, g, b)."""
    if not isinstance(text, str):
        rgb = tuple(int(v) for v in text)
        if len(rgb) != 3 or not all(0 <= v <= 255 for v in rgb):
            raise OutputError(f"colour must be 3 values 0-255, got {text!r}")
        return rgb  # type: ignore[return-value]
    t = text.strip().lower()
    if t in _NAMED:
        return _NAMED[t]
    if re.fullmatch(r"#?[0-9a-f]{6}", t):
        t = t.lstrip("#")
        return (int(t[0:2], 16), int(t[2:4], 16), int(t[4:6], 16))
    parts = [p for p in re.split(r"[,\s]+", t) if p]
    if len(parts) == 3 and all(p.isdigit() and int(p) <= 255 for p in parts):
        return (int(parts[0]), int(parts[1]), int(parts[2]))
    raise OutputError(f"unknown colour {text!r} (use #rrggbb, r,g,b or one of {', '.join(sorted(_NAMED))})")


def _colors(colors) -> dict[str, RGB]:
    if colors is None:
        return dict(DEFAULT_COLORS)
    if isinstance(colors, Mapping):
        out = dict(DEFAULT_COLORS)
        for key, value in colors.items():
            if key not in out:
                raise OutputError(f"unknown colour role {key!r} (left, right, center)")
            out[key] = parse_color(value)
        return out
    values = list(colors)
    if len(values) != 3:
        raise OutputError(f"colors: give three colours (left, right, centre), got {len(values)}")
    return dict(zip(("left", "right", "center"), (parse_color(v) for v in values)))


def _bgr(rgb: RGB) -> tuple[int, int, int]:
    return (int(rgb[2]), int(rgb[1]), int(rgb[0]))


def _check_poses(poses) -> np.ndarray:
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim != 3 or p.shape[1:] != (skeleton.NUM_JOINTS, 2):
        raise MotionError(f"a dance to render must have shape (T, 21, 2), got {p.shape}")
    if len(p) == 0:
        raise MotionError("the dance has no frames")
    if not np.isfinite(p).any():
        raise MotionError("every joint of the dance is NaN: nothing to draw")
    return p


def check_size(size) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise OutputError(f"size must be (width, height), got {size!r}") from None
    if w < 16 or h < 16 or w % 2 or h % 2 or w > 7680 or h > 4320:
        raise OutputError(f"size {w}x{h}: width and height must be even numbers from 16 to 7680x4320")
    return w, h


def _following(poses: np.ndarray, fps: float, follow: bool) -> np.ndarray:
    """With ``follow``, the dance relative to its 1-second hip average (model space), else unchanged."""
    if not follow:
        return poses
    return skeleton.normalize(poses, fps=fps)[0].astype(np.float64)


@dataclass
class Frame:
    """How dance coordinates map to pixels of one canvas: ``px = x * scale + x0``, ``py = y0 - y * scale``."""

    scale: float
    x0: float
    y0: float
    head_radius_px: float

    def to_pixels(self, poses: np.ndarray) -> np.ndarray:
        """``(..., 21, 2)`` y-up -> pixel coordinates ``(..., 21, 2)`` float, y down."""
        p = np.asarray(poses, dtype=np.float64)
        return np.stack([p[..., 0] * self.scale + self.x0, self.y0 - p[..., 1] * self.scale], axis=-1)


def fit_frame(poses: np.ndarray, size: tuple[int, int], margin: float = MARGIN) -> Frame:
    """One scale and offset that fit every frame of ``poses (T, 21, 2)`` (and the head) into ``size``."""
    p = _check_poses(poses)
    w, h = size
    torso = skeleton.torso_length(p)
    xy = p.reshape(-1, 2)
    xy = xy[np.isfinite(xy).all(-1)]
    lo, hi = xy.min(0), xy.max(0)
    extent = hi - lo
    if not np.isfinite(torso) or torso <= 0:
        torso = max(float(extent.max()) / 4, 1e-6)
    r = HEAD_RADIUS * torso
    lo, hi = lo - r, hi + r  # the head circle and the line caps stay inside too
    extent = np.maximum(hi - lo, 1e-9)
    scale = min(w * (1 - 2 * margin) / extent[0], h * (1 - 2 * margin) / extent[1])
    cx, cy = (lo + hi) / 2
    return Frame(scale=float(scale), x0=w / 2 - cx * scale, y0=h / 2 + cy * scale, head_radius_px=float(r * scale))


_J = skeleton.JOINT_INDEX
_HEAD = [_J["Nose"], _J["REar"], _J["LEar"]]


def _bone_roles() -> list[str]:
    roles = []
    for _, child in skeleton.BONES:
        roles.append("left" if child in skeleton.LEFT else "right" if child in skeleton.RIGHT else "center")
    return roles


_ROLES = _bone_roles()
# Draw the centre first, then the right side, then the left (so both sides stay visible where they cross).
_ORDER = sorted(range(len(skeleton.BONES)), key=lambda b: {"center": 0, "right": 1, "left": 2}[_ROLES[b]])


def draw_frame(
    canvas: np.ndarray,
    points: np.ndarray,
    colors=None,
    line_width: int = 3,
    head_radius: Optional[float] = None,
    joint_dots: bool = True,
) -> np.ndarray:
    """Draw one stick figure in place on ``canvas (H, W, 3)`` uint8 BGR and return it.

    ``points (21, 2)``: pixel coordinates (y down, see :meth:`Frame.to_pixels`); NaN joints are skipped
    with their bones. Left limbs, right limbs and the centre (neck, spine, head) get the three
    ``colors`` (RGB; a mapping with left/right/center, or a 3-sequence); the head is a circle of
    ``head_radius`` pixels (default: from the neck-hip length) around the mean of nose and ears.
    """
    rgb = _colors(colors)
    bgr = {role: _bgr(c) for role, c in rgb.items()}
    pts = np.asarray(points, dtype=np.float64)
    ok = np.isfinite(pts).all(-1)
    fixed = np.round(np.nan_to_num(pts) * (1 << _SHIFT)).astype(np.int64)
    head = [j for j in _HEAD if ok[j]]
    centre = None
    if head:
        if head_radius is None:
            neck, hip = _J["Neck"], _J["MidHip"]
            torso = float(np.linalg.norm(pts[neck] - pts[hip])) if ok[neck] and ok[hip] else 0.0
            head_radius = HEAD_RADIUS * torso
        if head_radius > 1:
            centre = tuple(map(int, np.round(pts[head].mean(0) * (1 << _SHIFT)).astype(np.int64)))
    _draw_fixed(canvas, fixed.tolist(), ok.tolist(), centre, _head_fixed(head_radius), _bone_styles(bgr),
                max(1, int(line_width)), joint_dots)
    return canvas


def _head_fixed(head_radius: Optional[float]) -> int:
    return int(round(head_radius * (1 << _SHIFT))) if head_radius else 0


def _bone_styles(bgr: Mapping[str, tuple[int, int, int]]) -> tuple[list, list, tuple[int, int, int]]:
    """(bones in drawing order as (a, b, colour), joints as (j, colour), head colour) for :func:`_draw_fixed`."""
    bones = [(*skeleton.BONES[b], bgr[_ROLES[b]]) for b in _ORDER]
    joints = [(j, bgr["left" if j in skeleton.LEFT else "right" if j in skeleton.RIGHT else "center"])
              for j in range(skeleton.NUM_JOINTS)]  # fmt: skip
    return bones, joints, bgr["center"]


def _draw_fixed(canvas, fixed: list, ok: list, centre, head_fixed: int, styles, lw: int, joint_dots: bool = True) -> None:
    """The OpenCV calls of :func:`draw_frame`, on joints already in fixed point (lists of ints):
    bones, then joint dots, then the head circle (when ``centre`` is not None)."""
    bones, joints, head_colour = styles
    line, circle, aa = cv2.line, cv2.circle, cv2.LINE_AA
    for a, c, colour in bones:
        if ok[a] and ok[c]:
            line(canvas, fixed[a], fixed[c], colour, lw, aa, _SHIFT)
    if joint_dots:
        dot = max(1, int(round(lw * 0.9))) << _SHIFT
        for j, colour in joints:
            if ok[j]:
                circle(canvas, fixed[j], dot, colour, -1, aa, _SHIFT)
    if centre is not None:
        circle(canvas, centre, head_fixed, head_colour, lw, aa, _SHIFT)


def default_line_width(size: tuple[int, int]) -> int:
    """3 px at 480 lines high, scaled with the frame height."""
    return max(2, int(round(size[1] / 160)))


def render_frame(
    poses: np.ndarray,
    index: int,
    size: tuple[int, int] = (640, 480),
    colors=None,
    background: Union[str, RGB] = DEFAULT_BACKGROUND,
    line_width: Optional[int] = None,
) -> np.ndarray:
    """Frame ``index`` of a dance, fitted like the whole video would be -> ``(H, W, 3)`` uint8 RGB."""
    p = _check_poses(poses)
    w, h = check_size(size)
    fit = fit_frame(p, (w, h))
    canvas = np.empty((h, w, 3), dtype=np.uint8)
    canvas[:] = _bgr(parse_color(background))
    draw_frame(canvas, fit.to_pixels(p[index]), colors, line_width or default_line_width((w, h)), fit.head_radius_px)
    return canvas[..., ::-1].copy()


# ----------------------------------------------------------------------------------------------- video


def ffmpeg_exe() -> str:
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as exc:  # noqa: BLE001 - a missing binary is one clear message
        raise OutputError(f"no ffmpeg binary available (install imageio-ffmpeg): {exc}") from None


def probe_audio(music: PathLike) -> str:
    """The first audio stream of ``music`` as ffmpeg describes it ("aac (LC), 44100 Hz, stereo, ...");
    AudioError unless it is a file ffmpeg can read with an audio stream."""
    music = Path(music)
    if not music.is_file():
        raise AudioError(f"{music}: no such music file")
    info = streams(music)
    if info.audio:
        return info.audio
    reason = "no audio stream" if info.any_stream else (info.last_line or "unreadable")
    raise AudioError(f"{music}: cannot use as music ({reason})")


def _fps_arg(fps: float) -> str:
    for num, den in ((30000, 1001), (24000, 1001), (60000, 1001)):
        if abs(fps - num / den) < 1e-6:
            return f"{num}/{den}"
    return f"{fps:.6f}".rstrip("0").rstrip(".")


# The x264 settings of choreo's stick-figure videos (``preset="stick"``, the default): ultrafast plus the
# few tools that pay on flat backgrounds with thin moving lines (CABAC, adaptive quantisation, B-frames,
# the macroblock tree over a 10-frame lookahead, 8x8 transforms and partitions, deblocking). On a
# 3-minute dance: a whole render takes ~3/4 of the CPU time of x264 veryfast (the default before) for
# 1.15x the file size (benchmarks/bench_render.py); x264 alone ~2/3 of veryfast's CPU, and about the
# same PSNR against the drawn frames (ffmpeg's psnr filter on a generated dance: 45.6 dB vs 46.0 dB).
STICK_X264 = ("cabac=1:aq-mode=1:bframes=3:mbtree=1:rc-lookahead=10:partitions=i4x4,i8x8,p8x8,b8x8:"
              "8x8dct=1:deblock=1")  # fmt: skip
X264_PRESETS = ("stick", "ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow")


def _x264_args(preset: str) -> list[str]:
    if preset not in X264_PRESETS:
        raise OutputError(f"unknown x264 preset {preset!r} (one of {', '.join(X264_PRESETS)})")
    if preset == "stick":
        return ["-preset", "ultrafast", "-x264-params", STICK_X264]
    return ["-preset", preset]


class Soundtrack:
    """A song's AAC soundtrack, encoded by a background ffmpeg while other work goes on.

    Encoding a 3-minute song takes ffmpeg about 1 to 1.6 s of CPU. Started before it is needed (while
    the dance is made, or the frames are drawn), it runs beside that work; :func:`encode_h264` then
    copies the finished track into the video. ``offset`` as in :func:`render_video` (frame 0 plays at
    ``offset`` s of the song; negative delays the song); ``seconds``: how much of the song the video
    needs, when known (else all of it from ``offset``: the video cuts it exactly). The track lives in a
    private temp folder, removed by :meth:`close` (or the ``with`` block), also when the run is
    interrupted.
    """

    def __init__(self, music: PathLike, offset: float = 0.0, seconds: Optional[float] = None):
        self.music, self.offset = Path(music), float(offset)
        aac = _aac(probe_audio(self.music))  # not a song: AudioError now, before anything is made
        self._dir = tempfile.TemporaryDirectory(prefix="choreo-soundtrack-")
        self.path = Path(self._dir.name) / "soundtrack.m4a"
        self._errors = tempfile.TemporaryFile(dir=self._dir.name)
        seek, delay = _song_offset(self.offset)
        cmd = [*_ffmpeg(), *seek, "-i", str(self.music), "-map", "0:a:0", "-vn", *aac, *delay]
        if seconds is not None:  # no more of the song than the video needs
            cmd += ["-t", f"{float(seconds) + 0.5:.6f}"]
        cmd += ["-f", "mp4", str(self.path)]
        self._proc: Optional[subprocess.Popen] = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self._errors)
        self._done: Optional[Path] = None

    def wait(self) -> Path:
        """The finished track (waits for ffmpeg); AudioError naming the song when it failed."""
        if self._done is None:
            if self._proc is None:
                raise AudioError(f"{self.music}: the soundtrack was closed")
            code = self._proc.wait()
            if code != 0:
                raise AudioError(f"{self.music}: cannot encode the soundtrack ({_last_error(self._errors, code)})")
            self._done = self.path
        return self._done

    def close(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()
        self._proc = None
        self._errors.close()
        self._dir.cleanup()

    def __enter__(self) -> "Soundtrack":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _ffmpeg() -> list[str]:
    """The start of every ffmpeg command here: no banner, no stdin, errors only, overwrite the temp output."""
    return [ffmpeg_exe(), "-hide_banner", "-nostdin", "-loglevel", "error", "-y"]


def _song_offset(offset: float) -> tuple[list[str], list[str]]:
    """ffmpeg arguments that put frame 0 at ``offset`` s of a song: (before its ``-i``: a seek, after: a
    delay filter for a negative offset)."""
    seek = ["-ss", f"{offset:.6f}"] if offset > 0 else []
    delay = ["-af", f"adelay=delays={int(round(-offset * 1000))}:all=1"] if offset < 0 else []
    return seek, delay


def _last_error(errors, code: int) -> str:
    """ffmpeg's last stderr line (from the temp file ``errors``), else its exit code."""
    errors.seek(0)
    lines = [x.strip() for x in errors.read().decode(errors="replace").splitlines() if x.strip()]
    return lines[-1] if lines else f"exit code {code}"


def _aac(stream: str) -> list[str]:
    """ffmpeg's AAC settings for a song whose audio stream ``probe_audio`` described: its fast coder (better
    and much faster at high bitrates than the default, ffmpeg's docs say), 160 kb/s, or 96 kb/s for a mono
    song: the encoder makes no more of mono, but spends 1.6x the time trying to reach 160 (a 3-minute
    song: 1.6 s against 1.0 s of CPU, for the same file)."""
    mono = re.search(r"\bmono\b|\b1 channels\b", stream) is not None
    return ["-c:a", "aac", "-aac_coder", "fast", "-b:a", "96k" if mono else "160k"]


FrameSource = Union[Iterable[np.ndarray], Callable[[int, int], Iterable[np.ndarray]]]


def encode_h264(
    frames: FrameSource,
    out_file: PathLike,
    size: tuple[int, int],
    fps: float,
    total: int,
    preset: str = "stick",
    crf: int = 23,
    music: Union[PathLike, Soundtrack, None] = None,
    music_offset: float = 0.0,
    progress: Progress = None,
    progress_every: int = 30,
    name: Optional[str] = None,
    i420: bool = False,
    parts: Optional[int] = 1,
) -> int:
    """Pipe ``total`` BGR uint8 frames ``(H, W, 3)`` to ffmpeg as an H.264 MP4 at ``out_file`` (the caller
    makes it atomic), with ``music`` muxed in as AAC when given (frame 0 at ``music_offset`` s of the song;
    negative delays it), or copied in when it is a :class:`Soundtrack` (encoded, offset, already).
    With ``i420``, the frames are already I420 (``H * W * 3 / 2`` bytes each, as
    ``cv2.COLOR_BGR2YUV_I420`` gives). ``preset``: an x264 preset, or "stick" (:data:`STICK_X264`). The one
    encoder of choreo's videos (render, export, overlay). Returns the frame count.

    ``frames`` is an iterable of the frames, or a function ``frames(start, stop)`` that gives frames
    ``start`` to ``stop - 1``: then the video is encoded by ``parts`` single-threaded x264 processes at
    once (``None``: one per core, up to 2, for a video of 10 s or more), in pieces (:func:`part_bounds`)
    joined without re-encoding. On 2 cores this is about 1.3x faster than one x264 with its own threads,
    whose lookahead runs on one core, and uses less CPU (benchmarks/bench_render.py).
    """
    x264 = _x264_args(preset)
    if callable(frames):
        parts = auto_parts(total, fps) if parts is None else max(1, min(int(parts), total))
    else:
        parts = 1
    if parts > 1:
        _encode_parts(frames, Path(out_file), size, fps, total, x264, crf, music, music_offset, progress,
                      progress_every, name or str(out_file), i420, parts)
        return total
    cmd = _video_input(size, fps)
    if isinstance(music, Soundtrack):  # already encoded (and offset): copied in
        cmd += ["-i", str(music.wait()), "-map", "0:v:0", "-map", "1:a:0", "-c:a", "copy"]
    elif music is not None:
        seek, delay = _song_offset(music_offset)
        cmd += [*seek, "-i", str(music), "-map", "0:v:0", "-map", "1:a:0", *_aac(probe_audio(music)), *delay]
    else:
        cmd += ["-map", "0:v:0"]
    cmd += ["-c:v", "libx264", *x264, "-crf", str(int(crf)), "-pix_fmt", "yuv420p",
            "-t", f"{total / fps:.6f}", "-movflags", "+faststart", "-f", "mp4", str(out_file)]  # fmt: skip
    stream = frames(0, total) if callable(frames) else frames

    def report(done: int) -> None:
        if progress and (done % progress_every == 0 or done == total):
            progress(done, total)

    _Encoder(cmd, name or str(out_file)).run(stream, i420, report)
    return total


def auto_parts(total: int, fps: float) -> int:
    """Pieces :func:`encode_h264` splits a video of ``total`` frames into: one per core, up to 2, from 10 s."""
    return 1 if total < 10 * fps else max(1, min(2, usable_cores()))


def _video_input(size: tuple[int, int], fps: float) -> list[str]:
    w, h = size
    return [*_ffmpeg(), "-f", "rawvideo", "-pix_fmt", "yuv420p", "-s", f"{w}x{h}", "-r", _fps_arg(fps), "-i", "pipe:0"]


def _ffmpeg_failed(name: str, errors, code: int) -> OutputError:
    return OutputError(f"{name}: ffmpeg failed ({_last_error(errors, code)})")


class _Encoder:
    """One ffmpeg process fed raw frames on its stdin; :meth:`kill` may be called from another thread."""

    def __init__(self, cmd: list[str], name: str):
        self.cmd, self.name = cmd, name
        self.proc: Optional[subprocess.Popen] = None
        self.killed = False

    def run(self, frames: Iterable[np.ndarray], i420: bool, report: Callable[[int], None]) -> None:
        with tempfile.TemporaryFile() as errors:
            self.proc = proc = subprocess.Popen(self.cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=errors)
            if self.killed:
                self.kill()
            try:
                for t, frame in enumerate(frames, 1):
                    # OpenCV's I420 conversion (BT.601, limited range, as ffmpeg assumes) is much cheaper
                    # than letting ffmpeg convert BGR, and halves the bytes through the pipe.
                    proc.stdin.write(frame if i420 else cv2.cvtColor(frame, cv2.COLOR_BGR2YUV_I420).data)
                    report(t)
                proc.stdin.close()
            except BrokenPipeError:
                pass
            except BaseException:
                self.kill()
                raise
            code = proc.wait()
            if code != 0:
                raise _ffmpeg_failed(self.name, errors, code)

    def kill(self) -> None:
        self.killed = True
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def part_bounds(total: int, workers: int) -> list[int]:
    """Frame bounds of the pieces :func:`encode_h264` makes with ``workers`` x264 processes at once: one
    large piece each (80 % of the video in all), then as many small ones (the last 20 %), handed to
    whichever worker is free, so that both end at about the same time even when one half of the dance
    is harder to encode (with two halves the workers ended up to 0.7 s apart)."""
    if workers <= 1:
        return [0, total]
    fractions = [0.8 / workers] * workers + [0.05] * 4
    bounds = np.round(np.concatenate([[0.0], np.cumsum(fractions)]) * total).astype(int)
    bounds[-1] = total
    return sorted(set(bounds.tolist()))


def _encode_parts(make, out_file: Path, size, fps, total, x264, crf, music, music_offset, progress, progress_every,
                  name: str, i420: bool, workers: int) -> None:
    """:func:`encode_h264` by ``workers`` threads at once, each drawing the frames of one piece after another
    (OpenCV and the pipe writes release the GIL) into its own single-threaded x264 (pieces:
    :func:`part_bounds`); then ffmpeg's concat demuxer joins the pieces and the soundtrack into
    ``out_file`` without re-encoding. A song given as a file is encoded meanwhile, as a :class:`Soundtrack`.
    ``progress`` is called from this thread only."""
    bounds = part_bounds(total, workers)
    n_parts = len(bounds) - 1
    with contextlib.ExitStack() as stack:
        folder = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="choreo-parts-")))
        if music is not None and not isinstance(music, Soundtrack):
            music = stack.enter_context(Soundtrack(music, music_offset, seconds=total / fps))
        files = [folder / f"part{k}.mp4" for k in range(n_parts)]
        encoders = [_Encoder(_video_input(size, fps) + ["-map", "0:v:0", "-c:v", "libx264", *x264, "-threads", "1",
                                                        "-crf", str(int(crf)), "-pix_fmt", "yuv420p", "-f", "mp4", str(f)], name)
                    for f in files]  # fmt: skip
        done = [0] * n_parts
        failures: list[BaseException] = []
        pieces = iter(range(n_parts))
        hand_out = threading.Lock()
        shown = [0]

        def report() -> None:
            n = sum(done)
            if progress and (n - shown[0] >= progress_every or n == total):
                shown[0] = n
                progress(n, total)

        def work() -> None:
            while not failures:
                with hand_out:
                    k = next(pieces, None)
                if k is None:
                    return

                def count(t: int, k: int = k) -> None:
                    done[k] = t

                try:
                    encoders[k].run(make(bounds[k], bounds[k + 1]), i420, count)
                except BaseException as exc:  # noqa: BLE001 - handed to the main thread
                    failures.append(exc)
                    for other in encoders:
                        other.kill()

        threads = [threading.Thread(target=work, name=f"choreo-encode-{k}", daemon=True) for k in range(min(workers, n_parts))]
        try:
            for thread in threads:
                thread.start()
            for thread in threads:
                while thread.is_alive():
                    thread.join(0.05)
                    report()
        except BaseException:
            failures.append(RuntimeError("interrupted"))  # no worker starts another piece
            for encoder in encoders:
                encoder.kill()
            for thread in threads:
                thread.join()
            raise
        if failures:
            raise failures[0]
        report()
        listing = folder / "parts.txt"
        quote = "'\\''"  # the concat demuxer's way to write ' inside a quoted path
        listing.write_text("".join(f"file '{f.as_posix().replace(chr(39), quote)}'\n" for f in files))
        cmd = [*_ffmpeg(), "-f", "concat", "-safe", "0", "-i", str(listing)]
        if music is not None:
            cmd += ["-i", str(music.wait()), "-map", "0:v:0", "-map", "1:a:0"]
        else:
            cmd += ["-map", "0:v:0"]
        cmd += ["-c", "copy", "-t", f"{total / fps:.6f}", "-movflags", "+faststart", "-f", "mp4", str(out_file)]
        with tempfile.TemporaryFile() as errors:
            code = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=errors).returncode
            if code != 0:
                raise _ffmpeg_failed(name, errors, code)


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
    follow: bool = False,
    preset: str = "stick",
    crf: int = 23,
    parts: Optional[int] = None,
) -> Path:
    """Render ``poses (T, 21, 2)`` (y up, at ``fps``) to an H.264 MP4 of T frames, T/fps seconds.

    ``music``: a song muxed in as AAC, in sync (frame 0 plays at ``music_offset`` seconds of the song;
    a negative offset delays the song), trimmed to the dance's length; or a :class:`Soundtrack` of it
    started earlier. ``colors``: left/right/centre
    RGB (mapping or 3-sequence, strings like '#ff8800' allowed); ``background`` RGB; ``line_width`` in
    pixels (default 3 at 480 lines). ``follow``: the camera follows the dancer across the floor (the
    1-second average of the hips stays centred; still one scale for the whole clip). ``preset``: "stick" (x264 tuned for stick figures,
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


def _video_frames(
    pixels: np.ndarray, size: tuple[int, int], rgb: Mapping[str, RGB], background: RGB, lw: int, head_radius: float
) -> Iterable[np.ndarray]:
    """The I420 frames of :func:`draw_frame` for each of ``pixels (T, 21, 2)`` on a plain background, drawn
    incrementally: each frame only clears, redraws and converts the box around the figure now and in the
    previous frame (the rest of a stick-figure frame is background). The same bytes as a full redraw and
    conversion of every frame (tested), at a fraction of the cost. Yields one reused buffer."""
    w, h = size
    bgr = {role: _bgr(c) for role, c in rgb.items()}
    styles = _bone_styles(bgr)
    bg = _bgr(background)
    ok = np.isfinite(pixels).all(-1)  # (T, 21)
    fixed = np.round(np.nan_to_num(pixels) * (1 << _SHIFT)).astype(np.int64)
    head_ok = ok[:, _HEAD]
    n_head = head_ok.sum(1)
    head_sum = np.where(head_ok[..., None], pixels[:, _HEAD], 0.0).sum(1)  # the mean of draw_frame, per frame
    with np.errstate(invalid="ignore", divide="ignore"):
        centres = np.round(head_sum / np.maximum(n_head, 1)[:, None] * (1 << _SHIFT)).astype(np.int64)
    draw_head = (n_head > 0) & (head_radius > 1)
    head_fixed = _head_fixed(head_radius)
    # The box each figure is drawn in: its joints and head circle, plus the line width and anti-aliasing.
    pad = lw + max(1, int(round(lw * 0.9))) + 4
    lo = np.where(ok[..., None], pixels, np.inf).min(axis=1) - pad  # (T, 2); inf when no joint is drawn
    hi = np.where(ok[..., None], pixels, -np.inf).max(axis=1) + pad
    r = head_radius + lw + 4
    centre_px = head_sum / np.maximum(n_head, 1)[:, None]
    lo = np.where(draw_head[:, None], np.minimum(lo, centre_px - r), lo)
    hi = np.where(draw_head[:, None], np.maximum(hi, centre_px + r), hi)
    empty = ~ok.any(1)[:, None]
    lo = np.where(empty, 0.0, np.clip(lo, 0, [w, h]))
    hi = np.where(empty, 0.0, np.clip(hi, 0, [w, h]))
    boxes = np.concatenate([np.floor(lo / 2) * 2, np.ceil(hi / 2) * 2], axis=1).astype(np.int64)  # x0 y0 x1 y1, even
    boxes[:, 2:] = np.maximum(boxes[:, 2:], boxes[:, :2])

    canvas = np.empty((h, w, 3), dtype=np.uint8)
    canvas[:] = bg
    frame = cv2.cvtColor(canvas, cv2.COLOR_BGR2YUV_I420).reshape(-1)
    y_plane = frame[: w * h].reshape(h, w)
    u_plane, v_plane = frame[w * h :].reshape(2, h // 2, w // 2)
    fixed_list, ok_list, centres_list, draw_list = fixed.tolist(), ok.tolist(), centres.tolist(), draw_head.tolist()
    previous = (0, 0, 0, 0)
    for t, box in enumerate(boxes.tolist()):
        x0, y0 = min(box[0], previous[0]), min(box[1], previous[1])
        x1, y1 = max(box[2], previous[2]), max(box[3], previous[3])
        if box[2] == box[0]:  # nothing to draw now: clear the previous figure
            x0, y0, x1, y1 = previous
        elif previous[2] == previous[0]:
            x0, y0, x1, y1 = box
        previous = box
        if x1 > x0 and y1 > y0:
            cv2.rectangle(canvas, (x0, y0), (x1 - 1, y1 - 1), bg, -1)
            _draw_fixed(canvas, fixed_list[t], ok_list[t], centres_list[t] if draw_list[t] else None, head_fixed, styles, lw)
            yuv = cv2.cvtColor(canvas[y0:y1, x0:x1], cv2.COLOR_BGR2YUV_I420)
            rw, rh = x1 - x0, y1 - y0
            y_plane[y0:y1, x0:x1] = yuv[:rh]
            chroma = yuv[rh:].reshape(2, rh // 2, rw // 2)
            u_plane[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = chroma[0]
            v_plane[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = chroma[1]
        yield frame


# ----------------------------------------------------------------------------------------------- sheet


def render_sheet(
    poses: np.ndarray,
    out_png: PathLike,
    n: int = 12,
    columns: Optional[int] = None,
    cell_size: tuple[int, int] = (200, 240),
    fps: float = 30.0,
    colors=None,
    background: Union[str, RGB] = DEFAULT_BACKGROUND,
    line_width: Optional[int] = None,
    force: bool = False,
    follow: bool = False,
    frames: Optional[Sequence[int]] = None,
) -> Path:
    """A contact sheet PNG of ``n`` evenly spaced frames of ``poses (T, 21, 2)``, each labelled with its time
    (or of the given ``frames``: e.g. a strip across a join).

    All cells share one fit (the same scale as a video of the clip), in ``columns`` columns (default
    up to 6) of ``cell_size`` (width, height) pixels. ``follow`` as in :func:`render_video`.
    """
    p = _following(_check_poses(poses), fps, follow)
    if n < 1:
        raise OutputError(f"a contact sheet needs n >= 1 frames, got {n}")
    out_png = Path(out_png)
    if out_png.suffix.lower() != ".png":
        raise OutputError(f"{out_png}: the contact sheet must be a .png file")
    if frames is not None:
        indices = np.clip(np.asarray(list(frames), int), 0, len(p) - 1)
        n = len(indices)
    n = min(n, len(p))
    cols = columns or min(n, 6)
    rows = -(-n // cols)
    cw, ch = check_size(cell_size)
    fit = fit_frame(p, (cw, ch))
    lw = line_width or max(2, default_line_width((cw, ch)))
    bg = _bgr(parse_color(background))
    sheet = np.empty((rows * ch, cols * cw, 3), dtype=np.uint8)
    sheet[:] = bg
    if frames is None:
        indices = np.linspace(0, len(p) - 1, n).round().astype(int)
    label = tuple(min(255, v + 110) for v in bg)
    for k, t in enumerate(indices):
        r, c = divmod(k, cols)
        cell = sheet[r * ch : (r + 1) * ch, c * cw : (c + 1) * cw]
        draw_frame(cell, fit.to_pixels(p[t]), colors, lw, fit.head_radius_px)
        cv2.putText(cell, f"{t / fps:.1f}s", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, label, 1, cv2.LINE_AA)
        cv2.rectangle(cell, (0, 0), (cw - 1, ch - 1), label, 1)
    ok, data = cv2.imencode(".png", sheet)
    if not ok:
        raise OutputError(f"{out_png}: could not encode the PNG")
    with atomic_path(out_png, force) as tmp:
        tmp.write_bytes(data.tobytes())
    return out_png
