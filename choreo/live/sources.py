"""Where the live dancer's music comes from: a file (played through the sound device, or paced silently,
or as fast as possible), raw PCM on stdin, or the microphone.

Every source is an iterator of mono float32 blocks at ``source.sr``; ``source.recorded`` is the audio
heard so far when it is not a file (a stream or the mic), so ``--record`` can keep it beside the dance.
"""

from __future__ import annotations

import queue
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import AudioError, ChoreoError

BLOCK = 512  # samples per block: 23 ms at 22050 Hz
MAX_RECORDED_SECONDS = 3 * 3600  # a stream's audio kept for --record: at most 3 hours (950 MB at 22050 Hz)


def _sounddevice(what: str):
    try:
        import sounddevice
    except (ImportError, OSError) as exc:  # OSError: the module is there, PortAudio is not
        reason = "PortAudio is not installed (Debian: apt-get install libportaudio2)" if isinstance(exc, OSError) else "pip install 'choreo[live]'"
        raise ChoreoError(f"{what} needs the 'sounddevice' package and PortAudio: {reason}") from None
    return sounddevice


class FileSource:
    """An audio file, in blocks: ``pace`` "real" plays it in real time (through the output device when
    ``play`` and there is one, else silently at its own pace), "fast" as fast as possible."""

    def __init__(self, path: str | Path, sr: int = 22050, pace: str = "real", play: bool = True):
        from ..audio import load_audio

        self.path, self.sr, self.pace = Path(path), int(sr), pace
        self.audio = load_audio(self.path, self.sr)
        if len(self.audio) == 0:
            raise AudioError(f"{self.path}: the song is empty (no audio samples)")
        self.recorded = None
        self.device = None
        if pace == "real" and play:
            try:
                sd = _sounddevice("playing the song")
                sd.query_devices(kind="output")
                self.device = sd.OutputStream(samplerate=self.sr, channels=1, dtype="float32", blocksize=BLOCK)
            except Exception:  # noqa: BLE001 - no device or no PortAudio: silently at its own pace
                self.device = None
        self.seconds = len(self.audio) / self.sr

    def __iter__(self):
        start = time.perf_counter()
        if self.device is not None:
            self.device.start()
        try:
            for i in range(0, len(self.audio), BLOCK):
                block = self.audio[i : i + BLOCK]
                if self.device is not None:
                    self.device.write(block.reshape(-1, 1))  # blocks while the device's buffer is full: real time
                elif self.pace == "real":
                    wait = start + (i + len(block)) / self.sr - time.perf_counter()
                    if wait > 0:
                        time.sleep(wait)
                yield block
        finally:
            self.close()

    def close(self) -> None:
        if self.device is not None:
            try:
                self.device.stop()
                self.device.close()
            finally:
                self.device = None


class _Recording:
    """The audio of a stream, kept for --record (up to :data:`MAX_RECORDED_SECONDS`)."""

    def __init__(self, sr: int):
        self.blocks: list[np.ndarray] = []
        self.samples, self.limit = 0, int(MAX_RECORDED_SECONDS * sr)

    def add(self, block: np.ndarray) -> None:
        if self.samples < self.limit:
            self.blocks.append(block[: self.limit - self.samples].copy())
            self.samples += len(self.blocks[-1])

    def audio(self) -> np.ndarray:
        return np.concatenate(self.blocks) if self.blocks else np.zeros(0, np.float32)


class StdinSource:
    """Raw PCM on stdin: float32 little-endian (``f32le``), ``channels`` interleaved (mixed to mono), at ``sr``:
    ``ffmpeg -re -i set.mp3 -f f32le -ac 1 -ar 22050 - | choreo live - --rate 22050``."""

    def __init__(self, sr: int = 22050, channels: int = 1, stream=None):
        self.sr, self.channels = int(sr), int(channels)
        self.stream = stream if stream is not None else sys.stdin.buffer
        if hasattr(self.stream, "isatty") and self.stream.isatty():
            raise AudioError("choreo live -: stdin is the terminal, not audio: pipe raw f32le PCM into it, "
                             "e.g. ffmpeg -re -i set.mp3 -f f32le -ac 1 -ar 22050 - | choreo live - --style locking")
        self.recorded = _Recording(self.sr)

    def __iter__(self):
        frame = 4 * self.channels
        rest = b""
        while True:
            data = self.stream.read1(BLOCK * frame) if hasattr(self.stream, "read1") else self.stream.read(BLOCK * frame)
            if not data:
                break
            data = rest + data
            usable = len(data) - len(data) % frame
            rest = data[usable:]
            if not usable:
                continue
            block = np.frombuffer(data[:usable], "<f4").reshape(-1, self.channels).mean(1).astype(np.float32)
            if not np.isfinite(block).all():
                block = np.nan_to_num(block, nan=0.0, posinf=0.0, neginf=0.0)
            block = np.clip(block, -1.0, 1.0)
            self.recorded.add(block)
            yield block

    def close(self) -> None:
        pass


class MicSource:
    """The default input device (PortAudio through ``sounddevice``), mono at ``sr``."""

    def __init__(self, sr: int = 22050):
        sd = _sounddevice("choreo live mic")
        try:
            sd.query_devices(kind="input")
        except Exception:  # noqa: BLE001
            raise AudioError("choreo live mic: no input device (microphone) found") from None
        self.sr = int(sr)
        self.recorded = _Recording(self.sr)
        self.queue: queue.Queue = queue.Queue()
        self.stream = sd.InputStream(samplerate=self.sr, channels=1, dtype="float32", blocksize=BLOCK,
                                     callback=lambda data, frames, t, status: self.queue.put(data[:, 0].copy()))

    def __iter__(self):
        self.stream.start()
        try:
            while True:
                block = self.queue.get()
                self.recorded.add(block)
                yield block
        finally:
            self.close()

    def close(self) -> None:
        try:
            self.stream.stop()
            self.stream.close()
        except Exception:  # noqa: BLE001
            pass


def open_source(spec: str, *, sr: int = 22050, pace: str = "real", play: bool = True):
    """``spec``: an audio file, ``-`` (raw f32le PCM on stdin at ``sr``) or ``mic``."""
    if pace not in ("real", "fast"):
        raise ChoreoError(f"--pace {pace!r}: expected real or fast")
    if spec == "-":
        return StdinSource(sr)
    if spec == "mic" and not Path(spec).exists():
        return MicSource(sr)
    return FileSource(spec, sr, pace, play)
