"""Online rhythm for ``choreo live``: a strictly causal onset envelope, tempo and beat-phase tracker.

:meth:`OnlineRhythm.push` takes mono audio in blocks of any size and returns a :class:`RhythmFrame` per
completed frame: frame k ends at (k + 1) / fps s, depends on no later sample, and is bit-identical whatever
the blocks (sub-frame m ends at sample ceil((m + 1) sr / (SUB fps))). After real-time PLP (Meier, Chiu &
Mueller, TISMIR 2024) and the offline tracker it is measured against (librosa's, :mod:`choreo.audio`):
(1) its onset envelope (log-mel flux), at SUB x fps; (2) its tempogram columns (TEMPO_SECONDS) averaged
(ACF_SMOOTH_S) under its tempo prior; a far tempo must persist SWITCH_S; short columns (FAST_*) that prefer
another tempo (CHANGE_RATIO x the current one's salience) for CHANGE_S are a tempo change; (3) phase: the
last PHASE_SECONDS against a pulse train (HARMONICS); locked, the grid climbs its own peak, PHASE_GAIN of
the way a frame (a phase-locked loop), and a histogram of the envelope over its phase (PROFILE_*) moves it
to a clearly stronger peak (an off-beat lock); (4) lock: smoothed correlation >= LOCK_ON for LOCK_ON_S;
lost under LOCK_OFF for LOCK_OFF_S or in a break (near-silence or no onsets for BREAK_BEATS beats). Beats
are declared, locked, in the frame where the grid passes one; :meth:`OnlineRhythm.predict_beats` projects
the grid. Cost: ~0.5 ms a frame at 22050 Hz on one core (``benchmarks/bench_live_rhythm.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SUB = 2  # onset-envelope sub-frames per output frame
WINDOW_S = 1024 / 15360  # FFT window (66.7 ms) and mel bands: the offline tracker's
N_MELS, FMIN_HZ, FMAX_HZ = 128, 0.0, 7680.0
TOP_DB, PEAK_HALF_LIFE_S = 80.0, 30.0  # log-mel floor below the running peak, which halves in 30 s
TEMPO_SECONDS, MIN_TEMPO_SECONDS, TEMPO_EVERY = 8.0, 1.5, 3
ACF_SMOOTH_S = 15.0
PRIOR_BPM, PRIOR_OCTAVES = 120.0, 1.0  # librosa's tempo prior (the offline tracker's)
SAME_TEMPO, PERIOD_GAIN = 0.04, 0.25  # within 4 %: the same tempo, taken up a quarter at a time (geometric)
SWITCH_S = 1.0  # a far tempo must persist this long before it replaces the current one (locked)
FAST_SECONDS, FAST_SMOOTH_S, CHANGE_S, CHANGE_RATIO = 3.0, 1.5, 1.0, 1.5
PHASE_SECONDS, PHASES, PHASE_GAIN = 4.0, 96, 0.15
HARMONICS = (1.0, 0.6, 0.4, 0.25)  # the pulse train's Fourier weights
PROFILE_BINS, PROFILE_S, PROFILE_MIN_S, PROFILE_RATIO = 24, 8.0, 3.0, 1.2
LOCK_ON, LOCK_OFF, LOCK_ON_S, LOCK_OFF_S, CONF_SMOOTH_S = 0.2, 0.1, 0.5, 1.0, 0.3
BREAK_BEATS, LEVEL_HALF_LIFE_S = 2.0, 10.0
SILENCE_RMS, QUIET_SHARE = 1e-4, 0.03  # a break: below -80 dBFS, or below 3 % of the running RMS peak ...
ONSET_QUIET = 0.25  # ... or the envelope's peak below a quarter of its running mean


@dataclass(frozen=True, slots=True)
class RhythmFrame:
    """One analysis frame: the audio up to ``time`` = (index + 1) / fps seconds."""

    index: int
    time: float  # s, end of the frame
    rms: float  # linear RMS of the frame's samples
    onset: float  # log-mel flux (dB), the larger of the frame's sub-frames
    tempo: float  # BPM, 0 before any estimate
    period: float  # s, 60 / tempo (0 before any)
    locked: bool  # the tracker is confident
    confidence: float  # 0..1, smoothed correlation of the envelope with the grid's pulse train
    beat: bool  # a beat was declared in this frame
    next_beat: float  # s, the predicted next beat after ``time``; nan when not locked


class OnlineRhythm:
    """Causal tempo and beat tracker; see the module doc. ``push`` audio, read :class:`RhythmFrame` s."""

    def __init__(self, sr: int, fps: int = 30, min_bpm: float = 60.0, max_bpm: float = 200.0):
        if not (int(sr) == sr >= 4000 and int(fps) == fps and 5 <= fps <= 120 and 20 <= min_bpm < max_bpm <= 400):
            raise ValueError(f"need an integer sr >= 4000 Hz (got {sr}), an integer fps in 5..120 (got {fps}) "
                             f"and 20 <= min_bpm < max_bpm <= 400 (got {min_bpm}, {max_bpm})")
        self.sr, self.fps = int(sr), int(fps)
        self.min_bpm, self.max_bpm = float(min_bpm), float(max_bpm)
        self.rate = rate = self.fps * SUB  # envelope samples per second
        self._n_fft = max(int(round(WINDOW_S * self.sr)), -(-self.sr // self.fps))
        self._window = np.hanning(self._n_fft + 1)[:-1]
        self._mel = _mel_filters(self.sr, self._n_fft)
        self._ring, self._ring_pos, self._seen, self._sub = np.zeros(self._n_fft), 0, 0, 0  # latest samples
        self._next_end = self._sub_end(0)
        self._peak, self._peak_decay = 0.0, 0.5 ** (1.0 / (PEAK_HALF_LIFE_S * rate))
        self._prev_db: np.ndarray | None = None
        self._flux_in_frame = 0.0  # the largest flux of the frame so far
        self._cap = int(math.ceil(max(TEMPO_SECONDS, PHASE_SECONDS) * rate)) + 2
        self._env = np.zeros(2 * self._cap)  # a doubled ring: the latest ``cap`` values are one slice
        self._n_env = self._hist_start = 0  # the analysis ignores the envelope before hist_start (a break)
        self._lag_min = max(2, int(math.floor(60.0 * rate / self.max_bpm)))
        self._lag_max = int(math.ceil(60.0 * rate / self.min_bpm))
        with np.errstate(divide="ignore"):
            bpm = 60.0 * rate / np.arange(self._lag_max + 2, dtype=np.float64)
            self._prior = np.exp(-0.5 * (np.log2(bpm / PRIOR_BPM) / PRIOR_OCTAVES) ** 2)
        self._prior[: self._lag_min] = self._prior[self._lag_max + 1 :] = 0.0  # (the lag range)
        self._slow_w = np.hanning(int(round(TEMPO_SECONDS * rate)) + 1)[:-1]
        self._fast_w = _ramp(int(round(FAST_SECONDS * rate)))
        self._acf, self._fast, self._acf_count = None, None, 0  # the averaged columns (slow, fast) and their count
        self._slow_gain, self._fast_gain = (_gain(TEMPO_EVERY / self.fps, t) for t in (ACF_SMOOTH_S, FAST_SMOOTH_S))
        self._period = 0.0  # envelope samples per beat, 0 before any estimate
        self._candidate, self._candidate_count, self._stable, self._change = 0.0, 0, 0, 0
        self._harm, self._harm_w = np.arange(1.0, len(HARMONICS) + 1), np.asarray(HARMONICS)
        self._phase_basis = np.exp(2j * np.pi * np.outer(self._harm, np.arange(PHASES) / PHASES))
        self._phase_w = _ramp(int(round(PHASE_SECONDS * rate)))
        self._phase_t = np.arange(-(len(self._phase_w) - 1), 1, dtype=np.float64)
        self._ref = math.nan  # a beat of the predicted grid (s), kept within a period after now
        self._profile, self._profile_age = np.zeros(PROFILE_BINS), 0
        self._profile_decay = 1.0 - _gain(1.0 / self.fps, PROFILE_S)
        self.locked, self._on, self._off, self._frame = False, 0, 0, 0
        self._conf, self._conf_gain = 0.0, _gain(1.0 / self.fps, CONF_SMOOTH_S)
        self._level_decay = 0.5 ** (1.0 / (LEVEL_HALF_LIFE_S * self.fps))
        self._rms_peak, self._onset_mean, self._last_beat = 0.0, 0.0, -math.inf
        span = int(math.ceil(BREAK_BEATS * 60.0 / self.min_bpm * self.fps)) + 1
        self._rms_recent, self._onset_recent = np.zeros(span), np.zeros(span)
        self._beats: list[float] = []

    @property
    def beats(self) -> np.ndarray:  # every beat declared so far (s, absolute stream time)
        return np.asarray(self._beats, dtype=np.float64)

    def push(self, samples: np.ndarray) -> list[RhythmFrame]:
        """Feed mono audio of any length (float, about -1..1); returns the frames it completed, oldest first."""
        x = np.nan_to_num(np.asarray(samples, dtype=np.float32).reshape(-1), nan=0.0, posinf=0.0, neginf=0.0)
        frames: list[RhythmFrame] = []
        i = 0
        while i < len(x):
            take = min(len(x) - i, self._next_end - self._seen)  # at most one sub-hop <= n_fft
            self._write(x[i : i + take])
            i, self._seen = i + take, self._seen + take
            if self._seen == self._next_end and (frame := self._subframe()) is not None:
                frames.append(frame)
        return frames

    def predict_beats(self, after: float, count: int) -> np.ndarray:
        """The next ``count`` beats of the grid after ``after`` (s, absolute) that are not declared yet (so
        at a declared beat, the ones after it); a guess while unlocked; empty before a tempo and phase."""
        if count <= 0 or self._period <= 0 or not math.isfinite(self._ref):
            return np.zeros(0)
        period = self._period / self.rate
        start = max(float(after), self._last_beat + 0.5 * period)
        first = self._ref + period * (math.floor((start - self._ref) / period) + 1)
        return first + period * np.arange(count)

    def _sub_end(self, m: int) -> int:  # the sample count that completes sub-frame m
        return -(-(m + 1) * self.sr // self.rate)

    def _write(self, x: np.ndarray) -> None:
        n, pos = len(x), self._ring_pos
        first = min(n, self._n_fft - pos)
        self._ring[pos : pos + first], self._ring[: n - first] = x[:first], x[first:]
        self._ring_pos = (pos + n) % self._n_fft

    def _subframe(self) -> RhythmFrame | None:
        samples = np.concatenate((self._ring[self._ring_pos :], self._ring[: self._ring_pos]))
        spectrum = np.fft.rfft(samples * self._window)
        mel = self._mel @ (spectrum.real**2 + spectrum.imag**2)
        self._peak = max(self._peak * self._peak_decay, float(mel.max()))
        db = 10.0 * np.log10(np.maximum(mel, max(1e-10, self._peak * 10.0 ** (-TOP_DB / 10.0))))
        flux = float(np.maximum(db - self._prev_db, 0.0).mean()) if self._prev_db is not None else 0.0
        self._prev_db = db
        slot = self._n_env % self._cap
        self._env[slot] = self._env[slot + self._cap] = flux
        self._n_env += 1
        self._flux_in_frame = max(self._flux_in_frame, flux)
        self._sub += 1
        self._next_end = self._sub_end(self._sub)
        return None if self._sub % SUB else self._end_frame(samples)

    def _recent(self, n: int) -> np.ndarray:  # the latest n (<= cap) envelope values, oldest first
        end = self._n_env % self._cap + self._cap
        return self._env[end - n : end]

    def _available(self) -> int:  # envelope samples the analysis may use
        return min(self._n_env - self._hist_start, self._cap)

    def _end_frame(self, samples: np.ndarray) -> RhythmFrame:
        k, self._frame = self._frame, self._frame + 1
        now = (k + 1) / self.fps
        hop = (-(k * self.sr) // self.fps) - (-((k + 1) * self.sr) // self.fps)  # samples in this frame
        rms = float(np.sqrt(np.mean(samples[-hop:] ** 2)))
        onset, self._flux_in_frame = self._flux_in_frame, 0.0
        self._rms_recent[k % len(self._rms_recent)] = rms
        self._onset_recent[k % len(self._onset_recent)] = onset
        self._rms_peak = max(self._rms_peak * self._level_decay, rms)
        if k % TEMPO_EVERY == 0:
            self._update_tempo()
        self._conf += self._conf_gain * (self._update_phase(now) - self._conf)
        self._update_lock()
        self._onset_mean += (1.0 - self._level_decay) * (onset - self._onset_mean)
        self._update_profile()
        beat = self._declare(now)
        ahead = self.predict_beats(now, 1) if self.locked else ()
        next_beat = float(ahead[0]) if len(ahead) else math.nan
        tempo = 60.0 * self.rate / self._period if self._period > 0 else 0.0
        return RhythmFrame(
            index=k, time=now, rms=rms, onset=onset, tempo=tempo, period=self._period / self.rate,
            locked=self.locked, confidence=min(1.0, max(0.0, self._conf)), beat=beat, next_beat=next_beat,
        )  # fmt: skip

    def _autocorr(self, x: np.ndarray) -> np.ndarray:
        size = 1 << int(math.ceil(math.log2(2 * len(x))))
        f = np.fft.rfft(x, size)
        return np.fft.irfft(f.real**2 + f.imag**2, size)[: self._lag_max + 2]

    def _column(self, window: np.ndarray) -> np.ndarray | None:
        """The autocorrelation (lags 0..lag_max + 1, lag 0 = 1) of the latest envelope under ``window``'s
        newest part; with a history shorter than the window, corrected per lag by the window's own
        autocorrelation over that of its part (so that lags weigh as under the full window)."""
        n = min(self._available(), len(window))
        if n < MIN_TEMPO_SECONDS * self.rate:
            return None
        ac = self._autocorr(self._recent(n) * window[-n:])
        if ac[0] <= 1e-12:
            return None
        ac /= ac[0]
        if n < len(window):
            full, part = self._autocorr(window), self._autocorr(window[-n:])
            ac *= np.maximum(full / full[0], 1e-3) / np.maximum(part / part[0], 1e-3)
            ac[n // 2 + 1 :] = 0.0  # lags beyond half the history are not measured
        return ac

    def _pick(self, ac: np.ndarray) -> tuple[float, np.ndarray]:
        """The best lag under the prior (parabola-refined; 0 if none) and the salience per lag."""
        salience = np.maximum(ac, 0.0) * self._prior
        j = int(np.argmax(salience))
        if salience[j] <= 0:
            return 0.0, salience
        return j + _vertex(ac[j - 1], ac[j], ac[j + 1]), salience

    def _update_tempo(self) -> None:
        slow, fast = self._column(self._slow_w), self._column(self._fast_w)
        if slow is None:
            return
        self._acf_count += 1  # a running mean first, then an exponential one
        gain = max(1.0 / self._acf_count, self._slow_gain)
        self._acf = slow if self._acf is None else self._acf + gain * (slow - self._acf)
        if fast is not None:
            gain = max(1.0 / self._acf_count, self._fast_gain)
            self._fast = fast if self._fast is None else self._fast + gain * (fast - self._fast)
        lag, _ = self._pick(self._acf)
        if lag > 0:
            self._take_tempo(lag)
        if self._fast is None or self._period <= 0:
            return
        lag, salience = self._pick(self._fast)
        ratio = lag / self._period if lag > 0 else 1.0
        current = salience[min(int(round(self._period)), len(salience) - 1)]
        other = abs(ratio - 1.0) > SAME_TEMPO and salience[int(round(lag))] > CHANGE_RATIO * current
        self._change = self._change + 1 if other else 0  # the short view prefers another tempo, clearly
        if self._change >= CHANGE_S * self.fps / TEMPO_EVERY:  # a tempo change: start again from the fast view
            self._acf = self._fast.copy()
            self._set_period(lag)
            self._lose()
            self._hist_start = max(self._hist_start, self._n_env - int(FAST_SECONDS * self.rate))

    def _take_tempo(self, lag: float) -> None:
        if self._period <= 0:
            self._set_period(lag)
        elif abs(lag / self._period - 1.0) <= SAME_TEMPO:
            self._period *= (lag / self._period) ** PERIOD_GAIN
            self._stable, self._candidate_count = self._stable + 1, 0
        else:
            same = self._candidate > 0 and abs(lag / self._candidate - 1.0) <= SAME_TEMPO
            self._candidate, self._candidate_count = lag, self._candidate_count + 1 if same else 1
            if self._candidate_count >= (SWITCH_S * self.fps / TEMPO_EVERY if self.locked else 2):
                self._set_period(lag)

    def _set_period(self, lag: float) -> None:  # a new tempo: its phase is measured afresh
        self._period, self._stable, self._candidate_count, self._change, self._profile_age = lag, 0, 0, 0, 0
        self._profile[:], self._ref = 0.0, math.nan

    def _comb(self, m: int) -> tuple[np.ndarray, float]:
        """The fit of the latest m envelope samples to the pulse train at each of PHASES offsets (offset
        theta: a pulse theta periods after the newest sample), and the norm that makes it a correlation."""
        w, x = self._phase_w[-m:], self._recent(m)
        x = x - np.dot(w, x) / w.sum()
        spread = float(np.dot(w, x * x))
        if spread <= 1e-12:
            return np.zeros(PHASES), 0.0
        angles = np.outer(self._harm, self._phase_t[-m:] * (2.0 * np.pi / self._period))
        coeffs = (np.cos(angles) - 1j * np.sin(angles)) @ (x * w)
        score = ((self._harm_w * coeffs) @ self._phase_basis).real
        return score, math.sqrt(spread * 0.5 * float(w.sum()) * float(self._harm_w @ self._harm_w))

    def _update_phase(self, now: float) -> float:
        """Measure the grid on the recent envelope, move the predicted one towards it; the raw confidence."""
        m = min(self._available(), len(self._phase_w))
        score, norm = self._comb(m) if self._period > 0 and m >= self._period * 2 else (None, 0.0)
        if norm <= 0:
            return 0.0
        period = self._period / self.rate
        if self.locked and math.isfinite(self._ref):  # follow the peak the grid is on
            here = (self._ref * self.rate - self._n_env) / self._period
            j = _climb(score, int(round(here * PHASES)) % PHASES)
        else:
            j = int(np.argmax(score))
        theta = (j + _vertex(score[j - 1], score[j], score[(j + 1) % PHASES])) / PHASES % 1.0
        measured = (self._n_env + theta * self._period) / self.rate  # the next measured beat (s)
        if not math.isfinite(self._ref) or not self.locked:
            self._move_grid(measured)
        else:
            nearest = self._ref + period * round((measured - self._ref) / period)
            self._ref = nearest + PHASE_GAIN * (measured - nearest)
        self._ref -= period * math.floor((self._ref - now) / period)
        return max(0.0, float(score[j]) / norm)

    def _move_grid(self, beat: float) -> None:
        """Put a beat of the grid at ``beat`` (s), turning the phase profile with it."""
        if math.isfinite(self._ref):
            turn = ((beat - self._ref) * self.rate / self._period + 0.5) % 1.0 - 0.5  # periods
            if abs(turn) * PROFILE_BINS >= 0.5:
                bins = np.arange(PROFILE_BINS, dtype=np.float64)
                self._profile = np.interp(bins + turn * PROFILE_BINS, bins, self._profile, period=PROFILE_BINS)
        self._ref = beat

    def _update_profile(self) -> None:
        """Fold the frame's envelope on the grid's phase (a decaying histogram); locked, move the grid to
        the histogram's peak when that is clearly stronger than the grid's own beat."""
        if self._period <= 0 or not math.isfinite(self._ref):
            return
        period = self._period / self.rate
        phase = ((np.arange(self._n_env - SUB + 1, self._n_env + 1) / self.rate - self._ref) / period) % 1.0
        self._profile *= self._profile_decay
        bins = np.floor(phase * PROFILE_BINS + 0.5).astype(np.int64) % PROFILE_BINS
        np.add.at(self._profile, bins, self._recent(SUB))
        self._profile_age += 1
        if not self.locked or self._profile_age < PROFILE_MIN_S * self.fps:
            return
        smooth = self._profile + 0.5 * (np.roll(self._profile, 1) + np.roll(self._profile, -1))
        best = int(np.argmax(smooth))
        if best and smooth[best] > PROFILE_RATIO * smooth[0]:
            shift = best if best <= PROFILE_BINS // 2 else best - PROFILE_BINS
            self._move_grid(self._ref + period * shift / PROFILE_BINS)

    def _in_break(self) -> bool:
        """Near-silence, or no onsets, for the last BREAK_BEATS beats."""
        if self._period <= 0:
            return False
        n = min(self._frame, int(math.ceil(BREAK_BEATS * self._period / SUB)), len(self._rms_recent))
        idx = np.arange(self._frame - n, self._frame) % len(self._rms_recent)
        quiet = float(self._rms_recent[idx].max()) < max(SILENCE_RMS, QUIET_SHARE * self._rms_peak)
        return quiet or float(self._onset_recent[idx].max()) < ONSET_QUIET * self._onset_mean

    def _update_lock(self) -> None:
        if self._in_break():
            self._lose()
            self._hist_start = self._n_env  # what follows a break is analysed afresh
        elif not self.locked:
            steady = self._stable >= LOCK_ON_S * self.fps / TEMPO_EVERY
            self._on = self._on + 1 if self._conf >= LOCK_ON and steady else 0
            if self._on >= LOCK_ON_S * self.fps:
                self.locked, self._off = True, 0
        else:
            self._off = self._off + 1 if self._conf < LOCK_OFF else 0
            if self._off >= LOCK_OFF_S * self.fps:
                self._lose()

    def _lose(self) -> None:  # the tempo and grid stay, as guesses
        self.locked, self._on, self._off, self._stable = False, 0, 0, 0

    def _declare(self, now: float) -> bool:
        """A beat in this frame: the grid passed one since the frame began (none declared half a period before)."""
        if not self.locked:
            return False
        period = self._period / self.rate
        after = max(self._last_beat + 0.5 * period, now - 1.0 / self.fps)
        t = self._ref + period * (math.floor((after - self._ref) / period) + 1)
        if t <= now:
            self._beats.append(t)
            self._last_beat = t
        return t <= now


def _gain(step: float, time_constant: float) -> float:  # of an exponential average
    return 1.0 - math.exp(-step / time_constant)


def _ramp(n: int) -> np.ndarray:
    """Window weights, oldest first: a raised-cosine rise over the older half, flat over the newer."""
    rise = np.sin(0.5 * np.pi * np.arange(n // 2) / max(1, n // 2)) ** 2
    return np.concatenate([rise, np.ones(n - len(rise))])


def _vertex(a: float, b: float, c: float) -> float:
    """The offset (-0.5..0.5) of the top of the parabola through (-1, a), (0, b), (1, c); 0 if none."""
    curve = a - 2.0 * b + c
    return float(np.clip(0.5 * (a - c) / curve, -0.5, 0.5)) if curve < 0 else 0.0


def _climb(score: np.ndarray, j: int) -> int:
    """The local maximum of the circular ``score`` reached by climbing from index j."""
    n = len(score)
    while not score[(j - 1) % n] <= score[j] >= score[(j + 1) % n]:
        j = (j - 1) % n if score[(j - 1) % n] > score[(j + 1) % n] else (j + 1) % n
    return j


def _mel_filters(sr: int, n_fft: int) -> np.ndarray:
    """librosa's (Slaney) mel filterbank, once per tracker."""
    from ..audio.numba_cache import configure

    configure()  # librosa imports numba: point its cache at choreo's first, as choreo.audio does
    import librosa

    return librosa.filters.mel(sr=sr, n_fft=n_fft, n_mels=N_MELS, fmin=FMIN_HZ, fmax=min(FMAX_HZ, sr / 2.0))


__all__ = ["OnlineRhythm", "RhythmFrame"]
