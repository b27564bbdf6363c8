"""Deterministic synthetic music with known beats: for tests, examples and evaluation.

Every signal here is a pure function of its arguments (the noise comes from a seeded generator), so a
test can assert the tempo and beat times it gets back from :func:`choreo.audio.music_features`.
All functions return mono float32 audio ``(n_samples,)`` in [-1, 1].

- :func:`click_track`: short 1 kHz clicks at ``offset + k * 60 / bpm`` seconds.
- :func:`drum_loop`: kick on beats 1 and 3, snare on 2 and 4, closed hi-hat on every eighth note.
- :func:`example_song`: the drum loop plus a bass line and a I-vi-IV-V chord pad, so that MFCC and
  chroma are not trivial (this is the bundled ``examples/song.wav``).
- :func:`write_wav`: 16-bit PCM WAV, written atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .audio import SAMPLE_RATE
from .io_utils import atomic_path


def _place(out: np.ndarray, sound: np.ndarray, start: int) -> None:
    """Add ``sound`` into ``out`` starting at sample ``start`` (cut at the end of ``out``)."""
    if start >= len(out) or start < 0:
        return
    stop = min(len(out), start + len(sound))
    out[start:stop] += sound[: stop - start]


def _beat_times(bpm: float, seconds: float, offset: float = 0.0) -> np.ndarray:
    """Times ``offset + k * 60 / bpm`` (k = 0, 1, ...) that fall inside ``[0, seconds)``."""
    if bpm <= 0:
        raise ValueError(f"bpm must be positive, got {bpm}")
    period = 60.0 / bpm
    count = int(np.ceil((seconds - offset) / period)) if seconds > offset else 0
    times = offset + period * np.arange(max(count, 0))
    return times[(times >= 0) & (times < seconds)]


def click_track(bpm: float, seconds: float, sr: int = SAMPLE_RATE, offset: float = 0.0) -> np.ndarray:
    """Clicks at ``offset + k * 60 / bpm`` seconds: a 1 kHz tone burst with a 10 ms decay each.

    Returns mono float32 ``(round(seconds * sr),)``. A click starts exactly at sample
    ``round(time * sr)``, so its attack is the beat time.
    """
    n = int(round(seconds * sr))
    out = np.zeros(n, dtype=np.float64)
    t = np.arange(int(0.05 * sr)) / sr
    click = 0.8 * np.sin(2 * np.pi * 1000.0 * t) * np.exp(-t / 0.010)
    for time in _beat_times(bpm, seconds, offset):
        _place(out, click, int(round(time * sr)))
    return out.astype(np.float32)


def _kick(sr: int) -> np.ndarray:
    t = np.arange(int(0.25 * sr)) / sr
    freq = 50.0 + 90.0 * np.exp(-t / 0.03)  # the classic pitch drop 140 -> 50 Hz
    phase = 2 * np.pi * np.cumsum(freq) / sr
    return np.sin(phase) * np.exp(-t / 0.08)


def _snare(sr: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(int(0.18 * sr)) / sr
    noise = rng.standard_normal(len(t))
    noise = np.diff(noise, prepend=0.0) * 0.5  # tilt towards the highs
    return (0.55 * noise * np.exp(-t / 0.05) + 0.4 * np.sin(2 * np.pi * 190.0 * t) * np.exp(-t / 0.03))


def _hat(sr: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(int(0.05 * sr)) / sr
    noise = np.diff(rng.standard_normal(len(t) + 2), n=2)[: len(t)] * 0.25  # second difference: bright
    return noise * np.exp(-t / 0.012)


def drum_loop(bpm: float, seconds: float, sr: int = SAMPLE_RATE, seed: int = 0) -> np.ndarray:
    """A 4/4 rock beat: kick on beats 1 and 3, snare on 2 and 4, hi-hat on every eighth note.

    Beat k (0-based) starts at ``k * 60 / bpm`` seconds. Returns mono float32 ``(round(seconds * sr),)``.
    """
    rng = np.random.default_rng(seed)
    n = int(round(seconds * sr))
    out = np.zeros(n, dtype=np.float64)
    kick, snare = _kick(sr), _snare(sr, rng)
    hats = [_hat(sr, rng) for _ in range(4)]  # a few variants so the loop is not sample-identical
    for k, time in enumerate(_beat_times(bpm, seconds)):
        start = int(round(time * sr))
        _place(out, 0.9 * kick if k % 2 == 0 else 0.7 * snare, start)
    for k, time in enumerate(_beat_times(2 * bpm, seconds)):
        _place(out, (0.5 if k % 2 == 0 else 0.3) * hats[k % 4], int(round(time * sr)))
    return np.clip(out, -1.0, 1.0).astype(np.float32)


# I - vi - IV - V in C major, one chord per bar: (bass root, chord tones) as MIDI notes.
_PROGRESSION = [(36, (60, 64, 67)), (45, (57, 60, 64)), (41, (53, 57, 60)), (43, (55, 59, 62))]


def _midi_hz(note: float) -> float:
    return 440.0 * 2.0 ** ((note - 69) / 12.0)


def _tone(freq: float, seconds: float, sr: int, harmonics: int, decay: float) -> np.ndarray:
    """A note with ``harmonics`` partials (amplitude 1/k), a 5 ms attack and an exponential decay."""
    t = np.arange(int(seconds * sr)) / sr
    wave = sum(np.sin(2 * np.pi * freq * k * t) / k for k in range(1, harmonics + 1) if freq * k < sr / 2)
    envelope = np.minimum(1.0, t / 0.005) * np.exp(-t / decay)
    release = np.minimum(1.0, (seconds - t) / 0.01)  # no click at the note's end
    return wave * envelope * release


def example_song(seconds: float = 30.0, bpm: float = 120.0, sr: int = 22050, seed: int = 0) -> np.ndarray:
    """Drums, an eighth-note bass line and a chord pad (I-vi-IV-V in C), 4/4 at ``bpm``.

    Beat k starts at ``k * 60 / bpm`` seconds (the drum loop's grid). Returns mono float32
    ``(round(seconds * sr),)``, peak-normalised to 0.9.
    """
    n = int(round(seconds * sr))
    out = drum_loop(bpm, seconds, sr, seed).astype(np.float64)
    beat = 60.0 / bpm
    bar = 4 * beat
    for b, start_time in enumerate(np.arange(0.0, seconds, bar)):
        root, chord = _PROGRESSION[b % len(_PROGRESSION)]
        pad = sum(_tone(_midi_hz(note), bar, sr, harmonics=4, decay=1.5) for note in chord)
        _place(out, 0.25 * pad, int(round(start_time * sr)))
        for e in range(8):  # bass on every eighth note, root and octave alternating
            note = root + (12 if e % 2 else 0)
            _place(out, 0.35 * _tone(_midi_hz(note), beat / 2, sr, harmonics=6, decay=0.15),
                    int(round((start_time + e * beat / 2) * sr)))
    peak = np.max(np.abs(out[:n])) if n else 0.0
    if peak > 0:
        out *= 0.9 / peak
    return out[:n].astype(np.float32)


def write_wav(path: str | os.PathLike, audio: np.ndarray, sr: int, force: bool = False) -> Path:
    """Write mono ``(n,)`` or multi-channel ``(n, channels)`` audio as 16-bit PCM WAV, atomically.

    Samples are clipped to [-1, 1]. An existing file is refused unless ``force``.
    """
    import soundfile as sf

    data = np.clip(np.asarray(audio, dtype=np.float32), -1.0, 1.0)
    with atomic_path(path, force) as tmp:
        sf.write(str(tmp), data, int(sr), subtype="PCM_16", format="WAV")
    return Path(path)


__all__ = ["click_track", "drum_loop", "example_song", "write_wav"]
