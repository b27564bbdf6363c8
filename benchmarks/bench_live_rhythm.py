"""The online rhythm tracker (choreo.live.rhythm) against the offline beats of the same songs: a table.

    python benchmarks/bench_live_rhythm.py [--data ../shared/data] [--quick]

Per song: the offline beats are ``choreo.audio.music_features`` on the whole song (the beats the offline
generator dances to); the tracker hears the song as a stream from its start (22050 Hz, blocks of 1024
samples). Columns: F = beat F-measure (+-70 ms, each offline beat matched at most once) of the declared
beats against the offline ones after the first 5 s; F 2x/.5x = the best F against the offline beats, their
double (midpoints added) or either half (the metrical level allowed to differ); pred F = F of the beats
predicted at each declared beat for the one after it (what the dance planner uses); lock = the first locked
frame (s from the stream's start); locked = the share of frames locked after 5 s; tempo = the median tempo
while locked against the offline tempo; evidence = whether the offline tempo is a peak of the offline
tracker's mean tempogram ("prior": the tempogram is flat there and its log-normal prior around 120 BPM chose
it, so the offline beats follow no periodicity of the music); ms/frame = the tracker's time per frame.
Two bounds, not the tracker: stream F = the offline tracker run on the stream alone (the first minute, the
held-out piece) against the same reference (what the stream itself says of the whole song's beats; the whole
songs are their own reference); DP F = the offline tracker's dynamic programme run causally on the stream's
offline envelope, with the reference's tempo and the envelope's whole-stream deviation (both unknown to a
causal tracker), its phase from the back-link of the best cumulative score of the last period, the beats
projected from it (what following the offline tracker's forward pass live reaches even given those two; its
local score looks about 4 envelope frames ahead).

Songs: ``music/*.ogg`` and the soundtracks of ``video/*.mp4`` (whole); the songs of the coach pack
(``coach-v1/*/*.mp3``: the first 60 s of each, against the whole song's offline beats); the held-out music
(the last 20 % of every clip with audio, as the evaluation holds it out: heard as a stream starting there);
synthetic songs (choreo.synth) against their offline beats and their true beat grid; and tracks that
change tempo halfway, with the time from the change to a lasting lock on the new tempo (+-2 %).
``--quick`` takes every 4th coach song and held-out clip (about a minute in all).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from choreo.metrics.rhythm import beat_f_measure

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from choreo import synth  # noqa: E402
from choreo.audio import load_audio, music_features  # noqa: E402
from choreo.live.rhythm import OnlineRhythm  # noqa: E402

SR, BLOCK, SKIP = 22050, 1024, 5.0
COACH_SECONDS = 60.0


f_measure = beat_f_measure  # mir_eval's beat F-measure (choreo.metrics.rhythm)


def metrical_f(estimated, reference) -> float:
    """The best F against the reference, its double (midpoints added) and either of its halves."""
    reference = np.sort(np.asarray(reference))
    double = np.sort(np.concatenate([reference, (reference[1:] + reference[:-1]) / 2]))
    return max(f_measure(estimated, r) for r in (reference, double, reference[::2], reference[1::2]))


def track(audio: np.ndarray) -> dict:
    """Stream ``audio`` through a tracker; its frames, beats, next-beat predictions and timing."""
    rhythm, frames = OnlineRhythm(SR), []
    start = time.perf_counter()
    for i in range(0, len(audio), BLOCK):
        frames += rhythm.push(audio[i : i + BLOCK])
    seconds = time.perf_counter() - start
    return {"frames": frames, "beats": rhythm.beats, "predicted": np.array([f.next_beat for f in frames if f.beat]),
            "ms_per_frame": 1000.0 * seconds / max(1, len(frames))}  # fmt: skip


def causal_dp(envelope: np.ndarray, rate: float, tempo: float) -> np.ndarray:
    """Beats (s) of the offline dynamic programme run causally (see the module doc: DP F)."""
    from choreo.audio import beats as dp

    period, n = int(round(rate * 60.0 / tempo)), len(envelope)
    if period < 2 or n <= period or not np.any(envelope):
        return np.zeros(0)
    x = np.asarray(envelope, dtype=np.float64)
    x = x / (x.std(ddof=1) + np.finfo(np.float64).tiny)
    local, link, cum = np.empty(n), np.empty(n, dtype=np.int32), np.empty(n)
    dp._local_score(x, np.array([float(period)]), local)
    dp._track_dp(local, np.array([float(period)]), dp._TIGHTNESS32, link, cum)
    beats: list[int] = []
    for j in range(period, n):  # at frame j: the newest best beat of the last period, and its back-link
        tail = j - period + 1 + int(np.argmax(cum[j - period + 1 : j + 1]))
        anchor = int(link[tail]) if link[tail] >= 0 else tail
        if j > anchor and (j - anchor) % period == 0 and (not beats or j - beats[-1] > period // 2):
            beats.append(j)
    return np.asarray(beats, dtype=np.float64) / rate


def score(name: str, run: dict, reference: np.ndarray, offline_tempo: float, end: float, evidence=True,
          stream: tuple | None = None) -> dict:
    """The table row of one song: ``reference`` (s, stream time) is scored between SKIP and ``end``;
    ``stream``: the offline beats, envelope and its rate of the stream alone (for the bounds)."""
    frames, beats, predicted = run["frames"], run["beats"], run["predicted"]
    keep = lambda t: t[(t > SKIP) & (t < end)]  # noqa: E731
    ref = keep(reference)
    bounds = {"stream_F": float("nan"), "dp_F": float("nan")}
    if stream is not None:
        own, envelope, rate = stream
        bounds = {"stream_F": f_measure(keep(own), ref),
                  "dp_F": f_measure(keep(causal_dp(envelope, rate, offline_tempo)), ref) if offline_tempo > 0 else 0.0}
    locked = [f for f in frames if f.locked and f.time > SKIP]
    lock = next((f.time for f in frames if f.locked), float("nan"))
    return {
        "song": name, "seconds": round(end, 1),
        "F": f_measure(keep(beats), ref), "F_metrical": metrical_f(keep(beats), ref),
        "pred_F": f_measure(keep(predicted), ref), "lock_s": lock,
        "locked": len(locked) / max(1, sum(f.time > SKIP for f in frames)),
        "tempo": float(np.median([f.tempo for f in locked])) if locked else 0.0, "offline_tempo": offline_tempo,
        "ms_per_frame": run["ms_per_frame"], "evidence": evidence, **bounds,
    }  # fmt: skip


def offline(audio: np.ndarray) -> tuple[np.ndarray, float, bool, tuple]:
    """The offline beats and tempo, whether that tempo has evidence: a peak of the offline tracker's mean
    tempogram within a lag of it (False: the tempogram is flat there and the prior chose it), and (the
    beats, the offline onset envelope, its rate) for :func:`score`'s bounds."""
    from choreo.audio import features

    captured, original = {}, features._track_beats

    def capture(envelope, frame_rate):
        captured["envelope"], captured["rate"] = envelope, frame_rate
        return original(envelope, frame_rate)

    features._track_beats = capture  # the offline tracker's own onset envelope, to read its tempogram
    try:
        music = music_features(audio, SR, harmony=False)
    finally:
        features._track_beats = original
    evidence = False
    if music.tempo > 0 and "envelope" in captured:
        import librosa

        rate, win = captured["rate"], 8 * captured["rate"]
        envelope = captured["envelope"]
        mean = librosa.feature.tempogram(onset_envelope=envelope, sr=rate, hop_length=1, win_length=win).mean(1)
        lag = int(round(60.0 * rate / music.tempo))  # a peak within a lag of it, 0.03 above its surroundings
        evidence = bool(mean[lag - 1 : lag + 2].max() - mean[max(1, lag - 4) : lag + 5].min() > 0.03)
    stream = (music.beat_times, captured.get("envelope", np.zeros(0)), captured.get("rate", 60))
    return music.beat_times, music.tempo, evidence, stream


def real_songs(data: Path, quick: bool, log) -> tuple[list, list, list]:
    recordings, coach, held = [], [], []
    files = sorted((data / "music").glob("*.ogg")) + sorted((data / "video").glob("*.mp4"))
    for path in files:
        try:
            audio = load_audio(path, SR)
        except Exception as exc:  # noqa: BLE001 - a bad file is reported, the others go on
            log(f"skipped {path.name}: {exc}")
            continue
        ref, tempo, evidence, whole = offline(audio)
        recordings.append(score(path.stem, track(audio), ref, tempo, len(audio) / SR, evidence, whole))
        log(f"{path.stem}: F {recordings[-1]['F']:.2f}")
    manifest = json.loads((data / "coach-v1" / "manifest.json").read_text())
    clips = [c for c in manifest["clips"] if c.get("audio")]
    songs = sorted({c["audio"] for c in clips})
    if quick:
        songs = songs[::4]
    for rel in songs:
        try:
            audio = load_audio(data / "coach-v1" / rel, SR)
        except Exception as exc:  # noqa: BLE001 - e.g. a truncated mp3: reported, the others go on
            log(f"skipped {rel}: {exc}")
            continue
        ref, tempo, evidence, _ = offline(audio)
        first = audio[: int(COACH_SECONDS * SR)]
        coach.append(score(Path(rel).stem, track(first), ref, tempo, len(first) / SR, evidence, offline(first)[3]))
        for clip in (c for c in clips if c["audio"] == rel):  # the held-out music: the clip's last 20 %
            start = clip["audio_offset_s"] + 0.8 * clip["seconds"]
            stop = min(len(audio) / SR, clip["audio_offset_s"] + clip["seconds"])
            if stop - start < SKIP + 3.0:
                continue
            piece = audio[int(round(start * SR)) : int(round(stop * SR))]
            alone = offline(piece)[3]
            held.append(score(clip["id"], track(piece), ref - start, tempo, len(piece) / SR, evidence, alone))
        log(f"{rel}: F {coach[-1]['F']:.2f}")
    return recordings, coach, held


def synthetic() -> list:
    rows = []
    songs = [(f"click_track {b:g}", synth.click_track(b, 30.0, SR), b) for b in (90.0, 120.0, 150.0)]
    songs += [(f"drum_loop {b:g}", synth.drum_loop(b, 30.0, SR), b) for b in (100.0, 128.0)]
    songs += [("example_song 120", synth.example_song(30.0, 120.0, SR), 120.0)]
    for name, audio, bpm in songs:
        run = track(audio)
        ref, tempo, evidence, whole = offline(audio)
        rows.append(score(name + " vs offline", run, ref, tempo, 30.0, evidence, whole))
        rows.append(score(name + " vs true grid", run, 60.0 / bpm * np.arange(int(30 * bpm / 60) + 1), bpm, 30.0))
    return rows


def tempo_changes() -> list:
    rows, half = [], 20.0
    makers = {"drum_loop": lambda b, s: synth.drum_loop(b, half, SR, seed=s),
              "click_track": lambda b, s: synth.click_track(b, half, SR),
              "example_song": lambda b, s: synth.example_song(half, b, SR, seed=s)}  # fmt: skip
    for kind, b1, b2 in [("drum_loop", 100, 128), ("click_track", 100, 128), ("drum_loop", 128, 100),
                         ("example_song", 100, 128), ("drum_loop", 90, 140)]:  # fmt: skip
        run = track(np.concatenate([makers[kind](b1, 1), makers[kind](b2, 2)]))
        frames = run["frames"]
        wrong = [f.time for f in frames if f.time > half and not (f.locked and abs(f.tempo / b2 - 1) < 0.02)]
        relock = (wrong[-1] + 1 / 30 - half) if wrong else 0.0
        grid = half + 60.0 / b2 * np.arange(int(half * b2 / 60) + 2)
        after = run["beats"][run["beats"] > half + relock]
        err = float(np.abs(after[:, None] - grid[None]).min(1).max()) if len(after) else float("nan")
        lock = next((f.time for f in frames if f.locked), float("nan"))
        rows.append({"track": f"{kind} {b1} -> {b2} BPM at {half:g} s", "lock_s": lock, "relock_s": relock,
                     "max_err_ms": 1000 * err, "F_after": f_measure(after, grid[grid > half + relock])})  # fmt: skip
    return rows


def block_latency() -> tuple[float, float, float]:
    """Per-push time (ms) with one frame per block (735 samples at 22050 Hz): mean, p95, max."""
    audio, rhythm, times = synth.example_song(60.0, 120.0, SR), OnlineRhythm(SR), []
    hop = SR // 30
    for i in range(0, len(audio) - hop, hop):
        start = time.perf_counter()
        rhythm.push(audio[i : i + hop])
        times.append(1000.0 * (time.perf_counter() - start))
    return float(np.mean(times)), float(np.percentile(times, 95)), float(np.max(times))


def table(title: str, rows: list) -> None:
    print(f"\n### {title}\n")
    print("| song | s | F | F 2x/.5x | pred F | lock (s) | locked | tempo | offline tempo | evidence | ms/frame "
          "| stream F | DP F |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['song']} | {r['seconds']:.0f} | {r['F']:.2f} | {r['F_metrical']:.2f} | {r['pred_F']:.2f} | "
              f"{r['lock_s']:.1f} | {r['locked']:.2f} | {r['tempo']:.1f} | {r['offline_tempo']:.1f} | "
              f"{'yes' if r['evidence'] else 'prior'} | {r['ms_per_frame']:.2f} | {r['stream_F']:.2f} | "
              f"{r['dp_F']:.2f} |")  # fmt: skip
    if rows:
        print(summary(rows, f"**mean of {len(rows)}**"))
        some = [r for r in rows if r["evidence"]]
        if 0 < len(some) < len(rows):
            print(summary(some, f"mean of the {len(some)} with evidence"))


def summary(rows: list, label: str) -> str:
    f = np.array([r["F"] for r in rows])
    return (f"| {label} | | **{f.mean():.2f}** | {np.mean([r['F_metrical'] for r in rows]):.2f} | "
            f"{np.mean([r['pred_F'] for r in rows]):.2f} | {np.nanmedian([r['lock_s'] for r in rows]):.1f} (median) | "
            f"{np.mean([r['locked'] for r in rows]):.2f} | F >= 0.8: {(f >= 0.8).sum()} of {len(f)} | | | "
            f"{np.mean([r['ms_per_frame'] for r in rows]):.2f} | {np.nanmean([r['stream_F'] for r in rows]):.2f} | "
            f"{np.nanmean([r['dp_F'] for r in rows]):.2f} |")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    parser.add_argument("--quick", action="store_true", help="every 4th coach song and held-out clip")
    args = parser.parse_args()
    began = time.perf_counter()
    def log(text: str) -> None:
        print(f"[{time.perf_counter() - began:6.1f} s] {text}", file=sys.stderr, flush=True)

    print("# choreo.live.rhythm against the offline beats (F at +-70 ms after the first 5 s)")
    if (args.data / "coach-v1" / "manifest.json").exists():
        recordings, coach, held = real_songs(args.data, args.quick, log)
        table("Real recordings (music/, video/ soundtracks), whole", recordings)
        table(f"Coach-pack songs, first {COACH_SECONDS:g} s" + (" (every 4th)" if args.quick else ""), coach)
        table("Held-out music (last 20 % of each clip with audio, a stream starting there)", held)
        print("\n### All real songs\n")
        print("| set | | F | F 2x/.5x | pred F | lock (s) | locked | | | | ms/frame | stream F | DP F |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for label, rows in (("whole songs and first minutes", recordings + coach), ("held-out", held)):
            print(summary(rows, label))
            print(summary([r for r in rows if r["evidence"]], label + ", offline tempo with evidence"))
    else:
        print(f"\n(no real music: {args.data} is absent)")
    table("Synthetic (choreo.synth), 30 s", synthetic())
    print("\n### Tempo changes halfway (re-lock: from the change to a lasting lock on the new tempo +-2 %)\n")
    print("| track | first lock (s) | re-lock (s) | beats after re-lock: max error (ms) | F after re-lock |")
    print("|---|---|---|---|---|")
    for r in tempo_changes():
        print(f"| {r['track']} | {r['lock_s']:.1f} | {r['relock_s']:.1f} | {r['max_err_ms']:.0f} | "
              f"{r['F_after']:.2f} |")
    mean, p95, top = block_latency()
    print(f"\nPer push of one frame (735 samples at 22050 Hz), one core: mean {mean:.2f} ms, p95 {p95:.2f} ms, "
          f"max {top:.2f} ms. Total {time.perf_counter() - began:.0f} s.")  # fmt: skip


if __name__ == "__main__":
    main()
