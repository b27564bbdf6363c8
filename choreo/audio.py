"""Load any audio file and compute the paper's music features at exactly 30 frames per second.

This module owns the audio constants (like whisper's ``audio.py``)::

    FPS = 30              dance and music frames per second
    SAMPLE_RATE = 15360   Hz; every song is resampled to it (soxr "HQ", streamed block by block)
    HOP_LENGTH = 512      samples per frame: 15360 / 512 = 30 exactly
    N_FFT = 1024          STFT / RMS / YIN window (66.7 ms)

Features (paper, section 3): the waveform is first scaled so that its RMS is ``TARGET_RMS`` (0.1), then
36 channels per frame, in this order (see ``FEATURE_NAMES``)::

    0-19   mfcc_00..mfcc_19   librosa MFCC (20) of a 128-band log-mel spectrogram (0-7680 Hz)
    20-31  chroma_C..chroma_B librosa constant-Q chroma (36 bins/octave, 7 octaves C1-B7, tuning estimated)
    32     pitch              YIN f0 as a MIDI note number (C2-C7, i.e. 36-96); 0 in silent frames
    33     rms                RMS of the normalised waveform in the frame's window
    34     beat               1.0 at the frames of librosa's beat tracker, else 0
    35     onset              librosa onset strength (spectral flux of the log-mel spectrogram)

Time alignment: frame t is centred on audio time t / 30 s (librosa's centred frames with zero padding),
so it lines up one-to-one with dance frame t. A song of ``n`` samples at rate ``sr`` has
``T = floor(n * 30 / sr + 1/2)`` frames: the duration times 30, **rounded half up** (see
:func:`frames_for_duration`).

Why these choices:

- **15360 Hz, hop 512.** The hop of a 30-fps frame must be an integer, and librosa's CQT is only fast when
  the hop is divisible by 2^(n_octaves - 1) (it then halves the signal once per octave instead of using
  ever longer filters): 22050 Hz gives hop 735 (odd: 15-18 s for 3 minutes), 24000 Hz gives hop 800 = 32 * 25
  (6 octaves at most, ~2.3 s of features), 15360 Hz gives 512 = 2^9, so librosa's default 7-octave chroma
  (C1-B7) runs on the fast path, and the whole feature set takes 1.2-1.8 s for 3 minutes (benchmarks/
  bench_audio.py; the 24 kHz hop-800 option measured 2.3 s with one octave less). The cost is the band
  above 7.68 kHz, which only the MFCC and onset channels could see (cymbal sizzle); chroma tops out at
  4 kHz anyway.
- **Pitch with YIN, not pYIN.** pYIN is YIN plus a hidden-Markov voicing/octave smoother over hundreds of
  pitch states, and costs ~0.4 s per 10 s of audio; YIN itself (librosa.yin) is the exact deterministic
  estimator underneath, runs on the same centred frames (window 1024, hop 512) in ~0.25 s per 3 minutes,
  and needs no voicing model for music (a song is rarely unvoiced; silent frames are set to 0 by an RMS
  gate). The MIDI scale makes the channel linear in musical interval rather than in Hz.
- **Beats on a 60-fps onset envelope.** The beat tracker's tempo resolution is one frame of lag:
  at 30 fps that is up to 3 % at 175 BPM. The mel spectrogram is computed at hop 256 (60 fps), its even
  frames are exactly the 30-fps frames (used for MFCC and the onset channel), and librosa's tempo
  estimate and beat tracker run on the 60-fps onset envelope, halving the error. Beat times are kept
  in seconds; the beat channel marks the nearest 30-fps frame. The envelope gets two beats of zeros
  appended before tracking, so that librosa's path cannot end early on the envelope's last frame
  (see ``_track_beats``).
- **Bounded memory.** :func:`load_audio` streams the file in blocks (decode, downmix, resample), so only
  the mono float32 result at 15360 Hz is held: 211 MiB for one hour. :func:`music_features` works in chunks
  of ``CHUNK_SECONDS`` with ``CONTEXT_SECONDS`` of context on each side (longer than every analysis
  window), so the chunked result is the same as a one-piece analysis. Only the 60-fps log-mel
  spectrogram (105 MiB per hour) and the features are kept whole, because the dB floor (80 dB below the
  song's peak), the onset envelope and the beat tracker look at the whole song; the steps over the
  whole song (MFCC, onset strength, the tempogram behind the tempo) run in blocks of frames with the
  context they need, so none of them makes a song-sized temporary (librosa's tempogram alone would be
  1.3 GB for an hour). Measured: ~640 MB peak RSS for a 1-hour file, ~230 MB of which is librosa/scipy/numba.
- **Exactly librosa.** Every channel and the tempo equal the librosa call on the whole normalised song
  at 30 fps (``tests/test_audio.py::test_channels_equal_librosa_on_the_whole_song``); the chunking is
  only a way to compute the same numbers in bounded memory. The beats differ from a plain
  ``librosa.beat.beat_track`` only by the end-of-song fix above. The tuning of songs longer than 2 minutes is
  estimated on 8 excerpts of 15 s (librosa would run its pitch tracker over the whole song).

Decoding: wav, flac, ogg, mp3 (and the other formats libsndfile knows) with soundfile; anything else
(m4a, aac, wma, opus in mp4, video files...) with the ffmpeg binary that imageio-ffmpeg ships; a file that
libsndfile cannot open is retried with ffmpeg. Every failure is an :class:`~choreo.errors.AudioError`
with one line naming the file and the reason.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import subprocess
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Optional

import numpy as np

from .conditioning import beat_frames
from .constants import FPS
from .errors import AudioError
from .io_utils import load_numpy, save_npz

SAMPLE_RATE = 15360  # Hz; SAMPLE_RATE / HOP_LENGTH == FPS exactly, and HOP_LENGTH is a power of two
HOP_LENGTH = 512  # samples per frame
N_FFT = 1024  # analysis window of the STFT, RMS and YIN (66.7 ms)
N_MELS = 128  # mel bands under the MFCC and onset channels
N_MFCC = 20
CHROMA_FMIN_NOTE = "C1"  # constant-Q chroma: 7 octaves C1..B7, 36 bins per octave (librosa's defaults)
CHROMA_OCTAVES = 7
CHROMA_BINS_PER_OCTAVE = 36
PITCH_FMIN_NOTE, PITCH_FMAX_NOTE = "C2", "C7"  # YIN search range (65.4 Hz .. 2093 Hz)
TARGET_RMS = 0.1  # the volume normalisation: every song is scaled to this RMS (-20 dBFS) first
SILENT_FRAME_RMS = 1e-4  # frames quieter than this (60 dB below TARGET_RMS) get pitch 0
TOP_DB = 80.0  # log-mel floor below the song's loudest bin (librosa's default)
ONSET_OVERSAMPLE = 2  # the beat tracker's onset envelope runs at FPS * ONSET_OVERSAMPLE
CHUNK_SECONDS = 60.0  # music_features analyses long songs in pieces of this length ...
CONTEXT_SECONDS = 2.0  # ... with this much context each side (> the 1.6 s longest CQT filter)
TUNING_EXCERPTS, TUNING_EXCERPT_SECONDS = 8, 15.0  # tuning of songs > 2 min: estimated on 8 x 15 s
FORMAT_VERSION = 1  # of the .music.npz files; bump when the features change

_CHROMA_NOTES = ["C", "C#", "D", "D#", "E", "F", "F#", "G", "G#", "A", "A#", "B"]
FEATURE_NAMES: tuple[str, ...] = (
    *(f"mfcc_{i:02d}" for i in range(N_MFCC)),
    *(f"chroma_{note}" for note in _CHROMA_NOTES),
    "pitch",
    "rms",
    "beat",
    "onset",
)
NUM_FEATURES = 36
assert len(FEATURE_NAMES) == NUM_FEATURES and SAMPLE_RATE == FPS * HOP_LENGTH

# Where each group of channels lives in the (T, 36) matrix.
MFCC = slice(0, 20)
CHROMA = slice(20, 32)
PITCH, RMS, BEAT, ONSET = 32, 33, 34, 35

# Formats that go to libsndfile first; everything else goes straight to ffmpeg.
SOUNDFILE_SUFFIXES = frozenset(
    {".wav", ".wave", ".flac", ".ogg", ".oga", ".mp3", ".aif", ".aiff", ".aifc", ".au", ".snd", ".caf", ".w64", ".rf64"}
)
_READ_BLOCK = 1 << 16  # frames per decoded block
_COLUMN_BLOCK = 4096  # frames per block in the whole-song steps (MFCC, onset, tempogram)

ProgressCallback = Callable[[int, int], None]  # (frames done, frames total)


# ----------------------------------------------------------------------------------------------- loading


def frames_for_duration(n_samples: int, sr: int) -> int:
    """Number of 30-fps frames of ``n_samples`` at ``sr``: ``floor(n_samples * FPS / sr + 1/2)``.

    This is the duration times 30 rounded half up, computed in integers so that no float rounding can
    change it.
    """
    return (2 * int(n_samples) * FPS + int(sr)) // (2 * int(sr))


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
    with capture as decoder_messages:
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
            except sf.LibsndfileError as exc:
                raise AudioError(f"{path}: corrupt or truncated ({_libsndfile_reason(exc)})") from None
    read = resampler.frames_in
    if read == 0:
        raise AudioError(f"{path}: no audio could be decoded (truncated or corrupt file)")
    if is_mp3 and declared > 0 and read < 0.99 * declared:
        raise AudioError(
            f"{path}: truncated mp3 ({read / sr_in:.1f} s decoded of the {declared / sr_in:.1f} s its header promises)"
        )
    return resampler.finish(), read, sr_in


def _libsndfile_reason(exc: Exception) -> str:
    text = str(exc)
    text = re.sub(r"^Error opening '.*?': ", "", text)
    return text.strip().rstrip(".") or type(exc).__name__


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
    try:
        size = path.stat().st_size
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise AudioError(f"{path}: cannot be read ({exc.strerror or exc})") from None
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
            raise AudioError(f"{path}: not a readable audio file ({'; '.join(attempts)}; ffmpeg: {reason})") from None
    audio, frames_in, sr_in = result
    if frames_for_duration(frames_in, sr_in) < 1 or frames_in * FPS < sr_in:
        raise AudioError(
            f"{path}: too short ({1000.0 * frames_in / sr_in:.1f} ms; "
            f"at least one dance frame, {1000.0 / FPS:.1f} ms, is needed)"
        )
    return audio


# ---------------------------------------------------------------------------------------------- features


@dataclass
class MusicFeatures:
    """The music side of a song, aligned with 30-fps dance frames."""

    features: np.ndarray  # (T, 36) float32; row t describes audio time t / fps seconds
    beat_times: np.ndarray  # (B,) float64 seconds of the beats found by librosa's beat tracker
    tempo: float  # BPM from the beat tracker (0.0 when there are no beats, e.g. silence)
    duration: float  # seconds of audio
    sr: int = SAMPLE_RATE  # sample rate the features were computed at
    hop: int = HOP_LENGTH  # samples per frame at ``sr``
    fps: int = FPS  # frames per second (sr / hop)
    names: tuple[str, ...] = field(default_factory=lambda: FEATURE_NAMES)  # (36,) channel names

    @property
    def n_frames(self) -> int:
        """T, the number of frames."""
        return int(self.features.shape[0])

    def save(self, path: str | os.PathLike, force: bool = False) -> Path:
        """Write an ``.npz`` (atomically; an existing file is refused unless ``force``)."""
        return save_npz(
            path,
            force=force,
            features=np.asarray(self.features, dtype=np.float32),
            names=np.array(list(self.names), dtype=np.str_),
            fps=np.int64(self.fps),
            sr=np.int64(self.sr),
            hop=np.int64(self.hop),
            beat_times=np.asarray(self.beat_times, dtype=np.float64),
            tempo=np.float64(self.tempo),
            duration=np.float64(self.duration),
            format_version=np.int64(FORMAT_VERSION),
        )

    @classmethod
    def load(cls, path: str | os.PathLike) -> "MusicFeatures":
        """Read a file written by :meth:`save`; other format versions are refused with an AudioError."""
        path = Path(path)
        if not path.is_file():
            what = "no such file" if not path.exists() else "is a folder, not a .music.npz file"
            raise AudioError(f"{path}: {what}")
        keys = ("features", "names", "fps", "sr", "hop", "beat_times", "tempo", "duration", "format_version")
        try:
            with load_numpy(path, archive=True) as data:
                missing = [key for key in keys if key not in data.files]
                if "format_version" not in missing and int(data["format_version"]) != FORMAT_VERSION:
                    raise AudioError(
                        f"{path}: music features of format version {int(data['format_version'])}, this choreo reads "
                        f"version {FORMAT_VERSION}: re-extract them with `choreo extract SONG --force`"
                    )
                if missing:
                    raise AudioError(f"{path}: not a choreo music-feature file (missing {', '.join(missing)})")
                values = {key: data[key] for key in keys}
        except AudioError:
            raise
        except Exception as exc:  # noqa: BLE001 - zip/pickle/format errors all mean "not our file"
            raise AudioError(f"{path}: not a choreo music-feature file ({type(exc).__name__}: {exc})") from None
        features = np.asarray(values["features"], dtype=np.float32)
        names = tuple(str(n) for n in values["names"])
        if features.ndim != 2 or features.shape[1] != len(names):
            raise AudioError(f"{path}: features of shape {features.shape} do not match its {len(names)} channel names")
        return cls(
            features=features,
            beat_times=np.asarray(values["beat_times"], dtype=np.float64),
            tempo=float(values["tempo"]),
            duration=float(values["duration"]),
            sr=int(values["sr"]),
            hop=int(values["hop"]),
            fps=int(values["fps"]),
            names=names,
        )


def beat_channel(beat_times: np.ndarray, n_frames: int, fps: int = FPS) -> np.ndarray:
    """One-hot beat channel ``(n_frames,)`` float32: 1 at the frame nearest each beat time (seconds).

    Frames come from :func:`choreo.conditioning.beat_frames` (rounded half up), the one rounding that
    the rhythm channels use too; beats outside the clip are dropped.
    """
    channel = np.zeros(int(n_frames), dtype=np.float32)
    channel[beat_frames(beat_times, int(n_frames), fps)] = 1.0
    return channel


def _global_rms(y: np.ndarray) -> float:
    total = 0.0
    for start in range(0, len(y), 1 << 20):
        block = y[start : start + (1 << 20)].astype(np.float64)
        total += float(np.dot(block, block))
    return math.sqrt(total / max(len(y), 1))


def _estimate_tuning(y: np.ndarray, gain: float) -> float:
    """librosa.estimate_tuning (in fractions of a 36-per-octave bin), on at most 8 x 15 s of a long song.

    For songs up to 2 minutes it is exactly what ``chroma_cqt(tuning=None)`` would compute.
    """
    import librosa

    sr = SAMPLE_RATE
    n = len(y)
    span = int(TUNING_EXCERPT_SECONDS * sr)
    if n <= TUNING_EXCERPTS * span:
        pieces = [(0, n)]
    else:
        starts = np.linspace(0, n - span, TUNING_EXCERPTS).astype(np.int64)
        pieces = [(int(s), int(s) + span) for s in starts]
    pitches, mags = [], []
    for start, stop in pieces:
        pitch, mag = librosa.piptrack(y=y[start:stop] * np.float32(gain), sr=sr)
        mask = pitch > 0
        pitches.append(pitch[mask])
        mags.append(mag[mask])
    pitch, mag = np.concatenate(pitches), np.concatenate(mags)
    if len(pitch) == 0:
        return 0.0
    threshold = np.median(mag)
    return float(librosa.pitch_tuning(pitch[mag >= threshold], resolution=0.01, bins_per_octave=CHROMA_BINS_PER_OCTAVE))


def _local_features(segment: np.ndarray, tuning: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame analyses of one piece of (normalised) audio, on centred frames from its first sample.

    Returns mel power at 60 fps ``(128, 2m)``, chroma ``(12, m)``, YIN f0 in Hz ``(m,)`` and RMS ``(m,)``,
    where m = 1 + len(segment) // HOP_LENGTH.
    """
    import librosa

    sr = SAMPLE_RATE
    spectrum = np.abs(librosa.stft(segment, n_fft=N_FFT, hop_length=HOP_LENGTH // ONSET_OVERSAMPLE, center=True)) ** 2
    mel_power = librosa.feature.melspectrogram(S=spectrum, sr=sr, n_fft=N_FFT, n_mels=N_MELS)
    chroma = librosa.feature.chroma_cqt(
        y=segment,
        sr=sr,
        hop_length=HOP_LENGTH,
        fmin=librosa.note_to_hz(CHROMA_FMIN_NOTE),
        n_octaves=CHROMA_OCTAVES,
        bins_per_octave=CHROMA_BINS_PER_OCTAVE,
        tuning=tuning,
    )
    f0 = librosa.yin(
        segment,
        fmin=librosa.note_to_hz(PITCH_FMIN_NOTE),
        fmax=librosa.note_to_hz(PITCH_FMAX_NOTE),
        sr=sr,
        frame_length=N_FFT,
        hop_length=HOP_LENGTH,
        center=True,
    )
    rms = librosa.feature.rms(y=segment, frame_length=N_FFT, hop_length=HOP_LENGTH, center=True)[0]
    return mel_power, chroma, f0, rms


def _onset_strength(log_mel: np.ndarray, hop: int, lag: int = 1) -> np.ndarray:
    """librosa.onset.onset_strength(S=log_mel, lag=1, max_size=1, center=True) for a centred STFT of
    window N_FFT and hop ``hop``, computed in column blocks so that an hour needs no full-size temporaries.

    ``log_mel`` is ``(bands, n)``; returns ``(n,)`` float32: the mean over bands of the positive change
    from frame j - lag to frame j, placed at frame j + N_FFT // (2 hop) (librosa's compensation for the
    centred window reaching an onset early).
    """
    bands, n = log_mel.shape
    shift = N_FFT // (2 * hop)
    envelope = np.zeros(n, dtype=np.float32)
    for first in range(lag, n, _COLUMN_BLOCK):
        stop = min(n, first + _COLUMN_BLOCK)
        flux = np.maximum(0.0, log_mel[:, first:stop] - log_mel[:, first - lag : stop - lag]).mean(axis=0)
        lo, hi = first + shift, min(n, stop + shift)
        if lo < hi:
            envelope[lo:hi] = flux[: hi - lo]
    return envelope


def _mean_tempogram(onset_envelope: np.ndarray, frame_rate: int, win_length: int) -> np.ndarray:
    """The time average of librosa's autocorrelation tempogram ``(win_length,)``, in blocks of frames.

    Each tempogram column only sees ``win_length`` envelope frames around it, so a block computed with
    ``win_length // 2`` frames of context each side gives exactly the whole-song columns; memory stays
    at one block instead of ``win_length`` x T (1.3 GB for an hour at 60 fps).
    """
    import librosa

    n = len(onset_envelope)
    half = win_length // 2 + 1
    total = np.zeros(win_length, dtype=np.float64)
    block = max(1, _COLUMN_BLOCK // 2)  # the autocorrelation FFT of a block is ~50 x its frames x 4 bytes
    for first in range(0, n, block):
        stop = min(n, first + block)
        lo, hi = max(0, first - half), min(n, stop + half)
        columns = librosa.feature.tempogram(
            onset_envelope=onset_envelope[lo:hi],
            sr=SAMPLE_RATE,
            hop_length=SAMPLE_RATE // frame_rate,
            win_length=win_length,
        )
        total += columns[:, first - lo : stop - lo].sum(axis=1)
    return total / n


def _track_beats(onset_envelope: np.ndarray, frame_rate: int) -> tuple[float, np.ndarray]:
    """librosa's tempo estimate and dynamic-programming beat tracker on an onset envelope ``(n,)``.

    Returns (tempo in BPM, beat frame indices). One correction: librosa ends the beat path at the last
    local maximum of the cumulative score, and the envelope's final frame counts as one, so the last
    beat could be pulled up to half a beat early (seen on click tracks). The envelope is therefore
    extended by two beat periods of zero onset strength (the song is over: no onsets), the path ends
    on a phantom beat there, librosa's trim removes it, and beats beyond the real envelope are dropped.
    """
    import librosa

    hop = SAMPLE_RATE // frame_rate
    if not np.any(onset_envelope):
        return 0.0, np.zeros(0, dtype=np.int64)
    win_length = int(librosa.time_to_frames(8.0, sr=SAMPLE_RATE, hop_length=hop))  # librosa's ac_size = 8 s
    mean_tempogram = _mean_tempogram(onset_envelope, frame_rate, win_length)[:, None]
    tempo = float(np.atleast_1d(librosa.feature.tempo(tg=mean_tempogram, sr=SAMPLE_RATE, hop_length=hop))[0])
    if not np.isfinite(tempo) or tempo <= 0:
        return 0.0, np.zeros(0, dtype=np.int64)
    pad = int(np.ceil(2 * 60.0 * frame_rate / tempo)) + 2
    padded = np.concatenate([onset_envelope, np.zeros(pad, dtype=onset_envelope.dtype)])
    _, beats = librosa.beat.beat_track(onset_envelope=padded, sr=SAMPLE_RATE, hop_length=hop, bpm=tempo, units="frames")
    beats = np.asarray(beats, dtype=np.int64)
    return tempo, beats[beats < len(onset_envelope)]


def _take(array: np.ndarray, start: int, count: int) -> np.ndarray:
    """``array[..., start:start + count]``, zero-padded at the end if the analysis came out short."""
    piece = array[..., start : start + count]
    if piece.shape[-1] < count:
        pad = [(0, 0)] * (piece.ndim - 1) + [(0, count - piece.shape[-1])]
        piece = np.pad(piece, pad)
    return piece


def music_features(
    audio: np.ndarray, sr: int = SAMPLE_RATE, progress: Optional[ProgressCallback] = None
) -> MusicFeatures:
    """The paper's 36 music channels at 30 fps for mono audio ``(n_samples,)`` at ``sr`` Hz.

    Returns :class:`MusicFeatures` with ``features`` of shape ``(T, 36)`` float32, where
    ``T = floor(n_samples * 30 / sr + 1/2)`` (the duration times 30, rounded half up) and row t describes
    audio time t / 30 s. The audio is resampled to ``SAMPLE_RATE`` if needed and scaled to RMS
    ``TARGET_RMS`` first. Silence gives finite features, no beats and tempo 0. ``progress(done, total)``
    is called with frame counts as the chunks finish.
    """
    import librosa

    audio = np.asarray(audio)
    if audio.ndim != 1:
        raise AudioError(
            f"audio must be mono of shape (n_samples,), got shape {audio.shape}: use choreo.audio.load_audio"
        )
    if not np.issubdtype(audio.dtype, np.number):
        raise AudioError(f"audio must be numeric samples, got dtype {audio.dtype}")
    sr = int(sr)
    if sr <= 0:
        raise AudioError(f"sample rate must be positive, got {sr}")
    if len(audio) * FPS < sr:
        raise AudioError(
            f"audio is too short ({1000.0 * len(audio) / sr:.1f} ms; "
            f"at least one dance frame, {1000.0 / FPS:.1f} ms, is needed)"
        )
    if not np.isfinite(audio).all():
        raise AudioError("audio contains NaN or infinite samples")
    duration = len(audio) / sr
    n_frames = frames_for_duration(len(audio), sr)
    y = np.asarray(audio, dtype=np.float32)
    if sr != SAMPLE_RATE:
        import soxr

        y = soxr.resample(y, sr, SAMPLE_RATE, quality="HQ").astype(np.float32, copy=False)

    rms_level = _global_rms(y)
    gain = TARGET_RMS / rms_level if rms_level > 1e-9 else 1.0  # all-zero audio stays zero

    with warnings.catch_warnings():
        # librosa warns about empty frequency sets (silence) and short inputs; the library prints nothing.
        warnings.simplefilter("ignore")
        tuning = _estimate_tuning(y, gain)

        oversample = ONSET_OVERSAMPLE
        mel_db = np.zeros((N_MELS, oversample * n_frames), dtype=np.float32)  # (128, 2T) log-mel at 60 fps
        chroma = np.zeros((12, n_frames), dtype=np.float32)
        f0 = np.zeros(n_frames, dtype=np.float32)
        rms = np.zeros(n_frames, dtype=np.float32)
        chunk = max(1, int(round(CHUNK_SECONDS * FPS)))
        context = int(round(CONTEXT_SECONDS * FPS))
        for first in range(0, n_frames, chunk):
            last = min(n_frames, first + chunk)
            start_frame = max(0, first - context)  # segments start on a frame boundary: same centred frames
            start, stop = start_frame * HOP_LENGTH, min(len(y), (last + context) * HOP_LENGTH)
            segment = y[start:stop] * np.float32(gain)
            if len(segment) < 2 * N_FFT:  # very short songs: zero padding is what centred frames do anyway
                segment = np.pad(segment, (0, 2 * N_FFT - len(segment)))
            seg_mel, seg_chroma, seg_f0, seg_rms = _local_features(segment, tuning)
            offset, count = first - start_frame, last - first
            seg_mel = _take(seg_mel, oversample * offset, oversample * count)
            mel_db[:, oversample * first : oversample * last] = librosa.power_to_db(seg_mel, amin=1e-10, top_db=None)
            chroma[:, first:last] = _take(seg_chroma, offset, count)
            f0[first:last] = _take(seg_f0, offset, count)
            rms[first:last] = _take(seg_rms, offset, count)
            if progress is not None:
                progress(last, n_frames)

        # = librosa.power_to_db(power, top_db=80) at each frame rate: the floor is 80 dB below the loudest
        # bin. The even 60-fps frames are exactly the 30-fps frames.
        mel_db_30 = mel_db[:, ::oversample]
        mel_db_30 = np.maximum(mel_db_30, mel_db_30.max() - TOP_DB)  # (128, T), a copy
        np.maximum(mel_db, mel_db.max() - TOP_DB, out=mel_db)
        mfcc = np.zeros((N_MFCC, n_frames), dtype=np.float32)
        for first in range(0, n_frames, _COLUMN_BLOCK):  # MFCC is per frame: blocks bound the DCT's memory
            block = slice(first, min(n_frames, first + _COLUMN_BLOCK))
            mfcc[:, block] = librosa.feature.mfcc(S=np.ascontiguousarray(mel_db_30[:, block]), n_mfcc=N_MFCC)
        onset = _onset_strength(mel_db_30, HOP_LENGTH)  # (T,)
        onset_fine = _onset_strength(mel_db, HOP_LENGTH // oversample)  # (2T,) 60 fps, for the beat tracker
        del mel_db, mel_db_30
        tempo, beat_frames = _track_beats(onset_fine, FPS * oversample)
    beat_times = beat_frames.astype(np.float64) / (FPS * oversample)

    pitch = np.where(
        (rms >= SILENT_FRAME_RMS) & np.isfinite(f0) & (f0 > 0),
        librosa.hz_to_midi(np.maximum(f0, 1e-3)),
        0.0,
    )
    features = np.empty((n_frames, NUM_FEATURES), dtype=np.float32)
    features[:, MFCC] = mfcc[:, :n_frames].T
    features[:, CHROMA] = chroma.T
    features[:, PITCH] = pitch
    features[:, RMS] = rms
    features[:, BEAT] = beat_channel(beat_times, n_frames)
    features[:, ONSET] = onset[:n_frames]
    np.nan_to_num(features, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
    return MusicFeatures(
        features=features,
        beat_times=beat_times,
        tempo=tempo if np.isfinite(tempo) else 0.0,
        duration=float(duration),
    )


def extract_music(path: str | os.PathLike, progress: Optional[ProgressCallback] = None) -> MusicFeatures:
    """:func:`load_audio` + :func:`music_features`: the features of an audio file (AudioError if unusable)."""
    path = Path(path)
    audio = load_audio(path)
    try:
        return music_features(audio, SAMPLE_RATE, progress=progress)
    except AudioError as exc:
        raise AudioError(f"{path}: {exc}") from None


__all__ = [
    "FPS",
    "SAMPLE_RATE",
    "HOP_LENGTH",
    "FEATURE_NAMES",
    "NUM_FEATURES",
    "FORMAT_VERSION",
    "AudioError",
    "MusicFeatures",
    "load_audio",
    "music_features",
    "extract_music",
    "beat_channel",
    "frames_for_duration",
]
