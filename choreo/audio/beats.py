"""librosa's dynamic-programming beat tracker (``librosa.beat.beat_track`` with a given tempo), cached.

Why a copy: importing ``librosa.beat`` compiles one of its numba kernels (``__beat_local_score``, marked
``cache=False`` in librosa 0.11) for two signatures on every import, ~2 s of every fresh process, and pulls
in scipy.stats (~0.6 s). The functions here are librosa 0.11's code (ISC licence, (c) librosa
development team) for a 1-D onset envelope, as plain numba functions with ``cache=True`` (the cache lives
in the user cache dir, see :func:`choreo.audio.numba_cache.configure`), so a fresh process loads them
from disk. Same code, same types (the float64 loops numpy picks for librosa's gufuncs, a float32 tightness,
int32 backlinks), so the beats are identical to librosa's (``tests/test_audio.py`` checks it against ``librosa.beat.beat_track``).
"""

# The functions below are adapted from librosa 0.11 (librosa/beat.py), under its licence:
#
# ISC License
#
# Copyright (c) 2013--2023, librosa development team.
#
# Permission to use, copy, modify, and/or distribute this software for any
# purpose with or without fee is hereby granted, provided that the above
# copyright notice and this permission notice appear in all copies.
#
# THE SOFTWARE IS PROVIDED "AS IS" AND THE AUTHOR DISCLAIMS ALL WARRANTIES
# WITH REGARD TO THIS SOFTWARE INCLUDING ALL IMPLIED WARRANTIES OF
# MERCHANTABILITY AND FITNESS. IN NO EVENT SHALL THE AUTHOR BE LIABLE FOR
# ANY SPECIAL, DIRECT, INDIRECT, OR CONSEQUENTIAL DAMAGES OR ANY DAMAGES
# WHATSOEVER RESULTING FROM LOSS OF USE, DATA OR PROFITS, WHETHER IN AN
# ACTION OF CONTRACT, NEGLIGENCE OR OTHER TORTIOUS ACTION, ARISING OUT OF
# OR IN CONNECTION WITH THE USE OR PERFORMANCE OF THIS SOFTWARE.


from __future__ import annotations

import numpy as np

from .numba_cache import configure

configure()

import numba  # noqa: E402  (after the cache dir is set)

TIGHTNESS = 100.0  # librosa's default
_TIGHTNESS32 = np.float32(TIGHTNESS)  # librosa's gufunc signature takes the tightness as float32


def beat_track(onset_envelope: np.ndarray, frame_rate: float, bpm: float, trim: bool = True) -> np.ndarray:
    """``librosa.beat.beat_track(onset_envelope=..., sr=sr, hop_length=hop, bpm=bpm, units="frames")[1]``
    (frame_rate = sr / hop) for a 1-D envelope: the beat frame indices (int64)."""
    envelope = np.asarray(onset_envelope)
    if envelope.dtype != np.float32:
        envelope = envelope.astype(np.float64)
    if envelope.ndim != 1:
        raise ValueError(f"a 1-D onset envelope is needed, got shape {envelope.shape}")
    if not envelope.any():
        return np.array([], dtype=int)
    if not bpm > 0:
        raise ValueError(f"bpm={bpm} must be strictly positive")
    frames_per_beat = np.round(frame_rate * 60.0 / np.atleast_1d(np.asarray(bpm, dtype=np.float64)))
    norm = envelope.std(ddof=1, axis=-1, keepdims=True)
    normalized = envelope / (norm + np.finfo(envelope.dtype).tiny)  # in the envelope's precision
    # From here on librosa's gufuncs run their float64 loops: numpy picks the first signature every input
    # casts to safely, and frames_per_beat is float64. The tightness is float32, the backlinks int32.
    localscore = np.empty(len(normalized), dtype=np.float64)
    _local_score(normalized.astype(np.float64), frames_per_beat, localscore)
    backlink = np.empty(len(localscore), dtype=np.int32)
    cumscore = np.empty_like(localscore)
    _track_dp(localscore, frames_per_beat, _TIGHTNESS32, backlink, cumscore)
    tail = _last_beat(cumscore)
    beats = np.zeros(len(envelope), dtype=bool)
    _dp_backtrack(backlink, np.int32(tail), beats)
    trimmed = np.empty_like(beats)
    _trim_beats(localscore, beats, bool(trim), trimmed)
    return np.flatnonzero(trimmed)


def precompile() -> None:
    """Compile (or load from numba's cache) the kernels of :func:`beat_track` for the argument types it
    passes, on tiny arrays, without importing librosa. A first run calls this in the main process while
    the music helper is still importing librosa (whose own kernels take ~15 s to compile the first
    time), so the helper finds these ~5 s of compilation done."""
    n = 8
    scores = np.linspace(0.0, 1.0, n)
    period = np.array([2.0])
    localscore = np.empty(n)
    _local_score(scores, period, localscore)
    backlink = np.empty(n, dtype=np.int32)
    cumscore = np.empty(n)
    _track_dp(localscore, period, _TIGHTNESS32, backlink, cumscore)
    mask = np.zeros(n, dtype=bool)
    _last_beat_selector(cumscore, mask, np.float64(0.0))
    beats = np.zeros(n, dtype=bool)
    _dp_backtrack(backlink, np.int32(n - 1), beats)
    _trim_beats(localscore, beats, True, np.empty_like(beats))


def _last_beat(cumscore: np.ndarray) -> int:
    """librosa.beat.__last_beat for 1-D: the last local maximum of the cumulative score above half the
    median of the local maxima."""
    from librosa.util import localmax

    mask = ~localmax(cumscore, axis=-1)
    threshold = 0.5 * np.ma.getdata(np.ma.median(np.ma.masked_array(data=cumscore, mask=mask), axis=-1))
    return _last_beat_selector(cumscore, mask, cumscore.dtype.type(threshold))


@numba.njit(cache=True)
def _local_score(onset_envelope, frames_per_beat, localscore):  # pragma: no cover - compiled
    N = len(onset_envelope)
    window = np.exp(-0.5 * (np.arange(-frames_per_beat[0], frames_per_beat[0] + 1) * 32.0 / frames_per_beat[0]) ** 2)
    K = len(window)
    for i in range(len(onset_envelope)):
        localscore[i] = 0.0
        for k in range(max(0, i + K // 2 - N + 1), min(i + K // 2, K)):
            localscore[i] += window[k] * onset_envelope[i + K // 2 - k]


@numba.njit(cache=True)
def _track_dp(localscore, frames_per_beat, tightness, backlink, cumscore):  # pragma: no cover - compiled
    score_thresh = 0.01 * localscore.max()
    first_beat = True
    backlink[0] = -1
    cumscore[0] = localscore[0]
    tv = int(len(frames_per_beat) > 1)
    for i, score_i in enumerate(localscore):
        best_score = -np.inf
        beat_location = -1
        for loc in range(i - np.round(frames_per_beat[tv * i] / 2), i - 2 * frames_per_beat[tv * i] - 1, -1):
            if loc < 0:
                break
            score = cumscore[loc] - tightness * (np.log(i - loc) - np.log(frames_per_beat[tv * i])) ** 2
            if score > best_score:
                best_score = score
                beat_location = loc
        if beat_location >= 0:
            cumscore[i] = score_i + best_score
        else:
            cumscore[i] = score_i
        if first_beat and score_i < score_thresh:
            backlink[i] = -1
        else:
            backlink[i] = beat_location
            first_beat = False


@numba.njit(cache=True)
def _last_beat_selector(cumscore, mask, threshold):  # pragma: no cover - compiled
    n = len(cumscore) - 1
    out = n
    while n >= 0:
        if not mask[n] and cumscore[n] >= threshold:
            out = n
            break
        else:
            n -= 1
    return out


@numba.njit(cache=True)
def _dp_backtrack(backlinks, tail, beats):  # pragma: no cover - compiled
    n = tail
    while n >= 0:
        beats[n] = True
        n = backlinks[n]


@numba.njit(cache=True)
def _trim_beats(localscore, beats, trim, beats_trimmed):  # pragma: no cover - compiled
    beats_trimmed[:] = beats
    w = np.hanning(5)
    smooth_boe = np.convolve(localscore[beats], w)[len(w) // 2 : len(localscore) + len(w) // 2]
    if trim:
        threshold = 0.5 * ((smooth_boe**2).mean() ** 0.5)
    else:
        threshold = 0.0
    n = 0
    while localscore[n] <= threshold:
        beats_trimmed[n] = False
        n += 1
    n = len(localscore) - 1
    while localscore[n] <= threshold:
        beats_trimmed[n] = False
        n -= 1
