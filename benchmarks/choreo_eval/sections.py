"""The measuring parts of benchmarks/evaluate_model.py, one function per section of its tables.

Every styled dance is made by ``choreo.api.generate(song, style, model=..., seed=..., music=...)``; the
"no style embedding" row calls the generator itself with a zero embedding (``common.generate_unstyled``). Every
generated dance is measured in model space, as the real clips are: its travel across the floor taken out.
"""

from __future__ import annotations

import time
from typing import Any, Sequence

import numpy as np

from choreo import metrics as M
from choreo.api import generate as _generate
from choreo.skeleton import normalize


class _InModelSpace:
    """A generated dance measured as the real clips are: in model space, its travel across the floor (the
    1-s average hip path, which the real clips' model space removes) taken out. The motion graph travels;
    without this its root velocity would count against it in every kinetic feature."""

    def __init__(self, dance):
        self.poses, self.metadata = normalize(dance.poses)[0], dance.metadata


def generate(*args, **kwargs):
    return _InModelSpace(_generate(*args, **kwargs))
from choreo.audio import SAMPLE_RATE, MusicFeatures, music_features
from choreo.constants import FPS
from choreo.data import TrainingData
from choreo.synth import click_track, drum_loop

from .common import (
    CLASSIFIER_WINDOW_S, LONG_DANCE_S, SEGMENT_S, WALTZ_MULTIPLES, Counts, Entry, Song, bas_summary, dance_seed,
    embed_by_style, generate_unstyled, held_out_beats, kinetic, nanmean, nanmedian, random_train_window, segments,
    style_scores, sub_rng, swing_of, window_embeddings,
)  # fmt: skip

UNSTYLED = ", no style embedding"


# ------------------------------------------------------------------------------------------- shared references
class References:
    """What every row is compared with: kinetic statistics, held-out real segments per style, the
    novelty windows of the training and held-out splits, the real swing per style."""

    def __init__(self, data: TrainingData, counts: Counts):
        self.length = int(SEGMENT_S * FPS)
        held = {c.name: c.model_poses()[c.train_end :] for c in data.clips}
        every_style = kinetic(list(held.values()), self.length)
        # z-scored with the held-out real segments of EVERY clip (all styles), not only those of the songs:
        # the songs are mostly ballroom, whose near-still toes would make any livelier segment an outlier
        # of hundreds of standard deviations that alone decides the distance.
        self.stats = M.FeatureStats.of(every_style) if len(every_style) >= 2 else None
        self.kinetic_by_style = {s: kinetic([held[c.name] for c in clips], self.length) for s, clips in data.by_style.items()}
        self.train_novelty = M.novelty_features([c.model_poses()[: c.train_end] for c in data.clips], hop_s=counts.novelty_train_hop_s)
        self.real_novelty = {s: M.novelty_features([held[c.name] for c in clips]) for s, clips in data.by_style.items()}
        parts = [v for v in self.real_novelty.values() if len(v)]
        self.real_novelty_all = np.concatenate(parts) if parts else np.zeros((0, 0), np.float32)
        # the held-out real dances' own frozen share, max over the style's clips (context for the 2 % target)
        self.real_frozen = {s: max((M.frozen_share(held[c.name]) for c in clips if len(held[c.name]) > 1), default=float("nan"))
                            for s, clips in data.by_style.items()}  # fmt: skip
        self.real_swing = {}  # every clip with beats, its held-out split on its own beat times
        for style, clips in data.by_style.items():
            values = [swing_of(held[c.name], held_out_beats(c)) for c in clips if c.has_beats]
            self.real_swing[style] = {"median": nanmedian(values), "dances": int(np.isfinite(values).sum()) if values else 0}

    def novelty(self, dances: Sequence[np.ndarray], style: str | None = None) -> dict:
        real = self.real_novelty_all if style is None else self.real_novelty.get(style, np.zeros((0, 0)))
        return M.novelty_ratio(M.novelty_features(dances), real, self.train_novelty)

    def fid(self, dances: Sequence[np.ndarray], reference: np.ndarray) -> float:
        feats = kinetic(dances, self.length)
        if self.stats is None or len(feats) == 0 or len(reference) == 0:
            return float("nan")
        return M.frechet_distance(feats, reference, self.stats)


# ------------------------------------------------------------------------------------------- held-out music
def choose_songs(data: TrainingData, counts: Counts) -> list[Song]:
    from .common import held_out_song

    songs = [held_out_song(c) for c in data.clips if c.has_audio and c.has_beats]
    if counts.songs_per_style:
        by_style: dict[str, list[Song]] = {}
        for song in sorted(songs, key=lambda s: -len(s.real)):
            by_style.setdefault(song.style, []).append(song)
        songs = [s for group in by_style.values() for s in group[: counts.songs_per_style]]
    return songs


def held_out_rows(entries: Sequence[Entry], songs: Sequence[Song], data: TrainingData, counts: Counts,
                  base_seed: int) -> dict[str, dict[str, list]]:  # fmt: skip
    """Rows ``real``, per model ``LABEL`` and ``LABEL, no style embedding``, ``baseline``: dances + song index."""
    rows: dict[str, dict[str, list]] = {"real": {"dances": [], "song": []}}
    for entry in entries:
        rows[entry.label] = {"dances": [], "song": []}
        rows[entry.label + UNSTYLED] = {"dances": [], "song": []}
    rows["baseline"] = {"dances": [], "song": []}

    rng = sub_rng(base_seed, "held-out baseline")

    def add(row: str, song_index: int, poses: np.ndarray) -> None:
        rows[row]["dances"].append(np.asarray(poses, np.float32))
        rows[row]["song"].append(song_index)

    for i, song in enumerate(songs):
        add("real", i, song.real)
        for k in range(counts.seeds):
            seed = dance_seed(base_seed, i, k)
            for entry in entries:
                if song.style in entry.styles:
                    add(entry.label, i, generate(song.name, entry.styles[song.style], model=entry.model, seed=seed, music=song.music).poses)
                    add(entry.label + UNSTYLED, i, normalize(generate_unstyled(entry.model, song.music, seed))[0])
            window = random_train_window(data, song.style, len(song.real), rng)
            if window is not None:
                add("baseline", i, window)
    return rows


def held_out_metrics(rows: dict, songs: Sequence[Song], entries: Sequence[Entry], refs: References, base_seed: int,
                     seeds: int) -> dict:  # fmt: skip
    reference = kinetic([s.real for s in songs], refs.length)
    train_segments = segments([s.clip.model_poses()[: s.clip.train_end] for s in songs], refs.length)
    n_generated = max(2, len(reference) * seeds)  # as many as a model's dances give (each song `seeds` times)
    pick = sub_rng(base_seed, "real vs real").permutation(len(train_segments))[:n_generated]
    real_vs_real = np.stack([M.kinetic_features(train_segments[j], FPS) for j in pick]) if len(pick) else np.zeros((0, 63))
    first = entries[0]
    table: dict[str, dict] = {}
    for name, entry_rows in rows.items():
        owner = next((e for e in entries if name in (e.label, e.label + UNSTYLED)), first)
        rng = sub_rng(base_seed, "bootstrap", name)
        song_styles = [songs[i].style for i in entry_rows["song"]]
        per_dance = []
        for poses, i in zip(entry_rows["dances"], entry_rows["song"]):
            row = M.dance_metrics(poses, songs[i].music.beat_times, FPS, seed=base_seed)
            if songs[i].style == "waltz":  # 3/4: a movement per bar (3 beats) follows the music too
                row["tempo_ok"], row["tempo_ratio"] = M.tempo_following(row["dance_period_s"], row["beat_period_s"], WALTZ_MULTIPLES)
            row["swing"] = swing_of(poses, songs[i].music.beat_times)
            row.update(song=songs[i].name, style=songs[i].style)
            per_dance.append(row)
        summary: dict[str, Any] = {"n_dances": len(per_dance), "bas": bas_summary(per_dance, entry_rows["song"], rng),
                                   "style_space": owner.label}  # fmt: skip
        summary["tempo_ok_share"] = nanmean([float(r["tempo_ok"]) for r in per_dance])
        for key in ("jitter", "frozen_share", "bone_cv"):
            summary[key] = nanmean([r[key] for r in per_dance])
        summary["frozen_max"] = float(np.nanmax([r["frozen_share"] for r in per_dance])) if per_dance else float("nan")
        summary["swing_median"] = nanmedian([r["swing"] for r in per_dance])
        feats = real_vs_real if name == "real" else kinetic(entry_rows["dances"], refs.length)
        if refs.stats is not None and len(feats) and len(reference):
            summary["fid_k"] = M.frechet_distance(feats, reference, refs.stats)
            summary["div_k"] = M.diversity(reference if name == "real" else feats, refs.stats)
            summary["fid_segments"] = int(len(feats))
        summary["novelty"] = refs.novelty(entry_rows["dances"])
        summary["style"] = style_scores(owner, embed_by_style(owner.model, entry_rows["dances"], song_styles))
        summary["bas_by_style"] = {
            s: bas_summary([r for r in per_dance if r["style"] == s], [i for i, st in zip(entry_rows["song"], song_styles) if st == s], rng)
            for s in sorted(set(song_styles))
        }
        table[name] = {"summary": summary, "dances": per_dance}
    return table


# ------------------------------------------------------------------------------------------- every style
def fit_classifier(data: TrainingData, counts: Counts, seed: int) -> tuple[M.StyleClassifier, dict]:
    classifier = M.StyleClassifier()
    train_windows, train_labels, test_windows, test_labels = [], [], [], []
    for clip in data.clips:
        poses = clip.model_poses()
        for w in M.split_windows(poses[: clip.train_end], CLASSIFIER_WINDOW_S, counts.classifier_hop_s, FPS):
            train_windows.append(w)
            train_labels.append(clip.style)
        for w in M.split_windows(poses[clip.train_end :], CLASSIFIER_WINDOW_S, None, FPS):
            if len(w) >= 8:
                test_windows.append(w)
                test_labels.append(clip.style)
    classifier.fit(train_windows, train_labels, seed=seed)
    info = {"held_out_real": classifier.accuracy_per_style(test_windows, test_labels),
            "train_windows": len(train_windows), "test_windows": len(test_windows)}  # fmt: skip
    return classifier, info


def recognition_songs(songs: Sequence[Song], n: int) -> list[Song]:
    """``n`` held-out songs, round robin over the music styles, longest first."""
    by_music: dict[str, list[Song]] = {}
    for song in sorted(songs, key=lambda s: -len(s.real)):
        by_music.setdefault(song.style, []).append(song)
    chosen: list[Song] = []
    while len(chosen) < min(n, len(songs)):
        for group in by_music.values():
            if group and len(chosen) < n:
                chosen.append(group.pop(0))
    return chosen


def _window_split(dances: Sequence[np.ndarray], labels: Sequence[str]) -> tuple[list, list]:
    windows, window_labels = [], []
    for dance, label in zip(dances, labels):
        for w in M.split_windows(dance, CLASSIFIER_WINDOW_S, None, FPS):
            if len(w) >= 8:
                windows.append(w)
                window_labels.append(label)
    return windows, window_labels


def every_style(entries: Sequence[Entry], chosen: Sequence[Song], data: TrainingData, classifier: M.StyleClassifier,
                refs: References, counts: Counts, base_seed: int) -> tuple[dict, dict]:  # fmt: skip
    """Dances for every style on the chosen held-out songs, per model (and the baseline's random real
    windows): recognition, Style_c/_d, FID_k per style, novelty, swing, frozen share per style and seed.
    Returns (results, the generated dances {label: {style: [dance, ...]}} for the pictures)."""
    out: dict[str, Any] = {"songs": [s.name for s in chosen], "models": {}}
    generated: dict[str, dict[str, list[np.ndarray]]] = {}
    seeds = [dance_seed(base_seed + 1, i, k) for i in range(len(chosen)) for k in range(counts.recognition_seeds)]
    for entry in entries:
        dances: dict[str, list[np.ndarray]] = {}
        per_style: dict[str, dict] = {}
        for style in entry.styles:
            rows = []
            for i, song in enumerate(chosen):
                for k in range(counts.recognition_seeds):
                    seed = dance_seed(base_seed + 1, i, k)
                    poses = generate(song.name, entry.styles[style], model=entry.model, seed=seed, music=song.music).poses
                    dances.setdefault(style, []).append(poses)
                    rows.append({"song": song.name, "seed": seed, "k": k, "frozen_share": M.frozen_share(poses),
                                 "swing": swing_of(poses, song.music.beat_times)})  # fmt: skip
            frozen_by_seed = {}
            for k in range(counts.recognition_seeds):
                values = [r["frozen_share"] for r in rows if r["k"] == k]
                frozen_by_seed[str(k)] = float(np.nanmax(values)) if values else float("nan")
            per_style[style] = {
                "fid_k": refs.fid(dances[style], refs.kinetic_by_style.get(style, np.zeros((0, 63)))),
                "novelty": refs.novelty(dances[style], style),
                "swing": nanmedian([r["swing"] for r in rows]),
                "frozen_max_by_seed": frozen_by_seed,
                "unseen": entry.unseen(style),
                "dances": rows,
            }
        labels = [s for s, ds in dances.items() for _ in ds]
        flat = [d for ds in dances.values() for d in ds]
        windows, window_labels = _window_split(flat, labels)
        result = {
            "windows": classifier.accuracy_per_style(windows, window_labels),
            "dances": classifier.accuracy_per_style(flat, labels),
            "style": style_scores(entry, {s: window_embeddings(entry.model, ds)[1] for s, ds in dances.items()}),
            "real_style": style_scores(entry, embed_by_style(entry.model, [c.model_poses()[c.train_end :] for c in data.clips],
                                                             [c.style for c in data.clips])),
            "per_style": per_style,
            "novelty": refs.novelty(flat),
        }  # fmt: skip
        fids = [v["fid_k"] for v in per_style.values()]
        result["fid_k_median_style"] = nanmedian(fids)
        out["models"][entry.label] = result
        generated[entry.label] = dances
    # the baseline: a random train-split real window of the style, as long as the song, per song and seed
    base: dict[str, Any] = {"per_style": {}}
    rng = sub_rng(base_seed, "every-style baseline")
    for style in data.styles:
        windows = [w for s in chosen for _ in range(counts.recognition_seeds) if (w := random_train_window(data, style, len(s.real), rng, shorter=True)) is not None]
        base["per_style"][style] = {
            "fid_k": refs.fid(windows, refs.kinetic_by_style.get(style, np.zeros((0, 63)))) if windows else float("nan"),
            "novelty": refs.novelty(windows, style) if windows else {"ratio": float("nan")},
            "windows": len(windows),
        }
    base["fid_k_median_style"] = nanmedian([v["fid_k"] for v in base["per_style"].values()])
    out["baseline"] = base
    out["real_swing"] = refs.real_swing
    out["real_frozen_max"] = refs.real_frozen
    out["seeds"] = seeds
    return out, generated


# ------------------------------------------------------------------------------------------- tempo, speed
def tempo_tracks(counts: Counts, seed: int) -> list[tuple[str, int, MusicFeatures]]:
    tracks = []
    for kind in counts.tempo_kinds:
        for bpm in counts.tempi:
            signal = click_track(bpm, counts.tempo_seconds) if kind == "click" else drum_loop(bpm, counts.tempo_seconds, seed=seed)
            tracks.append((kind, bpm, music_features(signal, SAMPLE_RATE)))
    return tracks


def tempo_following(entry: Entry, tracks, styles: Sequence[str], counts: Counts, seed: int) -> list[dict]:
    rows = []
    for kind, bpm, music in tracks:
        period = 60.0 / bpm
        dances = []
        for style in styles:
            if style not in entry.styles:
                continue
            for k in range(counts.tempo_seeds):
                dance_seed_ = dance_seed(seed + 2, bpm, k)
                poses = generate(f"{kind}-{bpm}", entry.styles[style], model=entry.model, seed=dance_seed_, music=music).poses
                dance_period = M.dominant_period(poses, FPS)
                follows, ratio = M.tempo_following(dance_period, period)
                # the model only hears the beat tracker's beats: judged against those too
                follows_detected, _ = M.tempo_following(dance_period, M.beat_period(music.beat_times))
                report = M.beat_alignment_report(poses, music.beat_times, FPS, seed=seed)
                dances.append({"style": style, "seed": dance_seed_, "dance_period_s": dance_period, "ratio": ratio,
                               "follows": follows, "follows_detected": follows_detected, "bas_own": report["own"],
                               "bas_shifted": report["shifted"]})  # fmt: skip
        own, shifted = nanmean([d["bas_own"] for d in dances]), nanmean([d["bas_shifted"] for d in dances])
        rows.append({
            "kind": kind, "bpm": bpm, "beat_period_s": period, "detected_bpm": music.tempo,
            "dance_period_s": nanmedian([d["dance_period_s"] for d in dances]),
            "follow_share": nanmean([float(d["follows"]) for d in dances]),
            "follow_detected_share": nanmean([float(d["follows_detected"]) for d in dances]),
            "bas_own": own, "bas_shifted": shifted, "bas_gain": own / shifted if shifted > 0 else float("nan"),
            "dances": dances,
        })  # fmt: skip
    return rows


def long_dance_music(songs: Sequence[Song], seconds: float = LONG_DANCE_S) -> MusicFeatures:
    """``seconds`` of held-out music features: the songs one after another (beats shifted along)."""
    frames = int(seconds * FPS)
    features, beats, start = [], [], 0
    while start < frames:
        for song in songs:
            if start >= frames:
                break
            n = len(song.music.features)
            features.append(song.music.features)
            b = song.music.beat_times
            beats.append(b[(b >= 0) & (b < n / FPS)] + start / FPS)
            start += n
    stacked = np.concatenate(features)[:frames]
    beat_times = np.concatenate(beats)
    return MusicFeatures(features=np.ascontiguousarray(stacked), beat_times=beat_times[beat_times < frames / FPS],
                         tempo=0.0, duration=frames / FPS)  # fmt: skip


def generation_speed(entry: Entry, music: MusicFeatures, style: str, seed: int, repeats: int = 2) -> dict:
    """Seconds for one dance of the whole ``music`` (features given), the best of ``repeats``."""
    times = []
    for r in range(repeats):
        start = time.perf_counter()
        generate("speed-test", entry.styles[style], model=entry.model, seed=seed + r, music=music)
        times.append(time.perf_counter() - start)
    return {"seconds": float(min(times)), "dance_s": float(len(music.features) / FPS), "style": style}
