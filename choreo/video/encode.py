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

    _Encoder(cmd, name or str(out_file)).run(stream, i420, report)
    return total


def auto_parts(total: int, fps: float) -> int:
    """Pieces :func:`encode_h264` splits a video of ``total`` frames into: one per core, up to 2, from 10 s."""
    return 1 if total < 10 * fps else max(1, min(2, usable_cores()))


def _video_input(size: tuple[int, int], fps: float) -> list[str]:
    w, h = size
    return [*ffmpeg_command(), "-f", "rawvideo", "-pix_fmt", "yuv420p", "-s", f"{w}x{h}", "-r", _fps_arg(fps), "-i", "pipe:0"]


def _ffmpeg_failed(name: str, errors, code: int) -> OutputError:
    return OutputError(f"{name}: ffmpeg failed ({last_error(errors, code)})")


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
        cmd = [*ffmpeg_command(), "-f", "concat", "-safe", "0", "-i", str(listing)]
        if music is not None:
            cmd += ["-i", str(music.wait()), "-map", "0:v:0", "-map", "1:a:0"]
        else:
            cmd += ["-map", "0:v:0"]
        cmd += ["-c", "copy", "-t", f"{total / fps:.6f}", "-movflags", "+faststart", "-f", "mp4", str(out_file)]
        with tempfile.TemporaryFile() as errors:
            code = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=errors).returncode
            if code != 0:
                raise _ffmpeg_failed(name, errors, code)
