"""The H.264 pipe writer: raw frames into ffmpeg's x264 (yuv420p MP4), with the song muxed in; a long
video by single-threaded x264 processes at once, in pieces joined by ffmpeg's concat demuxer without
re-encoding (:func:`encode_h264`, :func:`part_bounds`). The one encoder of choreo's videos (render,
export, overlay)."""

from __future__ import annotations

import contextlib
import subprocess
import tempfile
import threading
from pathlib import Path
from typing import Callable, Iterable, Optional, Union

import cv2
import numpy as np

from ..errors import OutputError
from ..media import usable_cores
from ..temporaries import TemporaryFolder
from .draw import PathLike, Progress
from .ffmpeg import ffmpeg_command, last_error, song_offset_args
from .soundtrack import Soundtrack, _aac, probe_audio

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


FrameSource = Union[Iterable[np.ndarray], Callable[[int, int], Iterable[np.ndarray]]]

#: ``colour`` of :func:`encode_h264`. "bt601": OpenCV's conversion with the BT.601 matrix, and no colour
#: tags (what players assume for SD video). "bt709": the BT.709 matrix in limited ("tv") range, and the
#: stream says so: colour primaries, transfer and matrix bt709, range tv, in the H.264 VUI and the MP4's
#: colr box. BT.709 is what players assume for an untagged HD video; pose videos are drawn in exact colours
#: that ControlNet reads back, which a player or reader decoding with another matrix than the one encoded
#: shifts (by up to 40 levels of the OpenPose palette).
COLOURS = ("bt601", "bt709")
BT709_TAGS = ("-colorspace", "bt709", "-color_primaries", "bt709", "-color_trc", "bt709", "-color_range", "tv")
_KR, _KB = 0.2126, 0.0722  # BT.709's luma weights of red and blue (green: the rest)
_KG = 1.0 - _KR - _KB
_Y709 = np.array([[_KB, _KG, _KR, 0.0]]) * (219.0 / 255.0) + np.array([[0.0, 0.0, 0.0, 16.0]])  # BGR -> Y 16..235
_UV709 = (np.array([[1 - _KB, -_KG, -_KR, 0.0], [-_KB, -_KG, 1 - _KR, 0.0]]) * (224.0 / 255.0)
          / np.array([[2 * (1 - _KB)], [2 * (1 - _KR)]]) + np.array([[0.0, 0.0, 0.0, 128.0]]))  # BGR -> Cb, Cr 16..240


def bt709_ycbcr(rgb: np.ndarray) -> np.ndarray:
    """RGB colours ``(..., 3)`` in 0..255 -> their BT.709 ``Y, Cb, Cr`` ``(..., 3)`` in tv range, unrounded:
    Y = 16 + 219 Y' / 255 with Y' = 0.2126 R + 0.7152 G + 0.0722 B; Cb, Cr = 128 + 224 (B - Y', R - Y') / 255
    / (2 (1 - 0.0722), 2 (1 - 0.2126))."""
    bgr = np.asarray(rgb, dtype=np.float64)[..., ::-1]
    y = bgr @ _Y709[0, :3] + _Y709[0, 3]
    uv = bgr @ _UV709[:, :3].T + _UV709[:, 3]
    return np.concatenate([y[..., None], uv], axis=-1)


def bgr_to_i420_bt709(frame: np.ndarray) -> np.ndarray:
    """A BGR uint8 frame (even width and height) -> I420 bytes with the BT.709 matrix in limited range:
    Y per pixel, Cb and Cr of each 2x2 block's mean colour (within half a level: the mean is rounded).

    Only the box around what is not black is converted (black is Y 16, Cb = Cr = 128): a pose drawing
    covers a third of its frame or less, so this costs about what OpenCV's whole-frame BT.601 conversion does."""
    h, w = frame.shape[:2]
    out = np.empty(h * w * 3 // 2, np.uint8)
    y, cb, cr = out[: h * w].reshape(h, w), out[h * w : h * w * 5 // 4].reshape(h // 2, w // 2), out[h * w * 5 // 4 :].reshape(h // 2, w // 2)
    cols = np.flatnonzero(frame.reshape(h, w * 3).max(axis=0)) // 3  # (the channels side by side)
    if len(cols) == 0:
        y[:] = 16
        cb[:] = cr[:] = 128
        return out
    x0, x1 = int(cols[0]) & ~1, min(w, (int(cols[-1]) + 2) & ~1)  # even bounds: whole 2x2 blocks
    rows = np.flatnonzero(frame[:, x0:x1].reshape(h, -1).max(axis=1))
    y0, y1 = int(rows[0]) & ~1, min(h, (int(rows[-1]) + 2) & ~1)
    if (x1 - x0) * (y1 - y0) < h * w:
        y[:] = 16
        cb[:] = cr[:] = 128
    crop = frame[y0:y1, x0:x1]
    y[y0:y1, x0:x1] = cv2.transform(crop, _Y709)  # rounded and saturated by OpenCV
    uv = cv2.transform(cv2.resize(crop, ((x1 - x0) // 2, (y1 - y0) // 2), interpolation=cv2.INTER_AREA), _UV709)
    cb[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = uv[..., 0]
    cr[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = uv[..., 1]
    return out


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
    colour: str = "bt601",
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

    ``colour``: "bt601" or "bt709" (:data:`COLOURS`, :func:`bgr_to_i420_bt709`); with ``i420`` the frames
    must already be in that matrix.
    """
    if colour not in COLOURS:
        raise OutputError(f"unknown colour matrix {colour!r} (one of {', '.join(COLOURS)})")
    x264 = _x264_args(preset) + (list(BT709_TAGS) if colour == "bt709" else [])
    convert = _converter(colour, i420)
    if callable(frames):
        parts = auto_parts(total, fps) if parts is None else max(1, min(int(parts), total))
    else:
        parts = 1
    if parts > 1:
        _encode_parts(frames, Path(out_file), size, fps, total, x264, crf, music, music_offset, progress,
                      progress_every, name or str(out_file), convert, parts, colour)
        return total
    cmd = _video_input(size, fps, colour)
    if isinstance(music, Soundtrack):  # already encoded (and offset): copied in
        cmd += ["-i", str(music.wait()), "-map", "0:v:0", "-map", "1:a:0", "-c:a", "copy"]
    elif music is not None:
        seek, delay = song_offset_args(music_offset)
        cmd += [*seek, "-i", str(music), "-map", "0:v:0", "-map", "1:a:0", *_aac(probe_audio(music)), *delay]
    else:
        cmd += ["-map", "0:v:0"]
    cmd += ["-c:v", "libx264", *x264, "-crf", str(int(crf)), "-pix_fmt", "yuv420p",
            "-t", f"{total / fps:.6f}", "-movflags", "+faststart", "-f", "mp4", str(out_file)]  # fmt: skip
    stream = frames(0, total) if callable(frames) else frames

    def report(done: int) -> None:
        if progress and (done % progress_every == 0 or done == total):
            progress(done, total)

    _Encoder(cmd, name or str(out_file)).run(stream, convert, report)
    return total


def auto_parts(total: int, fps: float) -> int:
    """Pieces :func:`encode_h264` splits a video of ``total`` frames into: one per core, up to 2, from 10 s."""
    return 1 if total < 10 * fps else max(1, min(2, usable_cores()))


def _video_input(size: tuple[int, int], fps: float, colour: str = "bt601") -> list[str]:
    """ffmpeg reading raw I420 frames from its stdin. For bt709 the input says so too: with the tags on
    the output only, ffmpeg's filter graph would convert the (already BT.709) frames from BT.601."""
    w, h = size
    tags = list(BT709_TAGS) if colour == "bt709" else []
    return [*ffmpeg_command(), "-f", "rawvideo", "-pix_fmt", "yuv420p", "-s", f"{w}x{h}", "-r", _fps_arg(fps), *tags, "-i", "pipe:0"]


def _converter(colour: str, i420: bool) -> Callable[[np.ndarray], object]:
    """BGR frame -> the I420 bytes written to ffmpeg (``i420``: the frames are already I420)."""
    if i420:
        return lambda frame: frame
    if colour == "bt709":
        return bgr_to_i420_bt709
    # OpenCV's I420 conversion (BT.601, limited range, as ffmpeg assumes of an untagged stream) is much
    # cheaper than letting ffmpeg convert BGR, and halves the bytes through the pipe.
    return lambda frame: cv2.cvtColor(frame, cv2.COLOR_BGR2YUV_I420).data


def _ffmpeg_failed(name: str, errors, code: int, cmd: list) -> OutputError:
    return OutputError(f"{name}: ffmpeg failed ({last_error(errors, code, [Path(cmd[-1]).parent])})")


class _Encoder:
    """One ffmpeg process fed raw frames on its stdin; :meth:`kill` may be called from another thread."""

    def __init__(self, cmd: list[str], name: str):
        self.cmd, self.name = cmd, name
        self.proc: Optional[subprocess.Popen] = None
        self.killed = False

    def run(self, frames: Iterable[np.ndarray], convert: Callable[[np.ndarray], object], report: Callable[[int], None]) -> None:
        """Feed ``frames`` to ffmpeg, each as ``convert(frame)`` (:func:`_converter`)."""
        with tempfile.TemporaryFile() as errors:
            self.proc = proc = subprocess.Popen(self.cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=errors)
            if self.killed:
                self.kill()
            try:
                for t, frame in enumerate(frames, 1):
                    # OpenCV's I420 conversion (BT.601, limited range, as ffmpeg assumes) is much cheaper
                    # than letting ffmpeg convert BGR, and halves the bytes through the pipe.
                    proc.stdin.write(convert(frame))
                    report(t)
                proc.stdin.close()
            except BrokenPipeError:
                pass
            except BaseException:
                self.kill()
                raise
            code = proc.wait()
            if code != 0:
                raise _ffmpeg_failed(self.name, errors, code, self.cmd)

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
                  name: str, convert: Callable[[np.ndarray], object], workers: int, colour: str = "bt601") -> None:
    """:func:`encode_h264` by ``workers`` threads at once, each drawing the frames of one piece after another
    (OpenCV and the pipe writes release the GIL) into its own single-threaded x264 (pieces:
    :func:`part_bounds`); then ffmpeg's concat demuxer joins the pieces and the soundtrack into
    ``out_file`` without re-encoding. A song given as a file is encoded meanwhile, as a :class:`Soundtrack`.
    ``progress`` is called from this thread only."""
    bounds = part_bounds(total, workers)
    n_parts = len(bounds) - 1
    with contextlib.ExitStack() as stack:
        folder = Path(stack.enter_context(TemporaryFolder("parts")))
        if music is not None and not isinstance(music, Soundtrack):
            music = stack.enter_context(Soundtrack(music, music_offset, seconds=total / fps))
        files = [folder / f"part{k}.mp4" for k in range(n_parts)]
        encoders = [_Encoder(_video_input(size, fps, colour) + ["-map", "0:v:0", "-c:v", "libx264", *x264, "-threads", "1",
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
                    encoders[k].run(make(bounds[k], bounds[k + 1]), convert, count)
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
        cmd = [*ffmpeg_command(), "-f", "concat", "-safe", "0", "-i", str(listing)]
        if music is not None:
            cmd += ["-i", str(music.wait()), "-map", "0:v:0", "-map", "1:a:0"]
        else:
            cmd += ["-map", "0:v:0"]
        cmd += ["-c", "copy", "-t", f"{total / fps:.6f}", "-movflags", "+faststart", "-f", "mp4", str(out_file)]
        with tempfile.TemporaryFile() as errors:
            code = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=errors).returncode
            if code != 0:
                raise _ffmpeg_failed(name, errors, code, cmd)
