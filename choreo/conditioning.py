"""The music input that every generator reads: audio features plus rhythm channels, frame-aligned.

Per frame (``MUSIC_INPUT_DIM`` = 41 channels, indices in ``choreo.constants``): the 36 audio features of
``choreo.audio`` (0 where the clip has no audio), then the beat one-hot, sin and cos of the beat phase
(0 -> 1 between consecutive beats), has_audio and has_beats. Clips that only have beat times (mocap
without its music) still carry rhythm; clips with neither give an all-zero input.

Beat times become frames in one place, :func:`beat_frames` (rounded half up), so the audio feature's
beat channel (``choreo.audio.beat_channel``) and the rhythm channel here always agree.
"""

from __future__ import annotations

import numpy as np

from .constants import BEAT_CHANNEL, FPS, HAS_AUDIO, HAS_BEATS, MUSIC_INPUT_DIM, NUM_AUDIO_FEATURES, PHASE_COS, PHASE_SIN
from .errors import ModelError


def beat_frames(beat_times: np.ndarray, n_frames: int, fps: float = FPS) -> np.ndarray:
    """Beat times (s from frame 0) -> the frame index of each beat inside ``[0, n_frames)``, (B',) int64.

    Rounded half up (``floor(t * fps + 1/2)``): beats often lie exactly between two frames (a 60-fps
    beat grid), and half-to-even rounding would send every other one of those to the earlier frame.
    """
    times = np.asarray(beat_times, dtype=np.float64).reshape(-1)
    times = times[np.isfinite(times)]
    frames = np.floor(times * fps + 0.5).astype(np.int64)
    return frames[(frames >= 0) & (frames < n_frames)]


def regular_beats(beat_times: np.ndarray) -> tuple[np.ndarray, float]:
    """Sorted beats with skipped beats filled in (a gap of ~k periods gets k-1 evenly spaced beats).

    Returns (beats (B',), median period in s). Needs at least 2 beats.
    """
    beats = np.unique(np.asarray(beat_times, dtype=np.float64))
    beats = beats[np.isfinite(beats)]
    if len(beats) < 2:
        return beats, 0.0
    period = float(np.median(np.diff(beats)))
    filled = [beats[:1]]
    for a, b in zip(beats[:-1], beats[1:]):
        k = max(1, int(round((b - a) / period)))
        filled.append(a + (b - a) * np.arange(1, k + 1) / k)
    return np.concatenate(filled), period


def rhythm_channels(beat_times: np.ndarray | None, n_frames: int, fps: float = FPS) -> np.ndarray:
    """Beat times (s from frame 0) -> (T, 4): beat one-hot, sin(2 pi phase), cos(2 pi phase), has_beats.

    The phase goes 0 -> 1 between consecutive beats and is extrapolated with the median period for one
    period before the first and after the last beat; outside that, and with fewer than 2 beats, all 0.
    """
    out = np.zeros((n_frames, 4), np.float32)
    if beat_times is None or n_frames == 0:
        return out
    beats, period = regular_beats(beat_times)
    if len(beats) < 2 or period <= 0:
        return out
    times = np.arange(n_frames) / fps
    index = np.searchsorted(beats, times, side="right") - 1  # the beat at or before t
    phase = np.empty(n_frames)
    before, after = index < 0, index >= len(beats) - 1
    inside = ~before & ~after
    k = index[inside]
    phase[inside] = (times[inside] - beats[k]) / (beats[k + 1] - beats[k])
    phase[before] = np.mod((times[before] - beats[0]) / period, 1.0)
    phase[after] = np.mod((times[after] - beats[-1]) / period, 1.0)
    covered = (times >= beats[0] - period) & (times <= beats[-1] + period)
    out[beat_frames(beats, n_frames, fps), 0] = 1.0
    out[:, 1] = np.where(covered, np.sin(2 * np.pi * phase), 0.0)
    out[:, 2] = np.where(covered, np.cos(2 * np.pi * phase), 0.0)
    out[:, 3] = covered
    return out


def raw_music_input(
    features: np.ndarray | None, beat_times: np.ndarray | None, n_frames: int, audio_mask: np.ndarray | None = None
) -> np.ndarray:
    """The un-normalised music input (T, 41): 36 audio features (0 where absent), beat one-hot, phase sin/cos,
    has_audio, has_beats. ``features`` (T, 36) or None, ``audio_mask`` (T,) bool (default: all True if
    features are given), ``beat_times`` in s from frame 0 or None."""
    out = np.zeros((n_frames, MUSIC_INPUT_DIM), np.float32)
    if features is not None:
        features = np.asarray(features, np.float32)
        if features.shape != (n_frames, NUM_AUDIO_FEATURES):
            raise ModelError(f"music features must be ({n_frames}, {NUM_AUDIO_FEATURES}), got {features.shape}")
        mask = np.ones(n_frames, bool) if audio_mask is None else np.asarray(audio_mask, bool)
        out[:, :NUM_AUDIO_FEATURES] = np.where(mask[:, None], np.nan_to_num(features), 0.0)
        out[:, HAS_AUDIO] = mask
    rhythm = rhythm_channels(beat_times, n_frames)
    out[:, BEAT_CHANNEL] = rhythm[:, 0]
    out[:, PHASE_SIN] = rhythm[:, 1]
    out[:, PHASE_COS] = rhythm[:, 2]
    out[:, HAS_BEATS] = rhythm[:, 3]
    return out


class MusicInput:
    """What a generator reads of a song: ``features`` (T, 36) audio features (``choreo.audio``) and
    ``beat_times`` (B,) seconds from frame 0. ``choreo.audio.MusicFeatures`` has the same two fields."""

    def __init__(self, features: np.ndarray, beat_times: np.ndarray | None = None):
        self.features = np.asarray(features, np.float32)
        self.beat_times = np.zeros(0) if beat_times is None else np.asarray(beat_times, np.float64)

    def __repr__(self) -> str:
        return f"MusicInput({len(self.features)} frames, {len(self.beat_times)} beats)"
