"""Alignment of a clip's music to its dance (:func:`check_alignment`).

For clips with audio, the motion beats (local minima of the smoothed mean joint speed) are placed on the
song's beat grid; the circular mean of their phases is the offset error and its resultant length says
how consistent it is; the joint speed folded on the beat grid gives the phase where the dance is
slowest, measured on 6 parts of the clip. Offsets are corrected only where the parts agree and the
beat-locked modulation is clear.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..conditioning import regular_beats
from ..constants import FPS
from ..metrics import beat_phase, motion_beats

ALIGN_SEGMENTS = 6  # parts of a clip whose slow phases must agree before an offset is corrected
ALIGN_MIN_CONSISTENCY = 0.75  # resultant length of the parts' slow phases needed
ALIGN_MIN_DEPTH = 0.05  # first-harmonic depth of the beat-folded speed needed


@dataclass
class Alignment:
    """Result of checking one clip's music offset against its dance."""

    clip: str
    period_s: float  # median beat period of the song
    motion_beats: int  # number of motion beats (speed minima) found
    beat_phase: float  # circular mean phase of the motion beats on the beat grid, in beats, (-0.5, 0.5]
    beat_resultant: float  # their circular resultant length in [0, 1]
    slow_phase: float  # phase where the beat-folded joint speed is lowest, in beats, (-0.5, 0.5]
    depth: float  # first-harmonic depth of the beat-folded speed (0 = no beat-locked speed change)
    consistency: float  # agreement of slow_phase across ALIGN_SEGMENTS parts of the clip, in [0, 1]
    correction_s: float  # added to audio_offset_s (0 when the evidence is not consistent enough)

    def to_dict(self) -> dict:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


def align_features(features: np.ndarray, offset_s: float, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Song features (Ta, 36) at 30 fps + offset (song time of motion frame 0) -> (n_frames, 36) and the
    (n_frames,) mask of motion frames that have music."""
    shift = int(round(offset_s * FPS))
    index = np.arange(n_frames) + shift
    valid = (index >= 0) & (index < len(features))
    out = np.zeros((n_frames, features.shape[1]), np.float32)
    out[valid] = features[index[valid]]
    return out, valid


def _folded_speed(speed: np.ndarray, phase: np.ndarray) -> complex:
    """First harmonic of the speed as a function of beat phase, normalised by the mean |deviation|."""
    deviation = speed - speed.mean()
    return complex((deviation * np.exp(2j * np.pi * phase)).sum() / max(1e-12, np.abs(deviation).sum()))


def check_alignment(name: str, poses: np.ndarray, beat_times: np.ndarray, correct: bool = True) -> Alignment:
    """How the dance's slow-downs sit on the music's beat grid (beat times in s from motion frame 0).

    Two measures: the phases of the motion beats (speed minima), and the joint speed folded on the beat
    grid (its first harmonic gives the phase where the dance is slowest and how deep the beat-locked
    modulation is), the latter measured on ALIGN_SEGMENTS parts of the clip separately. The offset is
    corrected (the slow phase moved onto the beat) only when the parts agree (consistency >=
    ALIGN_MIN_CONSISTENCY) and the modulation is clear (depth >= ALIGN_MIN_DEPTH); otherwise 0.
    """
    from scipy.ndimage import gaussian_filter1d

    beats, period = regular_beats(beat_times)
    if len(beats) < 2 or period <= 0:
        return Alignment(name, float(period), 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # the dance's slow-downs (Bailando's motion beats, choreo.metrics), without an absolute floor
    events = motion_beats(poses, FPS, min_prominence=0.05, flat_speed=0.0)
    phases = beat_phase(events, beats)
    phases = phases[np.isfinite(phases)]
    vector = np.exp(2j * np.pi * phases).mean() if len(phases) else 0j
    speed = gaussian_filter1d(np.linalg.norm(np.diff(poses, axis=0), axis=-1).mean(-1), 1.0)
    frame_phase = beat_phase((np.arange(len(speed)) + 0.5) / FPS, beats)
    inside = np.flatnonzero(np.isfinite(frame_phase))
    if len(inside) < ALIGN_SEGMENTS * 2 * FPS:
        return Alignment(name, period, len(phases), float(np.angle(vector) / (2 * np.pi)), float(abs(vector)), 0.0, 0.0, 0.0, 0.0)
    whole = _folded_speed(speed[inside], frame_phase[inside])
    parts = np.array([_folded_speed(speed[i], frame_phase[i]) for i in np.array_split(inside, ALIGN_SEGMENTS)])
    consistency = float(abs(np.mean(parts / np.maximum(np.abs(parts), 1e-12))))
    slow = float(np.angle(-whole) / (2 * np.pi))  # the speed's minimum is opposite its first-harmonic peak
    depth = float(abs(whole))
    trusted = consistency >= ALIGN_MIN_CONSISTENCY and depth >= ALIGN_MIN_DEPTH
    # slow-down at music time b + slow*P: offset' = offset + slow*P puts it on the beat
    correction = slow * period if (correct and trusted) else 0.0
    return Alignment(name, period, len(phases), float(np.angle(vector) / (2 * np.pi)), float(abs(vector)), slow, depth, consistency, float(correction))
