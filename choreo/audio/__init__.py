"""Load any audio file and compute the paper's music features at exactly 30 frames per second.

This package owns the audio constants (like whisper's ``audio.py``)::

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

Modules (each says why its choices were made): ``frames`` (the sample rate, hop and frame count every
song is put on), ``decode`` (:func:`load_audio`: soundfile and ffmpeg, streamed and resampled) and
``features`` (:func:`music_features`, :func:`extract_music`, :func:`add_harmony`, the analysis constants),
``music_file`` (the channel layout and :class:`MusicFeatures`, the ``.music.npz`` file). Everything is importable from ``choreo.audio`` itself; the tuning constants
(``CHUNK_SECONDS``, ...) are read from ``choreo.audio.features``, so set them there.
"""

from __future__ import annotations

from ..errors import AudioError
from .decode import SOUNDFILE_SUFFIXES, load_audio
from .features import (
    BEAT,
    CHROMA,
    CHROMA_BINS_PER_OCTAVE,
    CHROMA_FMIN_NOTE,
    CHROMA_OCTAVES,
    CHUNK_SECONDS,
    CONTEXT_SECONDS,
    MFCC,
    N_FFT,
    N_MELS,
    N_MFCC,
    NUM_FEATURES,
    ONSET,
    ONSET_OVERSAMPLE,
    PITCH,
    PITCH_FMAX_NOTE,
    PITCH_FMIN_NOTE,
    RMS,
    SILENT_FRAME_RMS,
    TARGET_RMS,
    TOP_DB,
    TUNING_EXCERPT_SECONDS,
    TUNING_EXCERPTS,
    MusicFeatures,
    ProgressCallback,
    add_harmony,
    beat_channel,
    extract_music,
    music_features,
)
from .frames import FPS, HOP_LENGTH, SAMPLE_RATE, frames_for_duration
from .music_file import FEATURE_NAMES, FORMAT_VERSION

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
    "add_harmony",
    "extract_music",
    "beat_channel",
    "frames_for_duration",
]
