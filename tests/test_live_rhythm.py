"""The online rhythm of `choreo live` on click tracks and drum loops with a known tempo, and on a real song.

Measured with this tracker (so the bounds below have a margin, and can fail): it locks 2.5 s into a click
track at 90-150 BPM with the tempo within 0.02 %, declares beats within 50 ms of the clicks (a frame's
end: 33 ms of resolution) and predicts the next ones within 22 ms; on a drum loop that changes from 100
to 128 BPM it holds the new tempo, locked, 14.8 s after the change (slow: the autocorrelation is averaged
over 15 s, which dances steady songs better; 4 s re-locks in 7.8 s but halves the BAS gain); in 3 s of silence it declares no beat
after two predicted ones and re-locks 1.3 s after the clicks return."""

from __future__ import annotations

import numpy as np
import pytest

from choreo.live.rhythm import OnlineRhythm
from choreo.synth import click_track, drum_loop

SR = 22050


def _run(audio, block=700, sr=SR):
    rhythm = OnlineRhythm(sr, 30)
    frames = []
    for i in range(0, len(audio), block):
        frames += rhythm.push(audio[i : i + block])
    return rhythm, frames


@pytest.mark.parametrize("bpm", [90.0, 120.0, 150.0])
def test_a_click_track_locks_on_its_tempo_and_its_clicks(bpm):
    offset = 0.25
    rhythm, frames = _run(click_track(bpm, 16.0, SR, offset=offset).astype(np.float32))
    clicks = offset + 60.0 / bpm * np.arange(60)
    lock = next(f for f in frames if f.locked)
    assert lock.time <= 4.0
    assert abs(frames[-1].tempo - bpm) / bpm < 0.02
    beats = np.array([f.time for f in frames if f.beat])
    assert len(beats) >= 0.8 * (16.0 - lock.time) * bpm / 60
    assert np.abs(beats[:, None] - clicks[None]).min(1).max() <= 0.06
    predicted = np.array([f.next_beat for f in frames if f.locked])
    assert np.percentile(np.abs(predicted[:, None] - clicks[None]).min(1), 95) <= 0.04
    ahead = rhythm.predict_beats(frames[-1].time, 3)
    assert np.all(np.diff(ahead) > 0) and np.abs(ahead[:, None] - clicks[None]).min(1).max() <= 0.04


def test_a_tempo_change_is_followed():
    audio = np.concatenate([drum_loop(100.0, 15.0, SR, seed=1), drum_loop(128.0, 15.0, SR, seed=2)]).astype(np.float32)
    _, frames = _run(audio)
    t = np.array([f.time for f in frames])
    tempo = np.array([f.tempo for f in frames])
    locked = np.array([f.locked for f in frames])
    assert abs(np.median(tempo[(t > 8) & (t < 15)]) - 100.0) < 2.0
    following = (t > 15) & locked & (np.abs(tempo - 128.0) / 128.0 < 0.03)
    assert following.any() and t[following][0] - 15.0 <= 18.0
    assert following[t > 15.0 + 16.0].all()  # and it stays there


def test_frames_do_not_depend_on_the_blocks_or_on_the_future():
    audio = drum_loop(112.0, 8.0, SR, seed=3).astype(np.float32)
    _, a = _run(audio, block=512)
    _, b = _run(audio, block=1)
    rng = np.random.default_rng(0)
    rhythm, c = OnlineRhythm(SR, 30), []
    i = 0
    while i < len(audio):
        n = int(rng.integers(1, 5000))
        c += rhythm.push(audio[i : i + n])
        i += n
    assert len(a) == len(b) == len(c) == 240 and a == b == c
    # the same first 5 s, two different futures: identical frames for the first 5 s
    _, d = _run(np.concatenate([audio[: 5 * SR], np.zeros(3 * SR, np.float32)]))
    assert d[:150] == a[:150] and d[150:] != a[150:]


def test_a_break_declares_no_beat_and_relocks():
    audio = np.concatenate([click_track(110.0, 10.0, SR, offset=0.3), np.zeros(3 * SR), click_track(110.0, 10.0, SR, offset=0.3)])
    _, frames = _run(audio.astype(np.float32))
    beats = np.array([f.time for f in frames if f.beat])
    assert not ((beats > 9.6 + 2 * 60 / 110 + 0.05) & (beats < 13.0)).any()  # the last click is at 9.57 s: two predicted beats at most
    assert not any(f.locked for f in frames if 11.5 < f.time < 13.0)
    relock = next(f.time for f in frames if f.time > 13.0 and f.locked)
    assert relock - 13.0 <= 3.0


def test_other_rates_and_bad_blocks():
    _, frames = _run(click_track(120.0, 6.0, 16000, offset=0.25).astype(np.float32), block=333, sr=16000)
    assert len(frames) == 180 and abs(frames[-1].tempo - 120.0) < 2.4  # 16000 / 30 is no whole number of samples
    rhythm = OnlineRhythm(SR, 30)
    assert rhythm.push(np.zeros(0, np.float32)) == []


@pytest.mark.shared
def test_a_real_song_against_the_offline_beats(shared_data):
    """vibe-ace (jazz, 61 s): the declared beats after the first 5 s against the offline tracker's (F at +-70 ms;
    measured 0.91)."""
    from choreo.audio import extract_music, load_audio

    song = shared_data / "music" / "vibe-ace.ogg"
    reference = np.asarray(extract_music(song, harmony=False).beat_times)
    _, frames = _run(load_audio(song, SR), block=512)
    beats = np.array([f.time for f in frames if f.beat])
    beats, reference = beats[beats > 5], reference[reference > 5]
    used = np.zeros(len(reference), bool)
    hits = 0
    for b in beats:
        d = np.where(used, np.inf, np.abs(reference - b))
        j = int(np.argmin(d))
        if d[j] <= 0.07:
            used[j], hits = True, hits + 1
    precision, recall = hits / len(beats), hits / len(reference)
    assert 2 * precision * recall / (precision + recall) >= 0.8
