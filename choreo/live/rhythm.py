"""Online rhythm for ``choreo live``: a strictly causal onset envelope, tempo and beat-phase tracker.

Feed audio blocks of any size to :meth:`OnlineRhythm.push`; it returns one :class:`RhythmFrame` per
completed analysis frame (``fps`` per second). Frame ``k`` ends at time ``(k + 1) / fps`` and depends only
on the samples before that time, and the frames are bit-identical whatever the block sizes (the analysis
runs on fixed sample positions, never on the blocks).

How it works (written for this project; the ideas are those of real-time PLP, Meier, Chiu & Mueller,
TISMIR 2024, and of Ellis's tempo prior):

1. **Onset envelope** at ``SUB`` x fps (60 Hz at 30 fps): a Hann-windowed FFT of the latest samples (1024 at
   22050 Hz, scaled with the rate), a log-mel spectrum (dB, floored ``TOP_DB`` below a slowly decaying
   running peak) and its half-wave rectified spectral flux, averaged over the bands.
2. **Tempo** every ``TEMPO_EVERY`` frames: the autocorrelation of the last ``TEMPO_SECONDS`` of envelope
   (older half tapered), times a log-normal prior around ``PRIOR_BPM`` (the offline tracker's), times a
   continuity prior around the current tempo while locked (so it does not flip between octaves),
   refined to a fractional lag. A far tempo is adopted only after it persists (``SWITCH_S``).
3. **Phase**: the envelope of the last ``PHASE_SECONDS`` is correlated with a pulse train at that period
   (its first ``len(HARMONICS)`` Fourier harmonics, i.e. a smooth comb) at ``PHASES`` offsets; the best
   offset is the measured beat grid and its normalised score the confidence. A phase-locked loop moves the
   predicted grid a fraction ``PHASE_GAIN`` of the way to the measurement each frame, so predictions are
   stable. ``LATENCY_S`` compensates the envelope's lag behind the true onsets (measured on clicks).
4. **Lock** when the smoothed confidence stays above ``LOCK_ON`` for ``LOCK_ON_S`` with a steady tempo;
   lost when it stays below ``LOCK_OFF`` for ``LOCK_OFF_S``, or in a break (near-silence or no onsets for
   ``BREAK_BEATS`` beats). Then the analysis forgets all but the last ``KEEP_S`` of the envelope, so it
   re-locks on the music that follows (a new tempo, or the same after a break).
5. **Beats** are declared, while locked, in the frame where the predicted grid passes (never twice within
   half a period); :meth:`predict_beats` projects the grid forward.

Cost: ~0.3 ms per frame on one core (``benchmarks/bench_live_rhythm.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SUB = 2  # onset-envelope sub-frames per output frame
WINDOW_S = 1024 / 15360  # FFT window (66.7 ms) and mel bands: the offline tracker's (choreo.audio)
N_MELS, FMIN_HZ, FMAX_HZ = 128, 0.0, 7680.0
TOP_DB = 80.0  # log-mel floor below the running peak
PEAK_HALF_LIFE_S = 30.0  # the running peak of the mel power halves in this time
TEMPO_SECONDS, PHASE_SECONDS = 8.0, 4.0
MIN_TEMPO_SECONDS = 1.5  # no tempo estimate from less envelope than this
TEMPO_EVERY = 3  # frames between tempo estimates
ACF_SMOOTH_S = 15.0  # time constant of the running mean of the autocorrelation
PRIOR_BPM, PRIOR_OCTAVES = 120.0, 1.0  # log-normal tempo prior (librosa's, as the offline tracker)
CONTINUITY_OCTAVES, CONTINUITY_FLOOR = 0.1, 1.0  # while locked, tempi far from the current one count 0.3 x
SAME_TEMPO = 0.04  # relative difference under which two estimates are "the same tempo"
SWITCH_S = 1.0  # a far tempo must persist this long before it replaces the current one
HARMONICS = (1.0, 0.6, 0.4, 0.25)  # the pulse train's Fourier weights
PHASES = 96
PHASE_GAIN = 0.15  # per frame, the share of the phase error the predicted grid corrects
PROFILE_BINS, PROFILE_S, PROFILE_MIN_S, PROFILE_RATIO = 24, 8.0, 3.0, 1.2  # the folded envelope (see _update_profile)
PERIOD_GAIN = 0.25  # per tempo estimate, the share of the period difference taken up
LATENCY_S = 0.0  # the envelope's lag behind the onsets
LOCK_ON, LOCK_OFF = 0.2, 0.1
LOCK_ON_S, LOCK_OFF_S = 0.5, 1.0
CONF_SMOOTH_S = 0.3
BREAK_BEATS = 2.0
SILENCE_RMS = 1e-4  # absolute: quieter than -80 dBFS is silence
QUIET_SHARE = 0.03  # relative: quieter than this share of the running RMS peak is a break
LEVEL_HALF_LIFE_S = 10.0
KEEP_S = 2.0  # envelope kept when the lock is lost (a break keeps none)


@dataclass(frozen=True, slots=True)
class RhythmFrame:
    """One analysis frame: audio up to ``time`` = (index + 1) / fps seconds."""

    index: int
    time: float  # s, end of the frame
    rms: float  # linear RMS of the frame's samples
    onset: float  # onset strength (log-mel flux, the larger of the frame's sub-frames)
    tempo: float  # BPM, 0 before any estimate
    period: float  # s, 60 / tempo (0 before any estimate)
    locked: bool
    confidence: float  # 0..1, smoothed pulse-train fit
    beat: bool  # a beat was declared in this frame
    next_beat: float  # s, predicted next beat after ``time`` (absolute); nan when not locked


class OnlineRhythm:
    """Causal tempo and beat tracker. ``push`` audio blocks, read ``RhythmFrame``s; see the module doc."""

    def __init__(self, sr: int, fps: int = 30, min_bpm: float = 60.0, max_bpm: float = 200.0):
        if int(sr) != sr or sr < 2000:
            raise ValueError(f"sr must be an integer sample rate >= 2000 Hz, got {sr}")
        if int(fps) != fps or not 1 <= fps <= 200:
            raise ValueError(f"fps must be an integer in 1..200, got {fps}")
        if not 0 < min_bpm < max_bpm:
            raise ValueError(f"need 0 < min_bpm < max_bpm, got {min_bpm}, {max_bpm}")
        self.sr, self.fps = int(sr), int(fps)
        self.min_bpm, self.max_bpm = float(min_bpm), float(max_bpm)
        self.rate = self.fps * SUB  # envelope samples per second
        self._n_fft = max(int(round(WINDOW_S * self.sr)), -(-self.sr // self.fps))
        self._window = np.hanning(self._n_fft + 1)[:-1]
        self._mel = _mel_filters(self.sr, self._n_fft)
        self._ring = np.zeros(self._n_fft)
        self._ring_pos = 0
        self._seen = 0  # samples received
        self._sub = 0  # sub-frames done
        self._next_end = self._sub_end(0)
        self._peak = 0.0
        self._peak_decay = 0.5 ** (1.0 / (PEAK_HALF_LIFE_S * self.rate))
        self._prev_db: np.ndarray | None = None
        self._flux_in_frame = 0.0
        # the envelope: a doubled ring, so the latest ``cap`` values are always one contiguous slice
        self._cap = int(math.ceil(max(TEMPO_SECONDS, PHASE_SECONDS) * self.rate)) + 2
        self._env = np.zeros(2 * self._cap)
        self._n_env = 0
        self._hist_start = 0  # the analysis ignores envelope before this sub-frame
        self._rms_recent = np.zeros(int(math.ceil(BREAK_BEATS * 60.0 / self.min_bpm * self.fps)) + 1)
        # tempo
        rate = self.rate
        self._lag_min = max(2, int(math.floor(60.0 * rate / self.max_bpm)))
        self._lag_max = int(math.ceil(60.0 * rate / self.min_bpm))
        lags = np.arange(self._lag_max + 2, dtype=np.float64)
        with np.errstate(divide="ignore"):
            self._prior = np.exp(-0.5 * (np.log2(60.0 * rate / np.maximum(lags, 1e-9) / PRIOR_BPM) / PRIOR_OCTAVES) ** 2)
        self._period = 0.0  # envelope samples per beat (0: none yet)
        self._overlap_cache: dict[int, np.ndarray] = {}
        self._tempo_window = np.hanning(int(round(TEMPO_SECONDS * rate)) + 1)[:-1]
        self._acf_count = 0
        self._acf: np.ndarray | None = None  # running mean of the normalised autocorrelation
        self._acf_gain = 1.0 - math.exp(-TEMPO_EVERY / (ACF_SMOOTH_S * self.fps))
        self._candidate = 0.0
        self._candidate_count = 0  # tempo estimates in a row near the candidate
        self._stable = 0  # tempo estimates in a row near the current period
        # phase
        self._harm = np.arange(1, len(HARMONICS) + 1, dtype=np.float64)
        self._harm_w = np.asarray(HARMONICS)
        theta = np.arange(PHASES) / PHASES
        self._phase_basis = np.exp(2j * np.pi * np.outer(self._harm, theta))  # (K, PHASES)
        n_phase = int(round(PHASE_SECONDS * rate))
        ramp = np.sin(0.5 * np.pi * np.linspace(0.0, 1.0, n_phase // 2, endpoint=False)) ** 2
        self._phase_w = np.concatenate([ramp, np.ones(n_phase - len(ramp))])
        self._phase_t = np.arange(-(n_phase - 1), 1, dtype=np.float64)
        self._ref = math.nan  # a beat of the predicted grid (s)
        self._profile = np.zeros(PROFILE_BINS)
        self._profile_age = 0
        self._profile_decay = math.exp(-1.0 / (PROFILE_S * self.fps))
        self._conf = 0.0
        self._conf_gain = 1.0 - math.exp(-1.0 / (CONF_SMOOTH_S * self.fps))
        # lock, levels, beats
        self.locked = False
        self._on, self._off = 0, 0
        self._rms_peak = 0.0
        self._level_decay = 0.5 ** (1.0 / (LEVEL_HALF_LIFE_S * self.fps))
        self._frame = 0
        self._beats: list[float] = []
        self._last_beat = -math.inf

    # ------------------------------------------------------------------------------------ public API
    @property
    def beats(self) -> np.ndarray:
        """Every beat declared so far (s, absolute stream time)."""
        return np.asarray(self._beats, dtype=np.float64)

    @property
    def tempo(self) -> float:
        return 60.0 * self.rate / self._period if self._period > 0 else 0.0

    def push(self, samples: np.ndarray) -> list[RhythmFrame]:
        """Feed mono audio (any length); returns the frames completed by it, oldest first."""
        x = np.asarray(samples, dtype=np.float32).reshape(-1)
        if x.size and not np.isfinite(x).all():
            x = np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)
        frames: list[RhythmFrame] = []
        i, n = 0, len(x)
        while i < n:
            take = min(n - i, self._next_end - self._seen)  # never more than one sub-hop <= n_fft
            self._write(x[i : i + take])
            i += take
            self._seen += take
            if self._seen == self._next_end:
                frame = self._subframe()
                if frame is not None:
                    frames.append(frame)
        return frames

    def predict_beats(self, after: float, count: int) -> np.ndarray:
        """The next ``count`` beats of the current grid later than ``after`` (s), skipping a grid beat that
        is one already declared. Also a best guess while unlocked (check ``locked``); empty before any
        tempo and phase."""
        if count <= 0 or self._period <= 0 or not math.isfinite(self._ref):
            return np.zeros(0)
        period = self._period / self.rate
        start = max(float(after), self._last_beat + 0.5 * period)
        first = self._ref + period * (math.floor((start - self._ref) / period) + 1)
        return first + period * np.arange(count)

    # ------------------------------------------------------------------------------------ audio front end
    def _sub_end(self, m: int) -> int:
        """The sample count at which sub-frame m is complete: ceil((m + 1) * sr / rate)."""
        return -(-(m + 1) * self.sr // self.rate)

    def _write(self, x: np.ndarray) -> None:
        n, pos = len(x), self._ring_pos
        first = min(n, self._n_fft - pos)
        self._ring[pos : pos + first] = x[:first]
        self._ring[: n - first] = x[first:]
        self._ring_pos = (pos + n) % self._n_fft

    def _latest(self) -> np.ndarray:
        return np.concatenate((self._ring[self._ring_pos :], self._ring[: self._ring_pos]))

    def _subframe(self) -> RhythmFrame | None:
        samples = self._latest()
        spectrum = np.fft.rfft(samples * self._window)
        mel = self._mel @ (spectrum.real**2 + spectrum.imag**2)
        self._peak = max(self._peak * self._peak_decay, float(mel.max()))
        floor = max(1e-10, self._peak * 10.0 ** (-TOP_DB / 10.0))
        db = 10.0 * np.log10(np.maximum(mel, floor))
        flux = float(np.maximum(db - self._prev_db, 0.0).mean()) if self._prev_db is not None else 0.0
        self._prev_db = db
        slot = self._n_env % self._cap
        self._env[slot] = self._env[slot + self._cap] = flux
        self._n_env += 1
        self._flux_in_frame = max(self._flux_in_frame, flux)
        self._sub += 1
        self._next_end = self._sub_end(self._sub)
        if self._sub % SUB:
            return None
        return self._end_frame(samples)

    def _recent(self, n: int) -> np.ndarray:
        """The latest n envelope values (n <= cap), oldest first."""
        end = self._n_env % self._cap + self._cap
        return self._env[end - n : end]

    # ------------------------------------------------------------------------------------ per frame
    def _end_frame(self, samples: np.ndarray) -> RhythmFrame:
        k = self._frame
        self._frame += 1
        now = (k + 1) / self.fps
        hop = -(-(k + 1) * self.sr // self.fps) - (-(-k * self.sr // self.fps))
        rms = float(np.sqrt(np.mean(samples[-hop:] ** 2))) if hop > 0 else 0.0
        onset, self._flux_in_frame = self._flux_in_frame, 0.0
        self._rms_recent[k % len(self._rms_recent)] = rms
        self._rms_peak = max(self._rms_peak * self._level_decay, rms)
        if k % TEMPO_EVERY == 0:
            self._update_tempo()
        raw_conf = self._update_phase(now)
        self._conf += self._conf_gain * (raw_conf - self._conf)
        self._update_lock()
        self._update_profile()
        beat = self._declare(now)
        period = self._period / self.rate
        next_beat = math.nan
        if self.locked:
            next_beat = float(self.predict_beats(now, 1)[0])
        return RhythmFrame(
            index=k, time=now, rms=rms, onset=onset, tempo=self.tempo, period=period,
            locked=self.locked, confidence=min(1.0, max(0.0, self._conf)), beat=beat, next_beat=next_beat,
        )  # fmt: skip

    def _available(self) -> int:
        return min(self._n_env - self._hist_start, self._cap)

    def _update_tempo(self) -> None:
        n = min(self._available(), int(round(TEMPO_SECONDS * self.rate)))
        if n < MIN_TEMPO_SECONDS * self.rate:
            return
        x = self._recent(n) * self._taper(n)  # not mean-removed, as librosa's tempogram
        size = 1 << int(math.ceil(math.log2(2 * n)))
        f = np.fft.rfft(x, size)
        ac = np.fft.irfft(f.real**2 + f.imag**2, size)[: self._lag_max + 2]
        if ac[0] <= 1e-12:
            return
        ac *= self._overlap_fix(n) / ac[0]
        self._acf_count += 1  # a running mean, then an exponential one of time constant ACF_SMOOTH_S
        gain = max(1.0 / self._acf_count, self._acf_gain)
        if self._acf is None:
            self._acf = ac
        else:
            self._acf += gain * (ac - self._acf)
        ac = self._acf
        hi = min(self._lag_max, n // 2)
        if hi - self._lag_min < 2:
            return
        lags = np.arange(self._lag_min, hi + 1)
        salience = np.maximum(ac[lags], 0.0) * self._prior[lags]
        if self.locked and self._period > 0:
            near = np.exp(-0.5 * (np.log2(lags / self._period) / CONTINUITY_OCTAVES) ** 2)
            salience *= CONTINUITY_FLOOR + (1.0 - CONTINUITY_FLOOR) * near
        j = int(np.argmax(salience))
        if salience[j] <= 0:
            return
        lag = float(lags[j])
        if 0 < j < len(lags) - 1:
            a, b, c = ac[lags[j] - 1], ac[lags[j]], ac[lags[j] + 1]
            curve = a - 2.0 * b + c
            if curve < 0:
                lag += float(np.clip(0.5 * (a - c) / curve, -0.5, 0.5))
        self._take_tempo(lag)

    def _taper(self, n: int) -> np.ndarray:
        """The tempo window's weights on the latest n envelope samples: the newest n of a Hann window of
        ``TEMPO_SECONDS`` (librosa's tempogram column ending now; a shorter history is zero-padded)."""
        return self._tempo_window[-n:]

    def _overlap_fix(self, n: int) -> np.ndarray:
        """Per lag, the window overlap of a full tempo window over that of an n-sample one: a short
        history (the start, after a reset) then weighs lags as a full window would."""
        fix = self._overlap_cache.get(n)
        if fix is None:
            full = int(round(TEMPO_SECONDS * self.rate))
            overlaps = []
            for length in (full, n):
                w = self._taper(length)
                size = 1 << int(math.ceil(math.log2(2 * length)))
                f = np.fft.rfft(w, size)
                r = np.fft.irfft(f.real**2 + f.imag**2, size)[: self._lag_max + 2]
                overlaps.append(np.maximum(r / r[0], 1e-3))
            fix = overlaps[0] / overlaps[1]
            if len(self._overlap_cache) < 4 * self._cap:
                self._overlap_cache[n] = fix
        return fix

    def _take_tempo(self, lag: float) -> None:
        if self._period <= 0:
            self._period, self._stable = lag, 0
            return
        if abs(lag / self._period - 1.0) <= SAME_TEMPO:
            self._period *= (lag / self._period) ** PERIOD_GAIN  # geometric smoothing
            self._stable += 1
            self._candidate_count = 0
            return
        if self._candidate > 0 and abs(lag / self._candidate - 1.0) <= SAME_TEMPO:
            self._candidate_count += 1
        else:
            self._candidate, self._candidate_count = lag, 1
        needed = SWITCH_S * self.fps / TEMPO_EVERY if self.locked else 2
        if self._candidate_count >= needed:
            self._period, self._stable, self._candidate_count = lag, 0, 0
            self._profile[:] = 0.0
            self._profile_age = 0

    def _comb(self, m: int, window: np.ndarray) -> tuple[np.ndarray, float]:
        """The pulse-train fit of the latest m envelope samples at each of PHASES offsets, and the
        normaliser that makes it a correlation (0 when the envelope is flat)."""
        w = window[-m:]
        x = self._recent(m)
        x = x - np.dot(w, x) / w.sum()
        spread = float(np.dot(w, x * x))  # the weighted variance, times sum(w)
        if spread <= 1e-12:
            return np.zeros(PHASES), 0.0
        angles = np.outer(self._harm, self._phase_t[-m:] * (2.0 * np.pi / self._period))
        coeffs = (np.cos(angles) - 1j * np.sin(angles)) @ (x * w)
        score = ((self._harm_w * coeffs) @ self._phase_basis).real
        return score, math.sqrt(spread * 0.5 * float(w.sum()) * float(self._harm_w @ self._harm_w))

    def _update_phase(self, now: float) -> float:
        """Measure the beat grid on the recent envelope and move the predicted grid towards it. Returns
        the raw confidence (0..1)."""
        m = min(self._available(), len(self._phase_w))
        if self._period <= 0 or m < self._period * 2:
            return 0.0
        score, norm = self._comb(m, self._phase_w)
        if norm <= 0:
            return 0.0
        period = self._period / self.rate
        if self.locked and math.isfinite(self._ref):  # follow the peak the grid is on
            here = ((self._ref + LATENCY_S) * self.rate - self._n_env) / self._period
            j = _climb(score, int(round(here * PHASES)) % PHASES)
        else:
            j = int(np.argmax(score))
        a, b, c = score[j - 1], score[j], score[(j + 1) % PHASES]
        curve = a - 2.0 * b + c
        delta = float(np.clip(0.5 * (a - c) / curve, -0.5, 0.5)) if curve < 0 else 0.0
        theta = ((j + delta) / PHASES) % 1.0
        measured = (self._n_env + theta * self._period) / self.rate - LATENCY_S  # the next measured beat
        if not math.isfinite(self._ref) or not self.locked:
            self._move_grid(measured)
        else:
            nearest = self._ref + period * round((measured - self._ref) / period)
            self._ref = nearest + PHASE_GAIN * (measured - nearest)
        self._ref -= period * math.floor((self._ref - now) / period)  # keep the reference near now
        return max(0.0, float(b) / norm)

    def _move_grid(self, beat: float) -> None:
        """Put a beat of the grid at ``beat`` (s), turning the folded profile with it."""
        if math.isfinite(self._ref) and self._period > 0:
            turn = ((beat - self._ref) * self.rate / self._period + 0.5) % 1.0 - 0.5  # periods, in [-0.5, 0.5)
            if abs(turn) * PROFILE_BINS >= 0.5:
                bins = np.arange(PROFILE_BINS, dtype=np.float64)
                self._profile = np.interp(bins + turn * PROFILE_BINS, bins, self._profile, period=PROFILE_BINS)
        self._ref = beat

    def _update_profile(self) -> None:
        """Fold the new envelope samples on the predicted grid (a slowly decaying histogram over the
        beat's phase). While locked, when its peak is clearly off the grid's beat (an off-beat or a
        third-of-a-beat lock), move the grid there: the long memory the phase window lacks."""
        if self._period <= 0 or not math.isfinite(self._ref):
            return
        period = self._period / self.rate
        idx = np.arange(self._n_env - SUB, self._n_env)
        phase = (((idx + 1) / self.rate - LATENCY_S - self._ref) / period) % 1.0
        bins = np.floor(phase * PROFILE_BINS + 0.5).astype(np.int64) % PROFILE_BINS
        self._profile *= self._profile_decay
        np.add.at(self._profile, bins, self._recent(SUB))
        self._profile_age += 1
        if not self.locked or self._profile_age < PROFILE_MIN_S * self.fps:
            return
        smooth = self._profile + 0.5 * (np.roll(self._profile, 1) + np.roll(self._profile, -1))
        best = int(np.argmax(smooth))
        if best != 0 and smooth[best] > PROFILE_RATIO * smooth[0]:
            shift = best if best <= PROFILE_BINS // 2 else best - PROFILE_BINS
            self._move_grid(self._ref + period * shift / PROFILE_BINS)

    def _in_break(self) -> bool:
        if self._period <= 0:
            return False
        n = min(self._frame, int(math.ceil(BREAK_BEATS * self._period / SUB)), len(self._rms_recent))
        if n <= 0:
            return False
        k = (self._frame - 1) % len(self._rms_recent)
        recent = self._rms_recent[np.arange(k - n + 1, k + 1) % len(self._rms_recent)]
        return float(recent.max()) < max(SILENCE_RMS, QUIET_SHARE * self._rms_peak)

    def _update_lock(self) -> None:
        on_needed, off_needed = LOCK_ON_S * self.fps, LOCK_OFF_S * self.fps
        if self._in_break():
            if self.locked or self._hist_start < self._n_env:
                self._lose(keep=0)
            return
        if not self.locked:
            steady = self._stable >= LOCK_ON_S * self.fps / TEMPO_EVERY
            self._on = self._on + 1 if (self._conf >= LOCK_ON and steady) else 0
            if self._on >= on_needed:
                self.locked, self._off = True, 0
            return
        self._off = self._off + 1 if self._conf < LOCK_OFF else 0
        if self._off >= off_needed:
            self._lose(keep=int(KEEP_S * self.rate))

    def _lose(self, keep: int) -> None:
        self.locked, self._on, self._off = False, 0, 0
        self._stable = 0

    def _declare(self, now: float) -> bool:
        if not self.locked:
            return False
        period = self._period / self.rate
        after = max(self._last_beat + 0.5 * period, now - 1.0 / self.fps)
        t = self._ref + period * (math.floor((after - self._ref) / period) + 1)
        if t > now:
            return False
        self._beats.append(t)
        self._last_beat = t
        return True


def _climb(score: np.ndarray, j: int) -> int:
    """The local maximum of the circular ``score`` reached by climbing from index j."""
    n = len(score)
    for _ in range(n):
        left, right = score[(j - 1) % n], score[(j + 1) % n]
        if left <= score[j] >= right:
            return j
        j = (j - 1) % n if left > right else (j + 1) % n
    return j


def _mel_filters(sr: int, n_fft: int) -> np.ndarray:
    """librosa's mel filterbank (Slaney), computed once."""
    from ..audio.numba_cache import configure

    configure()
    import librosa

    return librosa.filters.mel(sr=sr, n_fft=n_fft, n_mels=N_MELS, fmin=FMIN_HZ, fmax=min(FMAX_HZ, sr / 2.0)).astype(np.float64)


__all__ = ["OnlineRhythm", "RhythmFrame"]
