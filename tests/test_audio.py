"""choreo.audio and choreo.synth: decoding, the 36 music channels at 30 fps, tempo and beats."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from choreo import audio, synth
from choreo.audio import FPS, HOP_LENGTH, SAMPLE_RATE, AudioError, MusicFeatures
from choreo.errors import ChoreoError

SR = SAMPLE_RATE


def ffmpeg_exe() -> str:
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


def encode_with_ffmpeg(src, dst, *codec: str) -> None:
    subprocess.run([ffmpeg_exe(), "-nostdin", "-v", "error", "-y", "-i", str(src), *codec, str(dst)], check=True)


@pytest.fixture(scope="module")
def song():
    """8 s of the example song at the analysis rate."""
    return synth.example_song(seconds=8.0, bpm=120.0, sr=SR, seed=1)


@pytest.fixture(scope="module")
def song_features(song):
    return audio.music_features(song, SR)


# ------------------------------------------------------------------------------------------- constants


def test_constants_give_exactly_30_fps():
    assert FPS == 30
    assert SAMPLE_RATE % HOP_LENGTH == 0 and SAMPLE_RATE // HOP_LENGTH == FPS
    assert len(audio.FEATURE_NAMES) == audio.NUM_FEATURES == 36
    assert len(set(audio.FEATURE_NAMES)) == 36
    names = audio.FEATURE_NAMES
    assert names[audio.MFCC] == tuple(f"mfcc_{i:02d}" for i in range(20))
    assert [n.split("_")[0] for n in names[audio.CHROMA]] == ["chroma"] * 12
    channels = (audio.PITCH, audio.RMS, audio.BEAT, audio.ONSET)
    assert [names[i] for i in channels] == ["pitch", "rms", "beat", "onset"]
    # librosa's CQT is only fast when the hop is divisible by 2^(octaves - 1)
    assert HOP_LENGTH % 2 ** (audio.CHROMA_OCTAVES - 1) == 0


@pytest.mark.parametrize(
    "n_samples, sr, expected",
    [
        (512, SR, 1),
        (256, SR, 1),  # exactly half a frame: the tie goes up
        (512 * 10 + 255, SR, 10),
        (512 * 10 + 256, SR, 11),  # the tie goes up
        (44100, 44100, 30),
        (44100 * 3 + 735, 44100, 91),
    ],
)
def test_frame_count_rounds_duration_times_30_half_up(n_samples, sr, expected):
    assert audio.frames_for_duration(n_samples, sr) == expected


# ------------------------------------------------------------------------------------------- tempo, beats


@pytest.mark.parametrize("bpm", [90.0, 120.0, 128.0])
def test_click_track_tempo_and_beats(bpm):
    offset, seconds = 0.25, 16.0
    clicks = synth.click_track(bpm, seconds, offset=offset)
    music = audio.music_features(clicks, SR)
    click_times = offset + np.arange(0, seconds * bpm / 60) * 60.0 / bpm
    click_times = click_times[click_times < seconds]

    assert abs(music.tempo - bpm) / bpm <= 0.02
    assert len(music.beat_times) >= 0.8 * len(click_times)
    # every beat is within one frame of a click ...
    distance = np.abs(music.beat_times[:, None] - click_times[None, :]).min(axis=1)
    assert distance.max() <= 1.0 / FPS
    # ... and so is every frame the beat channel marks
    beat_frames = np.flatnonzero(music.features[:, audio.BEAT])
    click_frames = np.round(click_times * FPS)
    assert len(beat_frames) == len(music.beat_times)
    assert np.abs(beat_frames[:, None] - click_frames[None, :]).min(axis=1).max() <= 1
    np.testing.assert_array_equal(music.features[:, audio.BEAT], audio.beat_channel(music.beat_times, music.n_frames))


def test_example_song_has_its_tempo_and_chords(song_features):
    music = song_features
    assert abs(music.tempo - 120.0) / 120.0 <= 0.02
    assert np.all(np.abs(music.beat_times * 2 - np.round(music.beat_times * 2)) <= 2 / FPS)  # on the 0.5 s grid
    # one chord per 2 s bar, I-vi-IV-V in C: the three strongest chroma bins of each bar are its triad
    chroma = music.features[:, audio.CHROMA]
    notes = ["C", "C#", "D", "D#", "E", "F", "F#", "G", "G#", "A", "A#", "B"]
    triads = [{"C", "E", "G"}, {"A", "C", "E"}, {"F", "A", "C"}, {"G", "B", "D"}]
    for bar, triad in enumerate(triads):
        frames = slice(60 * bar + 5, 60 * bar + 55)
        assert {notes[i] for i in np.argsort(chroma[frames].mean(0))[-3:]} == triad, bar
    assert np.all(music.features[:, audio.MFCC].std(0) > 0)


# ------------------------------------------------------------------------------------------- frames and time


def test_frame_t_is_audio_time_t_over_30():
    # a 1 kHz tone from 1.0 s to 2.0 s: the RMS channel switches at frames 30 and 60, the onset peaks at 30
    y = np.zeros(3 * SR, dtype=np.float32)
    t = np.arange(SR) / SR
    y[SR : 2 * SR] = 0.5 * np.sin(2 * np.pi * 1000 * t)
    music = audio.music_features(y, SR)
    assert music.n_frames == 90
    loud = np.flatnonzero(music.features[:, audio.RMS] > 0.5 * music.features[:, audio.RMS].max())
    assert abs(loud[0] - 30) <= 1 and abs(loud[-1] - 60) <= 1
    assert abs(int(np.argmax(music.features[:, audio.ONSET])) - 30) <= 1
    # the pitch channel reads the tone as MIDI note 83 (B5, 987.8 Hz) .. 84 (C6): 1 kHz = MIDI 83.2
    assert np.allclose(music.features[35:55, audio.PITCH], 83.21, atol=0.1)
    assert np.all(music.features[:20, audio.PITCH] == 0)  # silent frames


@pytest.mark.parametrize("seconds", [1 / 30, 0.05, 1.0, 2.49])
def test_short_inputs_have_the_stated_frame_count(seconds):
    y = synth.example_song(seconds=seconds, sr=SR)
    music = audio.music_features(y, SR)
    assert music.n_frames == audio.frames_for_duration(len(y), SR) == int(np.floor(len(y) / SR * FPS + 0.5))
    assert music.features.shape == (music.n_frames, 36) and music.features.dtype == np.float32
    assert np.isfinite(music.features).all()


def test_silence_is_valid_no_beats_no_nan():
    music = audio.music_features(np.zeros(4 * SR, dtype=np.float32), SR)
    assert music.features.shape == (120, 36)
    assert np.isfinite(music.features).all()
    assert len(music.beat_times) == 0 and music.tempo == 0.0
    assert not music.features[:, audio.BEAT].any()
    assert not music.features[:, audio.PITCH].any()


def test_too_short_and_bad_arrays_are_audio_errors():
    with pytest.raises(AudioError, match="too short"):
        audio.music_features(np.zeros(SR // 30 - 1, dtype=np.float32), SR)
    with pytest.raises(AudioError, match="mono"):
        audio.music_features(np.zeros((2, SR), dtype=np.float32), SR)
    with pytest.raises(AudioError, match="NaN"):
        audio.music_features(np.full(SR, np.nan, dtype=np.float32), SR)


def test_volume_is_normalised_first(song, song_features):
    quiet = audio.music_features(song * 0.01, SR)
    np.testing.assert_allclose(quiet.features, song_features.features, rtol=1e-3, atol=1e-3)
    np.testing.assert_array_equal(quiet.beat_times, song_features.beat_times)


def test_chunked_analysis_equals_one_piece(monkeypatch, song, song_features):
    monkeypatch.setattr(audio.features, "CHUNK_SECONDS", 2.5)  # 8 s in 4 pieces with 2 s of context each side
    chunked = audio.music_features(song, SR)
    scale = np.abs(song_features.features).max(axis=0) + 1e-6
    assert np.max(np.abs(chunked.features - song_features.features) / scale) < 1e-3
    np.testing.assert_array_equal(chunked.beat_times, song_features.beat_times)


def test_other_input_rate_matches(song_features):
    y44 = synth.example_song(seconds=8.0, bpm=120.0, sr=44100, seed=1)
    music = audio.music_features(y44, 44100)
    assert music.n_frames == song_features.n_frames == 240
    assert abs(music.tempo - song_features.tempo) < 1.0
    assert np.allclose(music.beat_times, song_features.beat_times, atol=1.5 / FPS)


def test_progress_callback_counts_frames(monkeypatch, song):
    monkeypatch.setattr(audio.features, "CHUNK_SECONDS", 3.0)
    calls = []
    audio.music_features(song, SR, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(90, 240), (180, 240), (240, 240)]


# ------------------------------------------------------------------------------------------- helpers, files


def test_beat_channel_rounds_and_drops_outside():
    channel = audio.beat_channel(np.array([0.0, 0.49 / 30, 0.5 / 30, 1.0, 9.99, -0.5]), n_frames=60)
    assert channel.dtype == np.float32 and channel.shape == (60,)
    assert np.flatnonzero(channel).tolist() == [0, 1, 30]


def test_save_load_round_trip(tmp_path, song_features):
    path = song_features.save(tmp_path / "song.music.npz")
    with np.load(path) as data:
        keys = {"features", "names", "fps", "sr", "hop", "beat_times", "tempo", "duration", "format_version"}
        assert set(data.files) == keys
        assert data["features"].shape == (240, 36) and int(data["format_version"]) == audio.FORMAT_VERSION
    back = MusicFeatures.load(path)
    np.testing.assert_array_equal(back.features, song_features.features)
    np.testing.assert_array_equal(back.beat_times, song_features.beat_times)
    assert (back.tempo, back.duration, back.sr, back.hop, back.fps) == (
        song_features.tempo, 8.0, SR, HOP_LENGTH, FPS)
    assert tuple(back.names) == audio.FEATURE_NAMES and back.n_frames == 240
    with pytest.raises(ChoreoError, match="already exists"):
        song_features.save(path)
    song_features.save(path, force=True)


def test_load_refuses_other_versions_and_other_files(tmp_path, song_features):
    path = song_features.save(tmp_path / "a.music.npz")
    with np.load(path) as data:
        arrays = dict(data)
    arrays["format_version"] = np.int64(99)
    np.savez(tmp_path / "old.npz", **arrays)
    with pytest.raises(AudioError, match="format version 99"):
        MusicFeatures.load(tmp_path / "old.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(AudioError, match="text.npz: not a choreo music-feature file"):
        MusicFeatures.load(tmp_path / "text.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(AudioError, match="missing"):
        MusicFeatures.load(tmp_path / "other.npz")
    with pytest.raises(AudioError, match="no such file"):
        MusicFeatures.load(tmp_path / "absent.npz")


def test_load_audio_any_rate_and_channel_count(tmp_path):
    sr_in = 44100
    mono = synth.example_song(seconds=3.0, sr=sr_in)
    three = np.stack([mono, 0.5 * mono, np.zeros_like(mono)], axis=1)  # (n, 3)
    sf.write(tmp_path / "three.wav", three, sr_in, subtype="FLOAT")
    sf.write(tmp_path / "mono.flac", mono, sr_in)
    y3 = audio.load_audio(tmp_path / "three.wav")
    y1 = audio.load_audio(tmp_path / "mono.flac")
    assert y3.dtype == np.float32 and y3.ndim == 1
    assert abs(len(y3) - 3.0 * SR) <= 1 and len(y1) == len(y3)
    np.testing.assert_allclose(y3, 0.5 * y1, atol=2e-4)  # the mean of the channels
    y22 = audio.load_audio(tmp_path / "three.wav", sr=22050)
    assert abs(len(y22) - 3 * 22050) <= 1


def test_load_audio_through_ffmpeg_and_mp3(tmp_path):
    y = synth.example_song(seconds=3.0, sr=22050)
    synth.write_wav(tmp_path / "song.wav", y, 22050)
    encode_with_ffmpeg(tmp_path / "song.wav", tmp_path / "song.m4a", "-c:a", "aac", "-b:a", "128k")
    sf.write(tmp_path / "song.mp3", y, 22050)
    reference = audio.load_audio(tmp_path / "song.wav")
    for name in ("song.m4a", "song.mp3"):
        decoded = audio.load_audio(tmp_path / name)
        assert abs(len(decoded) - len(reference)) <= 0.06 * SR  # codecs pad by a frame or so
        # same music: the best lag aligns it with the WAV with a high correlation
        n = min(len(decoded), len(reference)) - 2048
        corr = max(np.corrcoef(decoded[lag : lag + n], reference[:n])[0, 1] for lag in range(0, 1024, 1))
        assert corr > 0.9, name
    music = audio.extract_music(tmp_path / "song.m4a")
    assert abs(music.tempo - 120.0) / 120.0 <= 0.02


def _bad_files(tmp_path):
    good = synth.example_song(seconds=2.0, sr=22050)
    synth.write_wav(tmp_path / "good.wav", good, 22050)
    data = (tmp_path / "good.wav").read_bytes()
    (tmp_path / "folder.wav").mkdir()
    (tmp_path / "text.wav").write_text("this is not audio\n" * 20)
    (tmp_path / "zero.wav").write_bytes(b"")
    (tmp_path / "truncated.wav").write_bytes(data[: len(data) // 2])
    sf.write(tmp_path / "good.flac", good, 22050)
    flac = (tmp_path / "good.flac").read_bytes()
    (tmp_path / "truncated.flac").write_bytes(flac[: len(flac) // 2])
    sf.write(tmp_path / "good.ogg", good, 22050)
    (tmp_path / "garbage.ogg").write_bytes(np.random.default_rng(0).bytes(5000))
    encode_with_ffmpeg(tmp_path / "good.wav", tmp_path / "good.m4a", "-c:a", "aac")
    (tmp_path / "truncated.m4a").write_bytes((tmp_path / "good.m4a").read_bytes()[:4000])
    synth.write_wav(tmp_path / "short.wav", good[:300], 22050)  # 13.6 ms < one frame
    return {
        "absent.wav": "no such file",
        "folder.wav": "is a folder",
        "text.wav": "not a readable audio file",
        "zero.wav": "empty file",
        "truncated.wav": "truncated",
        "truncated.flac": "corrupt or truncated",
        "garbage.ogg": "not a readable audio file",
        "truncated.m4a": "not a readable audio file",
        "short.wav": "too short",
    }


def test_bad_files_raise_one_line_audio_errors(tmp_path):
    for name, reason in _bad_files(tmp_path).items():
        with pytest.raises(AudioError) as info:
            audio.load_audio(tmp_path / name)
        message = str(info.value)
        assert message.startswith(str(tmp_path / name) + ": ") and reason in message, message
        assert "\n" not in message


@pytest.mark.shared
def test_real_recordings(shared_data):
    songs = sorted((shared_data / "music").glob("*.ogg"))
    if not songs:
        pytest.skip("no recordings in ../shared/data/music")
    for path in songs:
        info = sf.info(str(path))
        music = audio.extract_music(path)
        assert np.isfinite(music.features).all(), path.name
        assert music.features.shape == (round(info.frames / info.samplerate * 30), 36), path.name
        assert music.n_frames == audio.frames_for_duration(info.frames, info.samplerate)
        assert abs(music.duration - info.duration) < 1e-3
        assert 60.0 <= music.tempo <= 200.0, (path.name, music.tempo)
        # beats cover the song at about the tempo (a beat tracker may halve or double it locally)
        expected = music.duration * music.tempo / 60.0
        assert 0.6 * expected <= len(music.beat_times) <= 1.1 * expected, (path.name, len(music.beat_times), expected)
        assert np.all(np.diff(music.beat_times) > 0)
        assert music.features[:, audio.BEAT].sum() == len(music.beat_times)
        assert np.all(music.features[:, audio.CHROMA] >= 0) and np.all(music.features[:, audio.CHROMA] <= 1 + 1e-6)


def test_synth_is_deterministic_and_writes_atomic_wavs(tmp_path):
    assert np.array_equal(synth.drum_loop(100, 2.0, seed=3), synth.drum_loop(100, 2.0, seed=3))
    assert not np.array_equal(synth.drum_loop(100, 2.0, seed=3), synth.drum_loop(100, 2.0, seed=4))
    clicks = synth.click_track(60, 3.0, sr=1000, offset=0.5)
    assert len(clicks) == 3000 and clicks.dtype == np.float32
    onsets = np.flatnonzero((np.abs(clicks) > 0) & (np.abs(np.roll(clicks, 1)) == 0))
    assert len(onsets) == 3 and np.all(np.abs(onsets - np.array([500, 1500, 2500])) <= 1)  # sin(0) = 0 first
    song = synth.example_song(seconds=2.0, sr=8000)
    assert song.shape == (16000,) and np.abs(song).max() <= 0.9 + 1e-6
    path = synth.write_wav(tmp_path / "s.wav", song, 8000)
    back, sr = sf.read(path, dtype="float32")
    assert sr == 8000 and np.allclose(back, song, atol=1 / 32767 + 1e-6)
    with pytest.raises(ChoreoError, match="already exists"):
        synth.write_wav(path, song, 8000)
    assert not list(tmp_path.glob(".*part*"))


def test_channels_equal_librosa_on_the_whole_song(song, song_features):
    """The chunked, block-wise computation gives librosa's own numbers, computed on the whole song."""
    import librosa

    y = song * np.float32(audio.TARGET_RMS / np.sqrt(np.mean(song.astype(np.float64) ** 2)))
    kw = dict(sr=SR, hop_length=HOP_LENGTH)
    T = song_features.n_frames
    f = song_features.features
    mfcc = librosa.feature.mfcc(y=y, n_mfcc=20, n_fft=audio.N_FFT, n_mels=128, **kw)[:, :T].T
    np.testing.assert_allclose(f[:, audio.MFCC], mfcc, rtol=1e-4, atol=1e-2)
    chroma = librosa.feature.chroma_cqt(y=y, **kw)[:, :T].T  # defaults: C1, 7 octaves, 36 bins, tuning estimated
    np.testing.assert_allclose(f[:, audio.CHROMA], chroma, atol=1e-4)
    onset = librosa.onset.onset_strength(y=y, n_fft=audio.N_FFT, **kw)[:T]
    np.testing.assert_allclose(f[:, audio.ONSET], onset, rtol=1e-4, atol=1e-3)
    rms = librosa.feature.rms(y=y, frame_length=audio.N_FFT, hop_length=HOP_LENGTH)[0, :T]
    np.testing.assert_allclose(f[:, audio.RMS], rms, rtol=1e-4, atol=1e-6)
    f0 = librosa.yin(y, fmin=65.4064, fmax=2093.005, frame_length=audio.N_FFT, **kw)[:T]
    np.testing.assert_allclose(f[:, audio.PITCH], librosa.hz_to_midi(f0), atol=1e-3)
    envelope = librosa.onset.onset_strength(y=y, sr=SR, hop_length=HOP_LENGTH // 2, n_fft=audio.N_FFT)
    tempo = librosa.feature.tempo(onset_envelope=envelope, sr=SR, hop_length=HOP_LENGTH // 2)[0]
    assert song_features.tempo == pytest.approx(tempo)


def test_block_wise_helpers_equal_librosa(monkeypatch):
    import librosa

    monkeypatch.setattr(audio.features, "_COLUMN_BLOCK", 37)  # many small blocks
    rng = np.random.default_rng(0)
    log_mel = rng.normal(size=(128, 1000)).astype(np.float32)
    for hop in (256, 512):
        expected = librosa.onset.onset_strength(S=log_mel, sr=SR, hop_length=hop, n_fft=audio.N_FFT)
        np.testing.assert_allclose(audio.features._onset_strength(log_mel, hop), expected, rtol=1e-5, atol=1e-6)
    envelope = np.abs(rng.normal(size=3000)).astype(np.float32)
    mean = audio.features._mean_tempogram(envelope, 60, 480)
    expected = librosa.feature.tempogram(onset_envelope=envelope, sr=SR, hop_length=256, win_length=480).mean(axis=1)
    np.testing.assert_allclose(mean, expected, rtol=1e-5, atol=1e-7)


# ------------------------------------------------------------------------- the cached beat tracker


def test_beat_tracker_copy_equals_librosa():
    """choreo.audio.beats is librosa's tracker with numba's disk cache: the same beats, bit for bit, for
    float32 and float64 envelopes, sparse and dense onsets, trailing silence, several frame rates."""
    import librosa

    from choreo.audio.beats import beat_track

    rng = np.random.default_rng(0)
    for trial in range(40):
        n = int(rng.integers(50, 6000))
        envelope = np.abs(rng.normal(size=n)).astype(np.float32 if trial % 2 else np.float64)
        envelope[rng.random(n) < rng.uniform(0.2, 0.98)] = 0
        if trial % 5 == 0:
            envelope[-int(rng.integers(1, n)) :] = 0
        bpm = float(rng.uniform(40, 240))
        hop = int(rng.choice([256, 367, 512, 735]))
        expected = librosa.beat.beat_track(onset_envelope=envelope, sr=SR, hop_length=hop, bpm=bpm, units="frames")[1]
        np.testing.assert_array_equal(beat_track(envelope, SR / hop, bpm), expected)
    assert len(beat_track(np.zeros(100, np.float32), 60.0, 120.0)) == 0


def _configure_in_fresh_process(env: dict, tmp_path: Path) -> dict:
    """Run numba_cache.configure() in a fresh interpreter with ``env``, then a cached numba function ->
    what configure returned, the NUMBA_CACHE_DIR numba then sees, and whether the function ran."""
    import json
    import os
    import sys

    (tmp_path / "kernel.py").write_text("import numba\n@numba.njit(cache=True)\ndef twice(x):\n    return 2 * x\n")
    code = (
        "import json, os, sys\n"
        "from choreo.audio.numba_cache import configure\n"
        "got = configure()\n"
        f"sys.path.insert(0, {str(tmp_path)!r})\n"
        "import numba, kernel\n"
        "print(json.dumps({'got': str(got) if got else None, 'env': os.environ.get('NUMBA_CACHE_DIR'),"
        " 'numba': numba.config.CACHE_DIR, 'ok': kernel.twice(21) == 42}))\n"
    )
    base = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    result = subprocess.run([sys.executable, "-c", code], env={**base, **env}, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_numba_cache_goes_to_the_user_cache_dir(tmp_path):
    out = _configure_in_fresh_process({"XDG_CACHE_HOME": str(tmp_path / "cache")}, tmp_path)
    folder = tmp_path / "cache" / "choreo" / "numba"
    assert out == {"got": str(folder), "env": str(folder), "numba": str(folder), "ok": True}
    assert folder.is_dir() and (folder.stat().st_mode & 0o777) == 0o700
    assert list(folder.rglob("kernel.twice-*.nbi"))  # numba wrote its cache there


def test_numba_cache_dir_unusable_falls_back_to_numba_defaults(tmp_path):
    """A cache dir that cannot be created (here under a regular file, which fails even for root) leaves
    numba alone: no NUMBA_CACHE_DIR, and cached numba functions still work."""
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("x")
    out = _configure_in_fresh_process({"XDG_CACHE_HOME": str(blocker)}, tmp_path)
    assert out["got"] is None and out["env"] is None and out["numba"] == "" and out["ok"]


def test_numba_cache_dir_given_by_the_user_is_kept(tmp_path):
    out = _configure_in_fresh_process({"NUMBA_CACHE_DIR": str(tmp_path / "mine"), "XDG_CACHE_HOME": str(tmp_path / "x")}, tmp_path)
    assert out["got"] == out["env"] == out["numba"] == str(tmp_path / "mine") and out["ok"]
    assert not (tmp_path / "x").exists()


# ------------------------------------------------------------------------ the second process (MusicReader)


def _features_equal(a: MusicFeatures, b: MusicFeatures) -> bool:
    return (np.array_equal(a.features, b.features) and np.array_equal(a.beat_times, b.beat_times)
            and a.tempo == b.tempo and a.source == b.source and a.source_sha256 == b.source_sha256)  # fmt: skip


def test_music_reader_gives_what_reading_here_gives(tmp_path):
    """Songs read ahead in the helper process come back identical, with their progress, in the order asked;
    a song queued but never asked for (skipped) is dropped; a song never queued is read here."""
    from choreo.api import load_music
    from choreo.audio.reader import MusicReader

    songs = []
    for k, bpm in enumerate((100, 128, 90)):
        songs.append(synth.write_wav(tmp_path / f"s{k}.wav", synth.example_song(seconds=6.0, bpm=bpm, sr=22050, seed=k), 22050))
    here = [load_music(s) for s in songs]
    with MusicReader(load_music, enabled=True) as reader:
        assert reader.running
        seen = []
        reader.ahead(songs[0])
        reader.ahead(songs[1])
        first = reader.read(songs[0], progress=lambda d, t: seen.append((d, t)))
        assert _features_equal(first, here[0]) and seen and seen[-1] == (len(here[0].features),) * 2
        assert _features_equal(reader.read(songs[2]), here[2])  # never queued: read in this process
        reader.ahead(songs[2])
        assert _features_equal(reader.read(songs[2]), here[2])  # songs[1] was queued, never asked for: dropped
        proc = reader._proc
    assert not reader.running
    with pytest.raises(ValueError, match="closed"):  # the helper was ended, reaped and closed
        proc.is_alive()


def test_music_reader_passes_errors_on_and_survives_its_helper_dying(tmp_path):
    from choreo.api import load_music
    from choreo.audio.reader import MusicReader

    fake = tmp_path / "fake.mp3"
    fake.write_bytes(b"ID3 but not really" * 50)
    good = synth.write_wav(tmp_path / "good.wav", synth.example_song(seconds=4.0, sr=22050), 22050)
    with pytest.raises(AudioError) as here:
        load_music(fake)
    with MusicReader(load_music, enabled=True) as reader:
        reader.ahead(fake)
        with pytest.raises(AudioError) as there:
            reader.read(fake)
        assert str(there.value) == str(here.value)
        reader.ahead(good)
        reader._proc.kill()  # the helper dies (OOM killer, a stray kill): the song is read here instead
        assert _features_equal(reader.read(good), load_music(good))
        assert not reader.running
    with MusicReader(load_music, enabled=False) as reader:  # one core, or no fork: everything here
        reader.ahead(good)
        assert not reader.running and _features_equal(reader.read(good), load_music(good))


# ------------------------------------------------------------------------------- rhythm first, harmony later


def test_features_without_harmony_are_the_rhythm_channels_and_harmony_completes_them(monkeypatch, song, song_features):
    """harmony=False leaves chroma and pitch at 0 and every other channel as it is; add_harmony then gives
    the one-pass features bit for bit (also over several chunks); such features are not saved."""
    from choreo.audio.features import CHROMA, PITCH

    rhythm = audio.music_features(song, SR, harmony=False)
    assert not rhythm.harmony and song_features.harmony
    rest = np.ones(audio.NUM_FEATURES, bool)
    rest[CHROMA], rest[PITCH] = False, False
    assert np.array_equal(rhythm.features[:, rest], song_features.features[:, rest])
    assert not rhythm.features[:, ~rest].any() and song_features.features[:, CHROMA].any()
    assert np.array_equal(rhythm.beat_times, song_features.beat_times) and rhythm.tempo == song_features.tempo
    full = audio.add_harmony(rhythm, song, SR)
    assert full.harmony and np.array_equal(full.features, song_features.features)
    monkeypatch.setattr(audio.features, "CHUNK_SECONDS", 3.0)
    calls = []
    chunked = audio.add_harmony(audio.music_features(song, SR, harmony=False, progress=lambda d, t: calls.append((d, t))), song, SR)
    assert calls == [(90, 240), (180, 240), (240, 240)]  # without harmony the rhythm pass reports
    assert np.array_equal(chunked.features, audio.music_features(song, SR).features)
    with pytest.raises(AudioError, match="without harmony"):
        rhythm.save("x.music.npz")
    with pytest.raises(AudioError, match="not the same song"):
        audio.add_harmony(rhythm, song[: len(song) // 2], SR)


def test_the_motion_graph_reads_no_harmony_and_dances_the_same(tmp_path):
    """The default (motion-graph) model does not read chroma or pitch: its dance from the rhythm channels
    alone is the dance from all 36, bit for bit. A model that reads them refuses rhythm-only music."""
    import choreo
    from choreo.api import add_harmony, load_music
    from choreo.audio.reader import MusicReader
    from choreo.errors import ModelError
    from choreo.generators.base import uses_harmony

    path = synth.write_wav(tmp_path / "song.wav", synth.example_song(seconds=10.0, bpm=110, sr=22050, seed=4), 22050)
    graph = choreo.load_model("default")
    assert not uses_harmony(graph)
    full, rhythm = load_music(path), load_music(path, harmony=False)
    a = choreo.generate(path, "locking", model=graph, seed=3, music=full)
    b = choreo.generate(path, "locking", model=graph, seed=3, music=rhythm)
    c = choreo.generate(path, "locking", model=graph, seed=3)  # reads the song itself, without harmony
    assert np.array_equal(a.poses, b.poses) and np.array_equal(a.poses, c.poses)
    gendance = choreo.load_model("gendance-v2")
    assert uses_harmony(gendance) and gendance.uses_harmony is True and graph.uses_harmony is False
    from choreo.generators.base import FAMILIES

    assert all(isinstance(family.uses_harmony, bool) for family in FAMILIES.values())  # every family says
    with pytest.raises(ModelError, match="without harmony"):
        choreo.generate(path, "locking", model=gendance, seed=3, music=rhythm)
    assert np.array_equal(add_harmony(rhythm).features, full.features)
    with MusicReader(load_music, add_harmony, enabled=True) as reader:  # queued before the model was known
        reader.ahead(path, harmony=False)
        assert np.array_equal(reader.read(path, harmony=True).features, full.features)
        reader.ahead(path, harmony=False)
        assert not reader.read(path, harmony=False).harmony


def test_first_run_note_until_a_song_was_read(tmp_path, monkeypatch):
    """`generate` and `extract` say once that numba compiles librosa's kernels (the ~20 s of a first run);
    after a song was read they say nothing. Another librosa install (another environment) is cold again."""
    from typer.testing import CliRunner

    from choreo.audio import numba_cache
    from choreo.cli import app

    marker = tmp_path / "cache" / "choreo-warm-test"
    marker.parent.mkdir()
    monkeypatch.setattr(numba_cache, "_warm_marker", lambda: marker)
    assert not numba_cache.is_warm() and "compiles librosa's numba kernels" in numba_cache.first_run_note()
    song = synth.write_wav(tmp_path / "song.wav", synth.example_song(seconds=3.0, sr=22050), 22050)
    runner = CliRunner()
    first = runner.invoke(app, ["extract", str(song), "-o", str(tmp_path / "a")])
    assert first.exit_code == 0, first.output
    assert "first run compiles" in first.output and marker.exists() and numba_cache.first_run_note() is None
    again = runner.invoke(app, ["generate", str(song), "--style", "locking", "--seed", "1", "-o", str(tmp_path / "b")])
    assert again.exit_code == 0 and "first run" not in again.output
    marker.unlink()
    quiet = runner.invoke(app, ["generate", str(song), "--style", "locking", "--seed", "1", "-q", "-o", str(tmp_path / "c")])
    assert quiet.exit_code == 0 and marker.exists()  # -q: no note, but it is recorded
    dance = tmp_path / "c" / "song.locking.npy"
    assert quiet.output.splitlines() == [str(dance), str(dance.with_suffix(".json"))]  # only the paths written
    monkeypatch.undo()
    real = numba_cache._warm_marker()  # the real marker is keyed by where librosa lives
    import importlib.util

    monkeypatch.setattr(importlib.util, "find_spec", lambda name: type("Spec", (), {"origin": "/elsewhere/librosa/__init__.py"})())
    assert numba_cache._warm_marker() != real


def test_beat_kernels_precompile_for_the_types_beat_track_uses():
    """precompile() (run by a first `generate` beside the helper's librosa import) must compile exactly
    the signatures a real beat_track call needs, else the helper would compile them again."""
    from choreo.audio import beats

    kernels = [beats._local_score, beats._track_dp, beats._last_beat_selector, beats._dp_backtrack, beats._trim_beats]
    beats.precompile()
    before = [list(k.signatures) for k in kernels]
    envelope = np.abs(np.random.default_rng(0).normal(size=600)).astype(np.float32)
    assert len(beats.beat_track(envelope, 60.0, 120.0)) > 0
    assert [list(k.signatures) for k in kernels] == before and all(len(s) == 1 for s in before)


def test_music_reader_harmony_after_a_long_song_queued_behind_it_does_not_hang(tmp_path):
    """The order `generate --model gendance-v2 a.wav b.wav` used: the first song read before the model is
    known (harmony None), the next one queued, then the first asked for with harmony. With songs over
    ~50 s both pipe buffers filled and both processes waited on each other; every request is small now."""
    import signal

    from choreo.api import add_harmony, load_music
    from choreo.audio.reader import MusicReader

    songs = [synth.write_wav(tmp_path / f"long{k}.wav", synth.example_song(seconds=75.0, bpm=100 + 20 * k, sr=22050, seed=k), 22050)
             for k in range(2)]  # fmt: skip

    def hung(signum, frame):
        raise TimeoutError("the music reader hung")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(120)
    try:
        with MusicReader(load_music, add_harmony, enabled=True) as reader:
            reader.ahead(songs[0], harmony=None)
            reader.ahead(songs[1], harmony=True)
            time.sleep(4)  # the helper has sent the first result and is busy with (or sending) the second
            first = reader.read(songs[0], harmony=True)
            second = reader.read(songs[1], harmony=True)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert first.harmony and second.harmony
    assert np.array_equal(first.features, load_music(songs[0]).features)


def test_the_helper_ends_when_the_main_process_is_killed(tmp_path):
    """kill -9 of the main process (no cleanup runs): the helper sees its pipe close and ends by itself."""
    import os
    import signal
    import sys

    song = synth.write_wav(tmp_path / "song.wav", synth.example_song(seconds=20.0, sr=22050), 22050)
    script = (
        "import sys, time\n"
        "from choreo.api import load_music\n"
        "from choreo.audio.reader import MusicReader\n"
        "reader = MusicReader(load_music, enabled=True)\n"
        "print(reader._proc.pid, flush=True)\n"
        f"reader.ahead({str(song)!r})\n"
        "time.sleep(60)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, env=env)
    helper = int(proc.stdout.readline())
    time.sleep(1.0)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 30
    while Path(f"/proc/{helper}").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
        try:  # reap it if it became our zombie (it is re-parented to init, normally)
            os.waitpid(helper, os.WNOHANG)
        except ChildProcessError:
            pass
        status = Path(f"/proc/{helper}/status")
        if status.exists() and "zombie" in status.read_text():
            break
    gone = not Path(f"/proc/{helper}").exists() or "zombie" in Path(f"/proc/{helper}/status").read_text()
    if not gone:
        os.kill(helper, signal.SIGKILL)
    assert gone, "the helper outlived the main process"
