"""The 36 music channels' layout and :class:`MusicFeatures`: a song's features at 30 fps, its beats and
tempo, and their ``.music.npz`` file (written by ``choreo extract``)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import AudioError
from ..io_utils import load_numpy, save_npz
from .frames import FPS, HOP_LENGTH, SAMPLE_RATE

FORMAT_VERSION = 1  # of the .music.npz files; bump when the features change

_CHROMA_NOTES = ["C", "C#", "D", "D#", "E", "F", "F#", "G", "G#", "A", "A#", "B"]
FEATURE_NAMES: tuple[str, ...] = (
    *(f"mfcc_{i:02d}" for i in range(20)),  # N_MFCC (choreo.audio.features)
    *(f"chroma_{note}" for note in _CHROMA_NOTES),
    "pitch",
    "rms",
    "beat",
    "onset",
)
NUM_FEATURES = 36
assert len(FEATURE_NAMES) == NUM_FEATURES

# Where each group of channels lives in the (T, 36) matrix.
MFCC = slice(0, 20)
CHROMA = slice(20, 32)
PITCH, RMS, BEAT, ONSET = 32, 33, 34, 35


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
    source: Optional[str] = None  # the song file the features came from (absolute path), when known
    source_sha256: Optional[str] = None  # that file's sha256 when it was read
    harmony: bool = True  # False: read without the chroma and pitch channels (they are 0; see add_harmony)
    source_version: Optional[tuple] = None  # choreo.inputs.file_version of the song as read (not saved)

    def source_song(self) -> tuple[Optional[Path], str]:
        """The song these features came from, if it is still there unchanged -> (path, "") ; else
        (None, why not): no song recorded, the file is gone, or its sha256 is not the one recorded."""
        if not self.source:
            return None, "the features record no source song (extracted by an older choreo)"
        path = Path(self.source)
        if not path.is_file():
            return None, f"their source song {path} is not there any more"
        if self.source_sha256:
            from ..io_utils import sha256_file

            try:
                if sha256_file(path) != self.source_sha256:
                    return None, f"their source song {path} has changed since they were extracted (sha256 differs)"
            except OSError as exc:
                return None, f"their source song {path} cannot be read ({exc.strerror or exc})"
        return path, ""

    @property
    def n_frames(self) -> int:
        """T, the number of frames."""
        return int(self.features.shape[0])

    def save(self, path: str | os.PathLike, force: bool = False) -> Path:
        """Write an ``.npz`` (atomically; an existing file is refused unless ``force``)."""
        if not self.harmony:
            raise AudioError(f"{path}: these music features were read without harmony (chroma, pitch); "
                             "a .music.npz holds all 36 channels: read the song with harmony=True")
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
            **({"source": np.str_(self.source)} if self.source else {}),
            **({"source_sha256": np.str_(self.source_sha256)} if self.source_sha256 else {}),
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
                extra = {key: str(data[key]) for key in ("source", "source_sha256") if key in data.files}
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
            source=extra.get("source"),
            source_sha256=extra.get("source_sha256"),
        )
