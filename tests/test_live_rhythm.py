"""The online rhythm tracker (choreo.live.rhythm) on click tracks and drum loops of known tempo, and on real songs.

Measured with this tracker (the bounds below keep a margin, and can fail): on click tracks at 90-150 BPM,
at 16-44.1 kHz, it locks 2.5 s in, the tempo within 0.02 %, declared and predicted beats 19-22 ms after the
click attacks (the offline tracker's envelope puts them 16.7 ms after); a drum loop going from 100 to
128 BPM is locked on the new tempo 4.3 s after the change; 2 s of silence lose the lock 0.6-0.8 s in
(two beats) and it re-locks 2.4 s after the music returns; F-measure against the offline beats after 5 s:
1.00 on choice-drum-bass, 0.92 on vibe-ace.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from choreo.metrics.rhythm import beat_f_measure
import pytest

from choreo.live.rhythm import OnlineRhythm, RhythmFrame
from choreo.synth import click_track, drum_loop, example_song

SR = 22050


def _run(audio, sr=SR, blocks=737):
    """Frames and tracker for ``audio`` pushed in blocks: an int (that size) or a list of sizes (cycled)."""
    rhythm, frames, i, k = OnlineRhythm(sr), [], 0, 0
    sizes = [blocks] if isinstance(blocks, int) else list(blocks)
    while i < len(audio):
        n = int(sizes[k % len(sizes)])
        frames += rhythm.push(audio[i : i + n])
        i, k = i + n, k + 1
    return rhythm, frames


def _rows(frames):
    return np.array([dataclasses.astuple(f) for f in frames], dtype=np.float64)


def _nearest(times, grid):
    """Per time, the signed distance to the nearest grid time."""
    times, grid = np.asarray(times, dtype=np.float64), np.asarray(grid, dtype=np.float64)
    d = times[:, None] - grid[None, :]
    return d[np.arange(len(times)), np.abs(d).argmin(axis=1)]


f_measure = beat_f_measure  # mir_eval's beat F-measure (choreo.metrics.rhythm)


@pytest.mark.parametrize(("bpm", "sr", "block"), [(90.0, SR, 737), (120.0, SR, 737), (150.0, SR, 737), (120.0, 16000, 1001)])
def test_a_click_track_locks_on_its_tempo_and_its_clicks(bpm, sr, block):
    offset, seconds = 0.25, 16.0
    rhythm, frames = _run(click_track(bpm, seconds, sr, offset=offset), sr, block)
    clicks = offset + 60.0 / bpm * np.arange(int(seconds * bpm / 60.0) + 3)
    assert len(frames) == int(seconds * 30)
    assert all(isinstance(f, RhythmFrame) for f in frames)
    lock = next(f for f in frames if f.locked).time
    assert lock <= 3.5
    assert all(f.locked for f in frames if f.time > lock)  # it stays locked
    assert abs(frames[-1].tempo - bpm) / bpm < 0.02 and abs(frames[-1].period - 60.0 / bpm) < 0.01
    beats = rhythm.beats
    assert sum(f.beat for f in frames) == len(beats)
    assert np.abs(_nearest(beats, clicks)).max() <= 0.04
    after_lock = clicks[(clicks > lock + 0.1) & (clicks < seconds - 0.1)]
    assert np.abs(_nearest(after_lock, beats)).max() <= 0.04  # no click is missed after the lock
    for f in frames:
        assert f.beat == bool(np.any((beats > f.time - 1 / 30) & (beats <= f.time)))
    predicted = np.array([f.next_beat for f in frames if f.locked])
    assert np.all(np.isfinite(predicted)) and np.abs(_nearest(predicted, clicks)).max() <= 0.04
    assert np.all(np.isnan([f.next_beat for f in frames if not f.locked]))
    now = frames[-1].time
    ahead = rhythm.predict_beats(now, 2)
    upcoming = clicks[clicks > now + 0.04][:2]
    assert np.abs(ahead - upcoming).max() <= 0.04


def test_the_next_beats_after_a_beat_are_the_two_that_follow_it():
    rhythm, frames = _run(click_track(120.0, 10.0, SR))
    beat = rhythm.beats[-1]  # declared in the last frame or the ones before
    np.testing.assert_allclose(rhythm.predict_beats(beat, 2), beat + np.array([0.5, 1.0]), atol=0.01)
    # predictions are of beats not declared yet, even after an older time
    np.testing.assert_allclose(rhythm.predict_beats(beat - 2.0, 2), beat + np.array([0.5, 1.0]), atol=0.01)
    assert len(OnlineRhythm(SR).predict_beats(0.0, 2)) == 0  # no tempo yet: nothing to predict


def test_a_tempo_change_is_followed_within_6_s():
    change, new = 15.0, 128.0
    audio = np.concatenate([drum_loop(100.0, change, SR, seed=1), drum_loop(new, 15.0, SR, seed=2)])
    rhythm, frames = _run(audio, blocks=1000)
    before = [f for f in frames if 10.0 < f.time < change]
    assert all(f.locked and abs(f.tempo / 100.0 - 1) < 0.02 for f in before)
    wrong = [f.time for f in frames if f.time > change and not (f.locked and abs(f.tempo / new - 1) < 0.02)]
    relock = wrong[-1] + 1 / 30 - change
    assert relock <= 6.0  # measured 4.3 s: locked on 128 BPM from then to the end
    grid = change + 60.0 / new * np.arange(40)
    later = rhythm.beats[rhythm.beats > change + relock]
    assert len(later) >= 15 and np.abs(_nearest(later, grid)).max() <= 0.04


def test_a_break_loses_the_lock_and_it_locks_again_after():
    audio = click_track(120.0, 20.0, SR)
    audio[8 * SR : 10 * SR] = 0.0  # the clicks at 8.0 .. 9.5 s are gone
    rhythm, frames = _run(audio)
    assert all(f.locked for f in frames if 4.0 < f.time < 8.0)
    lost = next(f.time for f in frames if f.time > 8.0 and not f.locked)
    assert lost - 8.0 <= 1.0  # within two beats of silence
    assert all(not f.locked and not f.beat for f in frames if lost <= f.time < 10.0)
    beats = rhythm.beats
    assert len(beats[(beats > 8.05) & (beats < 10.0)]) <= 2  # at most the two beats before it is sure
    back = next(f.time for f in frames if f.time > 10.0 and f.locked)
    assert back - 10.0 <= 3.5  # measured 2.4 s
    assert np.abs(_nearest(beats[beats > back], np.arange(0.0, 20.0, 0.5))).max() <= 0.04


def test_frames_are_identical_whatever_the_block_sizes():
    audio = example_song(9.0, 112.0, 16000)  # 16000 / 60 is no integer: the fractional hop
    reference_rhythm, reference = _run(audio, 16000, 16000)
    random_sizes = np.random.default_rng(0).integers(1, 4000, size=200)
    for blocks in (512, random_sizes, [1, 7, 2000, 3]):
        rhythm, frames = _run(audio, 16000, blocks)
        assert np.array_equal(_rows(frames), _rows(reference), equal_nan=True)
        assert np.array_equal(rhythm.beats, reference_rhythm.beats)
    assert len(reference) == 270 and reference_rhythm.beats.size > 5
    one_by_one = OnlineRhythm(16000)
    frames = [f for x in audio[:32000] for f in one_by_one.push(x[None])]  # sample by sample, 2 s
    assert np.array_equal(_rows(frames), _rows(reference[:60]), equal_nan=True)


def test_a_frame_depends_on_no_later_sample():
    a = drum_loop(110.0, 7.0, SR, seed=3)  # 7 s: frames 0..209 cover it exactly
    _, with_silence = _run(np.concatenate([a, np.zeros(3 * SR, np.float32)]))
    _, with_clicks = _run(np.concatenate([a, click_track(150.0, 3.0, SR)]))
    assert np.array_equal(_rows(with_silence[:210]), _rows(with_clicks[:210]), equal_nan=True)
    assert not np.array_equal(_rows(with_silence[210:]), _rows(with_clicks[210:]), equal_nan=True)
    assert with_silence[209].time == pytest.approx(7.0)


def test_bad_arguments_are_refused():
    for args in ((22050.5,), (22050, 0), (22050, 30, 120.0, 100.0)):
        with pytest.raises(ValueError):
            OnlineRhythm(*args)


@pytest.mark.shared
@pytest.mark.parametrize(("song", "bound"), [("choice-drum-bass", 0.9), ("vibe-ace", 0.85)])
def test_a_real_song_matches_the_offline_beats(shared_data, song, bound):
    from choreo.audio import extract_music, load_audio

    path = shared_data / "music" / f"{song}.ogg"
    if not path.exists():
        pytest.skip(f"{path} is absent")
    offline = extract_music(path, harmony=False).beat_times
    rhythm, _ = _run(load_audio(path, SR), blocks=1024)
    beats = rhythm.beats
    assert f_measure(beats[beats > 5.0], offline[offline > 5.0]) >= bound  # measured 1.00 and 0.92
