"""The paper's 36 music channels at 30 fps (:func:`music_features`; their layout and file, :class:`MusicFeatures`,
are in :mod:`choreo.audio.music_file`).

Why these choices (the sample rate and hop: see :mod:`choreo.audio.frames`):

- **Pitch with YIN, not pYIN.** pYIN is YIN plus a hidden-Markov voicing/octave smoother over hundreds of
  pitch states, and costs ~0.4 s per 10 s of audio; YIN itself (librosa.yin) is the exact deterministic
  estimator underneath, runs on the same centred frames (window 1024, hop 512) in ~0.25 s per 3 minutes,
  and needs no voicing model for music (a song is rarely unvoiced; silent frames are set to 0 by an RMS
  gate). The MIDI scale makes the channel linear in musical interval rather than in Hz.
- **Beats on a 60-fps onset envelope.** The beat tracker's tempo resolution is one frame of lag:
  at 30 fps that is up to 3 % at 175 BPM. The mel spectrogram is computed at hop 256 (60 fps), its even
  frames are exactly the 30-fps frames (used for MFCC and the onset channel), and librosa's tempo
  estimate and beat tracker run on the 60-fps onset envelope, halving the error. Beat times are kept
  in seconds; the beat channel marks the nearest 30-fps frame. The envelope gets two beats of zeros
  appended before tracking, so that librosa's path cannot end early on the envelope's last frame
  (see ``_track_beats``).
- **Bounded memory.** The song is held whole only as decoded (see :mod:`choreo.audio.decode`).
  :func:`music_features` works in chunks of ``CHUNK_SECONDS`` with ``CONTEXT_SECONDS`` of context on
  each side (longer than every analysis window), so the chunked result is the same as a one-piece
  analysis. Only the 60-fps log-mel
  spectrogram (105 MiB per hour) and the features are kept whole, because the dB floor (80 dB below the
  song's peak), the onset envelope and the beat tracker look at the whole song; the steps over the
  whole song (MFCC, onset strength, the tempogram behind the tempo) run in blocks of frames with the
  context they need, so none of them makes a song-sized temporary (librosa's tempogram alone would be
  1.3 GB for an hour). Measured: ~640 MB peak RSS for a 1-hour file, ~230 MB of which is librosa/scipy/numba.
- **Exactly librosa.** Every channel and the tempo equal the librosa call on the whole normalised song
  at 30 fps (``tests/test_audio.py::test_channels_equal_librosa_on_the_whole_song``); the chunking is
  only a way to compute the same numbers in bounded memory. The beats differ from a plain
  ``librosa.beat.beat_track`` only by the end-of-song fix above. The tuning of songs longer than 2 minutes is
  estimated on 8 excerpts of 15 s (librosa would run its pitch tracker over the whole song).
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..conditioning import beat_frames
from ..errors import AudioError
from .decode import load_audio
from .frames import FPS, HOP_LENGTH, SAMPLE_RATE, frames_for_duration
from .music_file import BEAT, CHROMA, MFCC, NUM_FEATURES, ONSET, PITCH, RMS, MusicFeatures

N_FFT = 1024  # analysis window of the STFT, RMS and YIN (66.7 ms)
N_MELS = 128  # mel bands under the MFCC and onset channels
N_MFCC = 20
CHROMA_FMIN_NOTE = "C1"  # constant-Q chroma: 7 octaves C1..B7, 36 bins per octave (librosa's defaults)
CHROMA_OCTAVES = 7
CHROMA_BINS_PER_OCTAVE = 36
PITCH_FMIN_NOTE, PITCH_FMAX_NOTE = "C2", "C7"  # YIN search range (65.4 Hz .. 2093 Hz)
TARGET_RMS = 0.1  # the volume normalisation: every song is scaled to this RMS (-20 dBFS) first
SILENT_FRAME_RMS = 1e-4  # frames quieter than this (60 dB below TARGET_RMS) get pitch 0
TOP_DB = 80.0  # log-mel floor below the song's loudest bin (librosa's default)
ONSET_OVERSAMPLE = 2  # the beat tracker's onset envelope runs at FPS * ONSET_OVERSAMPLE
CHUNK_SECONDS = 60.0  # music_features analyses long songs in pieces of this length ...
CONTEXT_SECONDS = 2.0  # ... with this much context each side (> the 1.6 s longest CQT filter)
TUNING_EXCERPTS, TUNING_EXCERPT_SECONDS = 8, 15.0  # tuning of songs > 2 min: estimated on 8 x 15 s
_COLUMN_BLOCK = 4096  # frames per block in the whole-song steps (MFCC, onset, tempogram)

ProgressCallback = Callable[[int, int], None]  # (frames done, frames total)


def beat_channel(beat_times: np.ndarray, n_frames: int, fps: int = FPS) -> np.ndarray:
    """One-hot beat channel ``(n_frames,)`` float32: 1 at the frame nearest each beat time (seconds).

    Frames come from :func:`choreo.conditioning.beat_frames` (rounded half up), the one rounding that
    the rhythm channels use too; beats outside the clip are dropped.
    """
    channel = np.zeros(int(n_frames), dtype=np.float32)
    channel[beat_frames(beat_times, int(n_frames), fps)] = 1.0
    return channel


def _global_rms(y: np.ndarray) -> float:
    total = 0.0
    for start in range(0, len(y), 1 << 20):
        block = y[start : start + (1 << 20)].astype(np.float64)
        total += float(np.dot(block, block))
    return math.sqrt(total / max(len(y), 1))


def _estimate_tuning(y: np.ndarray, gain: float) -> float:
    """librosa.estimate_tuning (in fractions of a 36-per-octave bin), on at most 8 x 15 s of a long song.

    For songs up to 2 minutes it is exactly what ``chroma_cqt(tuning=None)`` would compute.
    """
    librosa = _librosa()

    sr = SAMPLE_RATE
    n = len(y)
    span = int(TUNING_EXCERPT_SECONDS * sr)
    if n <= TUNING_EXCERPTS * span:
        pieces = [(0, n)]
    else:
        starts = np.linspace(0, n - span, TUNING_EXCERPTS).astype(np.int64)
        pieces = [(int(s), int(s) + span) for s in starts]
    pitches, mags = [], []
    for start, stop in pieces:
        pitch, mag = librosa.piptrack(y=y[start:stop] * np.float32(gain), sr=sr)
        mask = pitch > 0
        pitches.append(pitch[mask])
        mags.append(mag[mask])
    pitch, mag = np.concatenate(pitches), np.concatenate(mags)
    if len(pitch) == 0:
        return 0.0
    threshold = np.median(mag)
    return float(librosa.pitch_tuning(pitch[mag >= threshold], resolution=0.01, bins_per_octave=CHROMA_BINS_PER_OCTAVE))


def _local_features(segment: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rhythm analyses of one piece of (normalised) audio, on centred frames from its first sample:
    mel power at 60 fps ``(128, 2m)`` and RMS ``(m,)``, where m = 1 + len(segment) // HOP_LENGTH."""
    librosa = _librosa()

    sr = SAMPLE_RATE
    spectrum = np.abs(librosa.stft(segment, n_fft=N_FFT, hop_length=HOP_LENGTH // ONSET_OVERSAMPLE, center=True)) ** 2
    mel_power = librosa.feature.melspectrogram(S=spectrum, sr=sr, n_fft=N_FFT, n_mels=N_MELS)
    rms = librosa.feature.rms(y=segment, frame_length=N_FFT, hop_length=HOP_LENGTH, center=True)[0]
    return mel_power, rms


def _local_harmony(segment: np.ndarray, tuning: float) -> tuple[np.ndarray, np.ndarray]:
    """The harmony analyses of one piece, on the same frames: chroma ``(12, m)`` and YIN f0 in Hz ``(m,)``."""
    librosa = _librosa()

    sr = SAMPLE_RATE
    chroma = librosa.feature.chroma_cqt(
        y=segment,
        sr=sr,
        hop_length=HOP_LENGTH,
        fmin=librosa.note_to_hz(CHROMA_FMIN_NOTE),
        n_octaves=CHROMA_OCTAVES,
        bins_per_octave=CHROMA_BINS_PER_OCTAVE,
        tuning=tuning,
    )
    f0 = librosa.yin(
        segment,
        fmin=librosa.note_to_hz(PITCH_FMIN_NOTE),
        fmax=librosa.note_to_hz(PITCH_FMAX_NOTE),
        sr=sr,
        frame_length=N_FFT,
        hop_length=HOP_LENGTH,
        center=True,
    )
    return chroma, f0


def _onset_strength(log_mel: np.ndarray, hop: int, lag: int = 1) -> np.ndarray:
    """librosa.onset.onset_strength(S=log_mel, lag=1, max_size=1, center=True) for a centred STFT of
    window N_FFT and hop ``hop``, computed in column blocks so that an hour needs no full-size temporaries.

    ``log_mel`` is ``(bands, n)``; returns ``(n,)`` float32: the mean over bands of the positive change
    from frame j - lag to frame j, placed at frame j + N_FFT // (2 hop) (librosa's compensation for the
    centred window reaching an onset early).
    """
    bands, n = log_mel.shape
    shift = N_FFT // (2 * hop)
    envelope = np.zeros(n, dtype=np.float32)
    for first in range(lag, n, _COLUMN_BLOCK):
        stop = min(n, first + _COLUMN_BLOCK)
        flux = np.maximum(0.0, log_mel[:, first:stop] - log_mel[:, first - lag : stop - lag]).mean(axis=0)
        lo, hi = first + shift, min(n, stop + shift)
        if lo < hi:
            envelope[lo:hi] = flux[: hi - lo]
    return envelope


def _mean_tempogram(onset_envelope: np.ndarray, frame_rate: int, win_length: int) -> np.ndarray:
    """The time average of librosa's autocorrelation tempogram ``(win_length,)``, in blocks of frames.

    Each tempogram column only sees ``win_length`` envelope frames around it, so a block computed with
    ``win_length // 2`` frames of context each side gives exactly the whole-song columns; memory stays
    at one block instead of ``win_length`` x T (1.3 GB for an hour at 60 fps).
    """
    librosa = _librosa()

    n = len(onset_envelope)
    half = win_length // 2 + 1
    total = np.zeros(win_length, dtype=np.float64)
    block = max(1, _COLUMN_BLOCK // 2)  # the autocorrelation FFT of a block is ~50 x its frames x 4 bytes
    for first in range(0, n, block):
        stop = min(n, first + block)
        lo, hi = max(0, first - half), min(n, stop + half)
        columns = librosa.feature.tempogram(
            onset_envelope=onset_envelope[lo:hi],
            sr=SAMPLE_RATE,
            hop_length=SAMPLE_RATE // frame_rate,
            win_length=win_length,
        )
        total += columns[:, first - lo : stop - lo].sum(axis=1)
    return total / n


def _track_beats(onset_envelope: np.ndarray, frame_rate: int) -> tuple[float, np.ndarray]:
    """librosa's tempo estimate and dynamic-programming beat tracker on an onset envelope ``(n,)``.

    Returns (tempo in BPM, beat frame indices). One correction: librosa ends the beat path at the last
    local maximum of the cumulative score, and the envelope's final frame counts as one, so the last
    beat could be pulled up to half a beat early (seen on click tracks). The envelope is therefore
    extended by two beat periods of zero onset strength (the song is over: no onsets), the path ends
    on a phantom beat there, librosa's trim removes it, and beats beyond the real envelope are dropped.
    """
    librosa = _librosa()

    hop = SAMPLE_RATE // frame_rate
    if not np.any(onset_envelope):
        return 0.0, np.zeros(0, dtype=np.int64)
    win_length = int(librosa.time_to_frames(8.0, sr=SAMPLE_RATE, hop_length=hop))  # librosa's ac_size = 8 s
    mean_tempogram = _mean_tempogram(onset_envelope, frame_rate, win_length)[:, None]
    tempo = float(np.atleast_1d(librosa.feature.tempo(tg=mean_tempogram, sr=SAMPLE_RATE, hop_length=hop))[0])
    if not np.isfinite(tempo) or tempo <= 0:
        return 0.0, np.zeros(0, dtype=np.int64)
    pad = int(np.ceil(2 * 60.0 * frame_rate / tempo)) + 2
    padded = np.concatenate([onset_envelope, np.zeros(pad, dtype=onset_envelope.dtype)])
    from .beats import beat_track  # librosa.beat.beat_track's tracker, with numba's disk cache (see beats.py)

    beats = np.asarray(beat_track(padded, SAMPLE_RATE / hop, tempo), dtype=np.int64)
    return tempo, beats[beats < len(onset_envelope)]


def _librosa():
    """librosa, imported after numba's disk cache is pointed at the user cache dir (see numba_cache.py)."""
    from .numba_cache import configure

    configure()
    import librosa

    return librosa


def _take(array: np.ndarray, start: int, count: int) -> np.ndarray:
    """``array[..., start:start + count]``, zero-padded at the end if the analysis came out short."""
    piece = array[..., start : start + count]
    if piece.shape[-1] < count:
        pad = [(0, 0)] * (piece.ndim - 1) + [(0, count - piece.shape[-1])]
        piece = np.pad(piece, pad)
    return piece


def _prepared(audio: np.ndarray, sr: int) -> tuple[np.ndarray, float, int, float]:
    """Checked mono audio -> (float32 samples at SAMPLE_RATE, the gain to TARGET_RMS, frames, seconds)."""
    audio = np.asarray(audio)
    if audio.ndim != 1:
        raise AudioError(
            f"audio must be mono of shape (n_samples,), got shape {audio.shape}: use choreo.audio.load_audio"
        )
    if not np.issubdtype(audio.dtype, np.number):
        raise AudioError(f"audio must be numeric samples, got dtype {audio.dtype}")
    sr = int(sr)
    if sr <= 0:
        raise AudioError(f"sample rate must be positive, got {sr}")
    if len(audio) * FPS < sr:
        raise AudioError(
            f"audio is too short ({1000.0 * len(audio) / sr:.1f} ms; "
            f"at least one dance frame, {1000.0 / FPS:.1f} ms, is needed)"
        )
    if not np.isfinite(audio).all():
        raise AudioError("audio contains NaN or infinite samples")
    duration = len(audio) / sr
    n_frames = frames_for_duration(len(audio), sr)
    y = np.asarray(audio, dtype=np.float32)
    if sr != SAMPLE_RATE:
        import soxr

        y = soxr.resample(y, sr, SAMPLE_RATE, quality="HQ").astype(np.float32, copy=False)
    rms_level = _global_rms(y)
    gain = TARGET_RMS / rms_level if rms_level > 1e-9 else 1.0  # all-zero audio stays zero
    return y, gain, n_frames, float(duration)


def _segments(y: np.ndarray, gain: float, n_frames: int):
    """The pieces long songs are analysed in: (first, last, offset, segment) for frames first..last-1,
    where the segment (normalised audio with context) starts ``offset`` frames before ``first``."""
    chunk = max(1, int(round(CHUNK_SECONDS * FPS)))
    context = int(round(CONTEXT_SECONDS * FPS))
    for first in range(0, n_frames, chunk):
        last = min(n_frames, first + chunk)
        start_frame = max(0, first - context)  # segments start on a frame boundary: same centred frames
        start, stop = start_frame * HOP_LENGTH, min(len(y), (last + context) * HOP_LENGTH)
        segment = y[start:stop] * np.float32(gain)
        if len(segment) < 2 * N_FFT:  # very short songs: zero padding is what centred frames do anyway
            segment = np.pad(segment, (0, 2 * N_FFT - len(segment)))
        yield first, last, first - start_frame, segment


def _harmony(y: np.ndarray, gain: float, n_frames: int, rms: np.ndarray, progress=None) -> tuple[np.ndarray, np.ndarray]:
    """The chroma ``(12, T)`` and pitch ``(T,)`` channels (tuning, constant-Q chroma, YIN)."""
    librosa = _librosa()

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # librosa warns about empty frequency sets (silence), short inputs
        tuning = _estimate_tuning(y, gain)
        chroma = np.zeros((12, n_frames), dtype=np.float32)
        f0 = np.zeros(n_frames, dtype=np.float32)
        for first, last, offset, segment in _segments(y, gain, n_frames):
            seg_chroma, seg_f0 = _local_harmony(segment, tuning)
            chroma[:, first:last] = _take(seg_chroma, offset, last - first)
            f0[first:last] = _take(seg_f0, offset, last - first)
            if progress is not None:
                progress(last, n_frames)
    pitch = np.where(
        (rms >= SILENT_FRAME_RMS) & np.isfinite(f0) & (f0 > 0),
        librosa.hz_to_midi(np.maximum(f0, 1e-3)),
        0.0,
    )
    clean = {"nan": 0.0, "posinf": 0.0, "neginf": 0.0}  # as music_features does for every channel
    return np.nan_to_num(chroma, **clean), np.nan_to_num(pitch, **clean)


def music_features(
    audio: np.ndarray, sr: int = SAMPLE_RATE, progress: Optional[ProgressCallback] = None, harmony: bool = True
) -> MusicFeatures:
    """The paper's 36 music channels at 30 fps for mono audio ``(n_samples,)`` at ``sr`` Hz.

    Returns :class:`MusicFeatures` with ``features`` of shape ``(T, 36)`` float32, where
    ``T = floor(n_samples * 30 / sr + 1/2)`` (the duration times 30, rounded half up) and row t describes
    audio time t / 30 s. The audio is resampled to ``SAMPLE_RATE`` if needed and scaled to RMS
    ``TARGET_RMS`` first. Silence gives finite features, no beats and tempo 0. ``progress(done, total)``
    is called as the chunks finish.

    ``harmony=False`` skips the chroma and pitch channels (left at 0, ``.harmony`` False), a third of
    the work: the motion-graph model dances to the rhythm channels alone. :func:`add_harmony` adds them
    later, exactly as they would have been.
    """
    librosa = _librosa()

    y, gain, n_frames, duration = _prepared(audio, sr)
    rhythm_progress = None if harmony else progress  # the harmony pass, most of the work, reports when it runs

    with warnings.catch_warnings():
        # librosa warns about empty frequency sets (silence) and short inputs; the library prints nothing.
        warnings.simplefilter("ignore")
        oversample = ONSET_OVERSAMPLE
        mel_db = np.zeros((N_MELS, oversample * n_frames), dtype=np.float32)  # (128, 2T) log-mel at 60 fps
        rms = np.zeros(n_frames, dtype=np.float32)
        for first, last, offset, segment in _segments(y, gain, n_frames):
            seg_mel, seg_rms = _local_features(segment)
            count = last - first
            seg_mel = _take(seg_mel, oversample * offset, oversample * count)
            mel_db[:, oversample * first : oversample * last] = librosa.power_to_db(seg_mel, amin=1e-10, top_db=None)
            rms[first:last] = _take(seg_rms, offset, count)
            if rhythm_progress is not None:
                rhythm_progress(last, n_frames)

        # = librosa.power_to_db(power, top_db=80) at each frame rate: the floor is 80 dB below the loudest
        # bin. The even 60-fps frames are exactly the 30-fps frames.
        mel_db_30 = mel_db[:, ::oversample]
        mel_db_30 = np.maximum(mel_db_30, mel_db_30.max() - TOP_DB)  # (128, T), a copy
        np.maximum(mel_db, mel_db.max() - TOP_DB, out=mel_db)
        mfcc = np.zeros((N_MFCC, n_frames), dtype=np.float32)
        for first in range(0, n_frames, _COLUMN_BLOCK):  # MFCC is per frame: blocks bound the DCT's memory
            block = slice(first, min(n_frames, first + _COLUMN_BLOCK))
            mfcc[:, block] = librosa.feature.mfcc(S=np.ascontiguousarray(mel_db_30[:, block]), n_mfcc=N_MFCC)
        onset = _onset_strength(mel_db_30, HOP_LENGTH)  # (T,)
        onset_fine = _onset_strength(mel_db, HOP_LENGTH // oversample)  # (2T,) 60 fps, for the beat tracker
        del mel_db, mel_db_30
        tempo, beat_frames = _track_beats(onset_fine, FPS * oversample)
    beat_times = beat_frames.astype(np.float64) / (FPS * oversample)

    features = np.zeros((n_frames, NUM_FEATURES), dtype=np.float32)
    features[:, MFCC] = mfcc[:, :n_frames].T
    if harmony:
        chroma, pitch = _harmony(y, gain, n_frames, rms, progress)
        features[:, CHROMA] = chroma.T
        features[:, PITCH] = pitch
    features[:, RMS] = rms
    features[:, BEAT] = beat_channel(beat_times, n_frames)
    features[:, ONSET] = onset[:n_frames]
    np.nan_to_num(features, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
    return MusicFeatures(
        features=features,
        beat_times=beat_times,
        tempo=tempo if np.isfinite(tempo) else 0.0,
        duration=duration,
        harmony=harmony,
    )


def add_harmony(music: MusicFeatures, audio: np.ndarray, sr: int = SAMPLE_RATE,
                progress: Optional[ProgressCallback] = None) -> MusicFeatures:
    """``music`` read with ``harmony=False``, completed with the chroma and pitch channels of ``audio`` (the
    same song): the features :func:`music_features` computes in one go, bit for bit. A new object."""
    if music.harmony:
        return music
    y, gain, n_frames, _ = _prepared(audio, sr)
    if n_frames != music.n_frames:
        raise AudioError(f"the audio has {n_frames} frames, the music features {music.n_frames}: not the same song")
    features = np.array(music.features, dtype=np.float32)
    chroma, pitch = _harmony(y, gain, n_frames, features[:, RMS], progress)
    features[:, CHROMA] = chroma.T
    features[:, PITCH] = pitch
    return dataclasses.replace(music, features=features, harmony=True)


def extract_music(path: str | os.PathLike, progress: Optional[ProgressCallback] = None, harmony: bool = True) -> MusicFeatures:
    """:func:`load_audio` + :func:`music_features`: the features of an audio file (AudioError if unusable).
    ``harmony=False``: without the chroma and pitch channels (see :func:`music_features`)."""
    from ..inputs import check_unchanged, file_version

    path = Path(path)
    version = file_version(path)
    audio = load_audio(path)
    try:
        from . import numba_cache

        music = numba_cache.healing(music_features, audio, SAMPLE_RATE, progress=progress, harmony=harmony)
    except AudioError as exc:
        raise AudioError(f"{path}: {exc}") from None
    from ..io_utils import sha256_file

    music.source = str(path.resolve())  # so a saved .music.npz knows the song it came from
    try:
        music.source_sha256 = sha256_file(path)
    except OSError:
        pass
    check_unchanged(path, version, AudioError)  # the features, the sha256 and a soundtrack: of one version
    music.source_version = version
    return music
