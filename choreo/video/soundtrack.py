"""The song of a video: what ffmpeg says of it, its AAC settings, and a :class:`Soundtrack` encoded beside
other work (frame 0 of the dance = time ``offset`` of the song)."""

from __future__ import annotations

import re
import subprocess
import tempfile
from pathlib import Path
from typing import Optional

from ..errors import AudioError
from ..media import streams
from ..temporaries import TemporaryFolder
from .draw import PathLike
from .ffmpeg import ffmpeg_command, last_error, song_offset_args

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


def _aac(stream: str) -> list[str]:
    """ffmpeg's AAC settings for a song whose audio stream ``probe_audio`` described: its fast coder (better
    and much faster at high bitrates than the default, ffmpeg's docs say), 160 kb/s, or 96 kb/s for a mono
    song: the encoder makes no more of mono, but spends 1.6x the time trying to reach 160 (a 3-minute
    song: 1.6 s against 1.0 s of CPU, for the same file)."""
    mono = re.search(r"\bmono\b|\b1 channels\b", stream) is not None
    return ["-c:a", "aac", "-aac_coder", "fast", "-b:a", "96k" if mono else "160k"]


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
        from ..inputs import file_version

        self.version = file_version(self.music)  # the song as this track encodes it (checked in wait())
        self._expected: Optional[tuple] = None
        aac = _aac(probe_audio(self.music))  # not a song: AudioError now, before anything is made
        self._dir = TemporaryFolder("soundtrack")
        self.path = Path(self._dir.name) / "soundtrack.m4a"
        self._errors = tempfile.TemporaryFile(dir=self._dir.name)
        seek, delay = song_offset_args(self.offset)
        cmd = [*ffmpeg_command(), *seek, "-i", str(self.music), "-map", "0:a:0", "-vn", *aac, *delay]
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
                raise AudioError(f"{self.music}: cannot encode the soundtrack ({last_error(self._errors, code, [self._dir.path])})")
            from ..inputs import check_unchanged

            check_unchanged(self.music, self.version, AudioError)  # cut or rewritten while ffmpeg read it
            if self._expected is not None and self._expected != self.version:
                raise AudioError(f"{self.music}: changed while it was read (its music was read from one version of the "
                                 "file, its sound from another); run again once the file is complete")
            self._done = self.path
        return self._done

    def expect(self, version: Optional[tuple]) -> None:
        """The :func:`~choreo.inputs.file_version` the song had when its music was read: the track must be of
        the same file (a song cut between the two reads gave a 600-s video with 11 s of sound)."""
        self._expected = version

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
