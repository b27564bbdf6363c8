"""Stick-figure video of a dance, with the music muxed in, and contact sheets of frames.

Poses are ``(T, 21, 2)`` y-up in any units (model space, metres or pixels): the whole clip is fitted
into the frame with one scale for all frames, so the figure does not pulse. Frames are drawn with
OpenCV and piped as raw BGR to the ffmpeg binary of imageio-ffmpeg (H.264, yuv420p, MP4); the song is
muxed in sync (frame 0 = time ``music_offset`` of the song) and trimmed to the dance's length. Files are
written atomically (an interrupted render leaves nothing at the output path).
"""

from __future__ import annotations

import os
import re
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Mapping, Optional, Sequence, Union

import cv2
import numpy as np

from . import skeleton
from .errors import AudioError, MotionError, OutputError
from .io_utils import atomic_path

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
    lw = max(1, int(line_width))
    for b in _ORDER:
        a, c = skeleton.BONES[b]
        if ok[a] and ok[c]:
            cv2.line(canvas, tuple(map(int, fixed[a])), tuple(map(int, fixed[c])), bgr[_ROLES[b]], lw, cv2.LINE_AA, _SHIFT)
    if joint_dots:
        dot = max(1, int(round(lw * 0.9))) << _SHIFT
        for j in range(skeleton.NUM_JOINTS):
            if ok[j]:
                role = "left" if j in skeleton.LEFT else "right" if j in skeleton.RIGHT else "center"
                cv2.circle(canvas, tuple(map(int, fixed[j])), dot, bgr[role], -1, cv2.LINE_AA, _SHIFT)
    head = [j for j in _HEAD if ok[j]]
    if head:
        if head_radius is None:
            neck, hip = _J["Neck"], _J["MidHip"]
            torso = float(np.linalg.norm(pts[neck] - pts[hip])) if ok[neck] and ok[hip] else 0.0
            head_radius = HEAD_RADIUS * torso
        if head_radius > 1:
            centre = np.round(pts[head].mean(0) * (1 << _SHIFT)).astype(np.int64)
            cv2.circle(canvas, tuple(map(int, centre)), int(round(head_radius * (1 << _SHIFT))), bgr["center"], lw,
                       cv2.LINE_AA, _SHIFT)  # fmt: skip
    return canvas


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


def probe_audio(music: PathLike) -> None:
    """Raise AudioError unless ``music`` is a file ffmpeg can read with an audio stream."""
    music = Path(music)
    if not music.is_file():
        raise AudioError(f"{music}: no such music file")
    result = subprocess.run(
        [ffmpeg_exe(), "-hide_banner", "-nostdin", "-i", str(music)], capture_output=True, text=True, errors="replace"
    )
    info = result.stderr
    if re.search(r"Stream #\S+.*: Audio:", info):
        return
    last = [line.strip() for line in info.splitlines() if line.strip()]
    reason = "no audio stream" if "Stream #" in info else (last[-1] if last else "unreadable")
    raise AudioError(f"{music}: cannot use as music ({reason})")


def _fps_arg(fps: float) -> str:
    for num, den in ((30000, 1001), (24000, 1001), (60000, 1001)):
        if abs(fps - num / den) < 1e-6:
            return f"{num}/{den}"
    return f"{fps:.6f}".rstrip("0").rstrip(".")


def encode_h264(
    frames: Iterable[np.ndarray],
    out_file: PathLike,
    size: tuple[int, int],
    fps: float,
    total: int,
    preset: str = "veryfast",
    crf: int = 23,
    music: Optional[PathLike] = None,
    music_offset: float = 0.0,
    progress: Progress = None,
    progress_every: int = 30,
    name: Optional[str] = None,
) -> int:
    """Pipe ``total`` BGR uint8 frames ``(H, W, 3)`` to ffmpeg as an H.264 MP4 at ``out_file`` (the caller
    makes it atomic), with ``music`` muxed in as AAC when given (frame 0 at ``music_offset`` s of the song;
    negative delays it). The one encoder of choreo's videos (render, export). Returns the frame count."""
    w, h = size
    cmd = [ffmpeg_exe(), "-hide_banner", "-nostdin", "-loglevel", "error", "-y",
           "-f", "rawvideo", "-pix_fmt", "yuv420p", "-s", f"{w}x{h}", "-r", _fps_arg(fps), "-i", "pipe:0"]  # fmt: skip
    if music is not None:
        if music_offset > 0:
            cmd += ["-ss", f"{music_offset:.6f}"]
        cmd += ["-i", str(music)]
    cmd += ["-map", "0:v:0"]
    if music is not None:
        cmd += ["-map", "1:a:0", "-c:a", "aac", "-b:a", "160k"]
        if music_offset < 0:
            cmd += ["-af", f"adelay=delays={int(round(-music_offset * 1000))}:all=1"]
    cmd += ["-c:v", "libx264", "-preset", preset, "-crf", str(int(crf)), "-pix_fmt", "yuv420p",
            "-t", f"{total / fps:.6f}", "-movflags", "+faststart", "-f", "mp4", str(out_file)]  # fmt: skip
    with tempfile.TemporaryFile() as errors:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=errors)
        try:
            for t, frame in enumerate(frames):
                # OpenCV's I420 conversion (BT.601, limited range, as ffmpeg assumes) is much cheaper
                # than letting ffmpeg convert BGR, and halves the bytes through the pipe.
                proc.stdin.write(cv2.cvtColor(frame, cv2.COLOR_BGR2YUV_I420).data)
                if progress and (t % progress_every == progress_every - 1 or t == total - 1):
                    progress(t + 1, total)
            proc.stdin.close()
        except BrokenPipeError:
            pass
        except BaseException:
            proc.kill()
            proc.wait()
            raise
        code = proc.wait()
        if code != 0:
            errors.seek(0)
            lines = [x.strip() for x in errors.read().decode(errors="replace").splitlines() if x.strip()]
            raise OutputError(f"{name or out_file}: ffmpeg failed ({lines[-1] if lines else f'exit code {code}'})")
    return total


def render_video(
    poses: np.ndarray,
    out_path: PathLike,
    music: Optional[PathLike] = None,
    fps: float = 30.0,
    size: tuple[int, int] = (640, 480),
    colors=None,
    background: Union[str, RGB] = DEFAULT_BACKGROUND,
    line_width: Optional[int] = None,
    force: bool = False,
    progress: Progress = None,
    music_offset: float = 0.0,
    follow: bool = False,
    preset: str = "veryfast",
    crf: int = 23,
) -> Path:
    """Render ``poses (T, 21, 2)`` (y up, at ``fps``) to an H.264 MP4 of T frames, T/fps seconds.

    ``music``: a song muxed in as AAC, in sync (frame 0 plays at ``music_offset`` seconds of the song;
    a negative offset delays the song), trimmed to the dance's length. ``colors``: left/right/centre
    RGB (mapping or 3-sequence, strings like '#ff8800' allowed); ``background`` RGB; ``line_width`` in
    pixels (default 3 at 480 lines). ``follow``: the camera follows the dancer across the floor (the
    1-second average of the hips stays centred; still one scale for the whole clip). ``preset``: the x264 preset (veryfast: the same file size as
    fast for stick figures at 2/3 of its CPU time, see benchmarks/bench_render.py). Refuses to overwrite ``out_path`` unless ``force``. Calls
    ``progress(done, total)`` as frames are written. Returns ``out_path``.
    """
    p = _following(_check_poses(poses), fps, follow)
    w, h = check_size(size)
    if not (np.isfinite(fps) and 1 <= fps <= 240):
        raise OutputError(f"fps must be between 1 and 240, got {fps}")
    if music is not None:
        probe_audio(music)
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".mp4":
        raise OutputError(f"{out_path}: the video must be an .mp4 file")
    rgb = _colors(colors)
    fit = fit_frame(p, (w, h))
    pixels = fit.to_pixels(p)  # (T, 21, 2)
    lw = line_width or default_line_width((w, h))
    background_bgr = np.empty((h, w, 3), dtype=np.uint8)
    background_bgr[:] = _bgr(parse_color(background))
    canvas = np.empty_like(background_bgr)

    def frames():
        for t in range(len(p)):
            np.copyto(canvas, background_bgr)
            draw_frame(canvas, pixels[t], rgb, lw, fit.head_radius_px)
            yield canvas

    with atomic_path(out_path, force) as tmp:
        encode_h264(frames(), tmp, (w, h), fps, len(p), preset=preset, crf=crf, music=music,
                    music_offset=music_offset, progress=progress, name=str(out_path))
    return out_path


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
) -> Path:
    """A contact sheet PNG of ``n`` evenly spaced frames of ``poses (T, 21, 2)``, each labelled with its time.

    All cells share one fit (the same scale as a video of the clip), in ``columns`` columns (default
    up to 6) of ``cell_size`` (width, height) pixels. ``follow`` as in :func:`render_video`.
    """
    p = _following(_check_poses(poses), fps, follow)
    if n < 1:
        raise OutputError(f"a contact sheet needs n >= 1 frames, got {n}")
    out_png = Path(out_png)
    if out_png.suffix.lower() != ".png":
        raise OutputError(f"{out_png}: the contact sheet must be a .png file")
    n = min(n, len(p))
    cols = columns or min(n, 6)
    rows = -(-n // cols)
    cw, ch = check_size(cell_size)
    fit = fit_frame(p, (cw, ch))
    lw = line_width or max(2, default_line_width((cw, ch)))
    bg = _bgr(parse_color(background))
    sheet = np.empty((rows * ch, cols * cw, 3), dtype=np.uint8)
    sheet[:] = bg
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
