"""Decode any audio file to mono float32 at ``SAMPLE_RATE`` (:func:`load_audio`).

Decoding: wav, flac, ogg, mp3 (and the other formats libsndfile knows) with soundfile; anything else
(m4a, aac, wma, opus in mp4, video files...) with the ffmpeg binary that imageio-ffmpeg ships; a file that
libsndfile cannot open is retried with ffmpeg. Every failure is an :class:`~choreo.errors.AudioError`
with one line naming the file and the reason.

Bounded memory: :func:`load_audio` streams the file in blocks (decode, downmix, resample), so only the
mono float32 result at 15360 Hz is held: 211 MiB for one hour.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import subprocess
import tempfile
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from ..errors import AudioError
from .frames import FPS, SAMPLE_RATE, frames_for_duration

# Formats that go to libsndfile first; everything else goes straight to ffmpeg.
SOUNDFILE_SUFFIXES = frozenset(
    {".wav", ".wave", ".flac", ".ogg", ".oga", ".mp3", ".aif", ".aiff", ".aifc", ".au", ".snd", ".caf", ".w64", ".rf64"}
)
_READ_BLOCK = 1 << 16  # frames per decoded block
MAX_SONG_SECONDS = 3 * 3600.0  # as inputs.MAX_FRAMES: far above any song to dance to (2 hours took 1 GB)
# A long "song" of fewer bytes than the lowest bitrate any real recording has (8 kb/s) is silence, or made to
# expand: a 1-MB FLAC of digital silence decodes to 2 hours (1 GB and 2 minutes of work).
MIN_BYTES_PER_SECOND, SPARSE_AFTER_SECONDS = 1000, 600.0


def _check_length(path: Path, seconds: float, size: int) -> None:
    """Refuse, while or before decoding, a song longer than the cap, or long and implausibly small."""
    if seconds > MAX_SONG_SECONDS:
        raise AudioError(f"{path}: {seconds / 60:,.0f} minutes or more of sound, longer than the "
                         f"{MAX_SONG_SECONDS / 60:.0f} minutes a song may have (cut it into parts)")
    if seconds > SPARSE_AFTER_SECONDS and size / seconds < MIN_BYTES_PER_SECOND:
        amount = f"{size / 1e6:,.1f} MB" if size >= 1e6 else f"{size / 1e3:,.0f} KB"
        raise AudioError(f"{path}: {amount} for {seconds / 60:,.0f} minutes or more of sound ({size / seconds:,.0f} "
                         "bytes a second, less than any real recording): silence, or not a song")


class _Resampler:
    """Downmix (mean of channels) and resample blocks of ``(n, channels)`` float32 frames into one buffer."""

    def __init__(self, sr_in: int, sr_out: int, expected_frames: int = 0):
        import soxr

        self.sr_in, self.sr_out = int(sr_in), int(sr_out)
        self.stream = None
        if self.sr_in != self.sr_out:
            self.stream = soxr.ResampleStream(self.sr_in, self.sr_out, 1, dtype="float32", quality="HQ")
        estimate = int(math.ceil(expected_frames * self.sr_out / self.sr_in)) + 64 if expected_frames > 0 else 0
        self.buffer = np.empty(estimate, dtype=np.float32)
        self.size = 0
        self.frames_in = 0
        self.chunks: list[np.ndarray] = []  # used instead of the buffer when the length is unknown

    def _append(self, mono: np.ndarray) -> None:
        if len(mono) == 0:
            return
        if self.size + len(mono) <= len(self.buffer):
            self.buffer[self.size : self.size + len(mono)] = mono
        else:
            if self.size:  # the estimate was short (or absent): continue in a list of chunks
                self.chunks.append(self.buffer[: self.size].copy())
                self.buffer = np.empty(0, dtype=np.float32)
                self.size = 0
            self.chunks.append(np.array(mono, dtype=np.float32))
            return
        self.size += len(mono)

    def feed(self, block: np.ndarray, last: bool = False) -> None:
        if block.ndim == 2:
            block = block.mean(axis=1, dtype=np.float32) if block.shape[1] > 1 else block[:, 0]
        block = np.ascontiguousarray(block, dtype=np.float32)
        self.frames_in += len(block)
        self._append(self.stream.resample_chunk(block, last=last) if self.stream is not None else block)

    def finish(self) -> np.ndarray:
        if self.stream is not None:
            self._append(self.stream.resample_chunk(np.zeros(0, dtype=np.float32), last=True))
        if self.chunks:
            if self.size:
                self.chunks.append(self.buffer[: self.size])
            return np.concatenate(self.chunks)
        return self.buffer[: self.size]


@contextlib.contextmanager
def _capture_fd2() -> Iterator[Callable[[], str]]:
    """Redirect the C-level stderr (fd 2) to a temp file, so that libmpg123's messages print nothing."""
    import sys

    with tempfile.TemporaryFile() as sink:
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(sink.fileno(), 2)
        text: list[str] = []
        try:
            yield lambda: "".join(text)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text.append(sink.read().decode("utf-8", "replace"))


class _CannotOpen(Exception):
    """libsndfile does not recognise the file: let ffmpeg try."""


def _read_soundfile(path: Path, sr: int) -> tuple[np.ndarray, int, int]:
    """Decode with libsndfile. Returns (mono audio at ``sr``, frames in the file, the file's rate)."""
    import soundfile as sf

    is_mp3 = path.suffix.lower() == ".mp3"
    capture = _capture_fd2() if is_mp3 else contextlib.nullcontext(lambda: "")
    with capture:
        try:
            handle = sf.SoundFile(str(path))
        except sf.LibsndfileError as exc:
            raise _CannotOpen(_libsndfile_reason(exc)) from None
        except (RuntimeError, TypeError, ValueError) as exc:
            raise _CannotOpen(str(exc)) from None
        with handle:
            declared, sr_in = int(handle.frames), int(handle.samplerate)
            if sr_in <= 0:
                raise AudioError(f"{path}: invalid sample rate {sr_in} in the header (corrupt file)")
            _check_wav_header(path, handle)
            size = path.stat().st_size
            if declared > 0:
                _check_length(path, declared / sr_in, size)
            resampler = _Resampler(sr_in, sr, declared)
            try:
                # Not handle.blocks(): it pads a short read (a truncated file) with the previous block's samples.
                while True:
                    block = handle.read(_READ_BLOCK, dtype="float32", always_2d=True)
                    if len(block) == 0:
                        break
                    if not np.isfinite(block).all():
                        raise AudioError(f"{path}: contains NaN or infinite samples (corrupt file)")
                    resampler.feed(block)
                    _check_length(path, resampler.frames_in / sr_in, size)  # a header that understates it
            except sf.LibsndfileError as exc:
                raise AudioError(f"{path}: corrupt or truncated ({_libsndfile_reason(exc)})") from None
    read = resampler.frames_in
    if read == 0:
        raise AudioError(f"{path}: no audio could be decoded (truncated or corrupt file)")
    if path.suffix.lower() in (".ogg", ".oga", ".opus") and _ogg_truncated(path):
        raise AudioError(f"{path}: truncated Ogg file ({read / sr_in:.1f} s decoded; the stream has no end: "
                         "the file was cut short)")
    if is_mp3 and declared > 0 and read < 0.99 * declared:
        raise AudioError(
            f"{path}: truncated mp3 ({read / sr_in:.1f} s decoded of the {declared / sr_in:.1f} s its header promises)"
        )
    return resampler.finish(), read, sr_in


def _ogg_truncated(path: Path) -> bool:
    """Whether an Ogg file lacks its end-of-stream page: every complete Ogg stream ends with a page whose
    header flags say "last" (0x04); a file cut short ends mid-stream, and libsndfile decodes what is there
    without a word (its length is taken from the last page it finds)."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - 65536 * 2))
            tail = f.read()
    except OSError:
        return False
    at = tail.rfind(b"OggS")
    if at < 0 or at + 27 > len(tail):
        return True
    flags = tail[at + 5]
    n_segments = tail[at + 26]
    body = at + 27 + n_segments
    if body > len(tail):
        return True
    page_end = body + sum(tail[at + 27: body])
    return not (flags & 0x04) or page_end > len(tail)


def _libsndfile_reason(exc: Exception) -> str:
    text = str(exc)
    text = re.sub(r"^Error opening '.*?': ", "", text)
    if "possibly a pipe" in text or "not a regular file" in text:
        # libsndfile's words for "no decoder of mine recognises these bytes" (the file is there: checked)
        return UNRECOGNISED
    return text.strip().rstrip(".") or type(exc).__name__


UNRECOGNISED = "not a sound format it knows"


def _check_wav_header(path: Path, handle) -> None:
    """libsndfile reads a truncated WAV without complaint; its log says the data chunk is short."""
    try:
        log = handle.extra_info
    except Exception:  # noqa: BLE001 - the log is a nicety
        return
    match = re.search(r"^data\s*:\s*(\d+)\s*\(should be (\d+)\)", log, flags=re.MULTILINE)
    if not match:
        return
    promised, present = int(match.group(1)), int(match.group(2))
    if present < promised < 0xFFFFFF00:  # 0xFFFFFFFF-ish sizes mean "unknown length" (streamed WAV)
        raise AudioError(
            f"{path}: truncated file (the header promises {promised} bytes of audio, {present} are present)"
        )


def _ffmpeg_error(path: Path, what: str, reason: str) -> AudioError:
    error = AudioError(f"{path}: {what} ({reason})")
    error.reason = reason  # type: ignore[attr-defined]  # for load_audio's combined message
    return error


def _ffmpeg_reason(text: str) -> str:
    """The most telling line of ffmpeg's error output, without the ``[demuxer @ 0x...]`` prefixes."""
    lines = []
    for line in text.splitlines():
        line = re.sub(r"\[[^\]]*@ 0x[0-9a-f]+\]\s*", "", line).strip()
        line = re.sub(r"^Error opening input( file)?s?:?\s*", "", line).strip()
        if line and not line.startswith(("Error opening input file", "Exiting")):
            lines.append(line)
    return lines[0].rstrip(".") if lines else "ffmpeg could not decode it"


def _read_ffmpeg(path: Path, sr: int) -> tuple[np.ndarray, int, int]:
    """Decode with imageio-ffmpeg's binary, streamed as 32-bit float WAV on a pipe.

    The channels and rate come from the WAV header ffmpeg writes, and the downmix and resampling are
    the same as for libsndfile (mean of channels, soxr HQ), so a song decodes the same either way.
    """
    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as exc:  # noqa: BLE001
        raise AudioError(
            f"{path}: needs ffmpeg to decode, which is unavailable ({exc}); convert it to WAV or FLAC"
        ) from None
    cmd = [exe, "-nostdin", "-hide_banner", "-v", "error", "-i", str(path), "-map", "0:a:0", "-vn", "-sn", "-dn",
           "-map_metadata", "-1", "-flags", "+bitexact", "-c:a", "pcm_f32le", "-f", "wav", "-"]
    size = path.stat().st_size
    with tempfile.TemporaryFile() as errors:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=errors, stdin=subprocess.DEVNULL)
        try:
            channels, sr_in = _read_wav_header(proc.stdout)
            resampler = _Resampler(sr_in, sr) if channels else None
            if resampler is not None:
                frame_bytes = 4 * channels
                pending = b""
                while True:
                    data = proc.stdout.read(_READ_BLOCK * frame_bytes)
                    if not data:
                        break
                    data = pending + data
                    usable = len(data) - len(data) % frame_bytes
                    pending = data[usable:]
                    block = np.frombuffer(data[:usable], dtype="<f4").reshape(-1, channels)
                    if not np.isfinite(block).all():
                        raise AudioError(f"{path}: contains NaN or infinite samples (corrupt file)")
                    resampler.feed(block)
                    _check_length(path, resampler.frames_in / sr_in, size)
        finally:
            proc.stdout.close()
            code = proc.wait()
        errors.seek(0)
        message = errors.read().decode("utf-8", "replace")
    if code != 0 or resampler is None:
        reason = _ffmpeg_reason(message)
        if "does not contain any stream" in message or "matches no streams" in message:
            reason = "no audio stream"
        raise _ffmpeg_error(path, "not a readable audio file", reason)
    if message.strip():  # ffmpeg went on past decoding errors: the file is damaged
        raise _ffmpeg_error(path, "corrupt or truncated", _ffmpeg_reason(message))
    if resampler.frames_in == 0:
        raise AudioError(f"{path}: no audio could be decoded (truncated or corrupt file)")
    return resampler.finish(), resampler.frames_in, sr_in


def _read_wav_header(stream) -> tuple[int, int]:
    """Parse the RIFF header that ffmpeg writes on a pipe; return (channels, sample rate), (0, 0) if none."""

    def read_exact(n: int) -> bytes:
        data = b""
        while len(data) < n:
            more = stream.read(n - len(data))
            if not more:
                break
            data += more
        return data

    head = read_exact(12)
    if len(head) < 12 or head[:4] != b"RIFF" or head[8:12] != b"WAVE":
        return 0, 0
    channels = rate = 0
    while True:
        chunk = read_exact(8)
        if len(chunk) < 8:
            return 0, 0
        chunk_id, size = chunk[:4], int.from_bytes(chunk[4:8], "little")
        if chunk_id == b"data":
            return channels, rate
        body = read_exact(size + (size & 1))
        if chunk_id == b"fmt " and len(body) >= 8:
            channels = int.from_bytes(body[2:4], "little")
            rate = int.from_bytes(body[4:8], "little")


def load_audio(path: str | os.PathLike, sr: int = SAMPLE_RATE) -> np.ndarray:
    """Decode any audio file to mono float32 ``(n_samples,)`` at ``sr`` Hz.

    Channels are averaged; any input rate is resampled with soxr (HQ). The file is streamed in blocks,
    so the memory used is the result plus a few blocks (221 MB for one hour at 15360 Hz).
    wav/flac/ogg/mp3/aiff... go through libsndfile, the rest (m4a, aac, ...) through ffmpeg.

    Raises :class:`AudioError` (one line naming the file) for a missing path, a folder, an empty,
    non-audio, corrupt or truncated file, and audio shorter than one frame (1/30 s).
    """
    path = Path(path)
    if not path.exists():
        raise AudioError(f"{path}: no such file")
    if path.is_dir():
        raise AudioError(f"{path}: is a folder, not an audio file")
    from ..inputs import check_file

    check_file(path, AudioError, what="song")  # a FIFO or /dev/zero is refused before it is opened (it would hang)
    from ..inputs import check_unchanged, file_version

    version = file_version(path)  # a song cut or rewritten while it is decoded is refused, not half-danced
    try:
        size = path.stat().st_size
        with open(path, "rb"):
            pass
    except OSError as exc:
        from ..messages import os_error_sentence

        raise AudioError(f"cannot be read: {os_error_sentence(exc, path)}") from None
    if size == 0:
        raise AudioError(f"{path}: empty file (0 bytes)")
    if int(sr) <= 0:
        raise ValueError(f"sr must be positive, got {sr}")

    attempts: list[str] = []
    result = None
    if path.suffix.lower() in SOUNDFILE_SUFFIXES:
        try:
            result = _read_soundfile(path, int(sr))
        except _CannotOpen as exc:
            attempts.append(f"libsndfile: {exc}")
    if result is None:
        try:
            result = _read_ffmpeg(path, int(sr))
        except AudioError as exc:
            if not attempts:
                raise
            reason = getattr(exc, "reason", str(exc))
            what = "not an audio file" if attempts == [f"libsndfile: {UNRECOGNISED}"] else "not a readable audio file"
            raise AudioError(f"{path}: {what} ({'; '.join(attempts)}; ffmpeg: {reason})") from None
    check_unchanged(path, version, AudioError)
    audio, frames_in, sr_in = result
    if frames_for_duration(frames_in, sr_in) < 1 or frames_in * FPS < sr_in:
        raise AudioError(
            f"{path}: too short ({1000.0 * frames_in / sr_in:.1f} ms; "
            f"at least one dance frame, {1000.0 / FPS:.1f} ms, is needed)"
        )
    return audio
