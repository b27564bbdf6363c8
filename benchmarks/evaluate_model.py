"""Evaluation tables for the README: choreo beside real dances, its ablations and a simple baseline.

    python benchmarks/evaluate_model.py --model RUN/model.pt [--ablation-model RUN2/model.pt]
        [--data ../shared/data/coach-v1] [--cache DIR] [--out-dir results] [--seed 0] [--quick] [--force]

Everything is measured on the held-out split of the coach pack: the last 20 % of every clip
(``choreo.data.split_point``), which training never sees. Styles are fitted on train-split windows only.

1. Held-out music: the test split of every clip with real audio, its music features sliced to the split
   and its beats re-based. Rows, all on the same songs and the same seeds:
   ``real`` (the held-out dance on its own music), ``choreo`` (generated in the clip's style),
   ``no style embedding`` (same model and initial pose, style embedding = 0), ``no contrastive`` (the
   ablation model with its own train-split styles), ``baseline`` (a random train-split real window of
   the same style and length, scored against the held-out music). Metrics: BAS own / shifted beats /
   gain (Bailando direction, sigma 50 ms), tempo following, FID_k and Div_k on 5-s kinetic-feature
   segments against the held-out real segments of the songs (the real row: their train split vs held-out,
   same count; features z-scored with the held-out segments of every clip of every style),
   bone-length CV, jitter, frozen share, and paper Eq. 7 style consistency / diversity in a 3-D PCA of
   the evaluated model's embeddings of real train-split windows (all rows are embedded by that one model).
2. Style recognisability: an independent classifier (``choreo.metrics.StyleClassifier``) trained on real
   train-split windows of every style, scored per style on held-out real windows and on dances generated
   for every style on a few held-out songs.
3. Tempo following: click tracks and drum loops from 70 to 160 BPM, dances for popping, locking, anime.
4. Pictures: ``style-pca.png`` (paper Fig. 3), ``style-attention.png`` (Fig. 4), ``sheet-<style>.png``.

Markdown tables go to stdout, progress and warnings to stderr; ``OUT/results.json`` holds every number.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import torch

from choreo import metrics as M
from choreo.api import generate, load_model, motion_windows
from choreo.audio import SAMPLE_RATE, MusicFeatures, music_features
from choreo.config import TrainConfig
from choreo.data import Clip, TrainingData
from choreo.errors import ChoreoError
from choreo.figures import attention_figure, pca_figure, write_png
from choreo.io_utils import check_writable, save_json
from choreo.styles import Style, fit_style
from choreo.synth import click_track, drum_loop
from choreo.video import render_sheet

FPS = 30
REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO.parent / "shared" / "data" / "coach-v1"
DEFAULT_STYLES = ("popping", "locking", "anime")  # the paper's three
TEMPI = (70, 85, 100, 115, 130, 145, 160)
SEGMENT_S = 5.0  # FID_k segment length
PCA_COMPONENTS = 3  # the paper projects style embeddings to 3-D (Fig. 3)
CLASSIFIER_WINDOW_S = 4.0
WALTZ_MULTIPLES = (1 / 3, 0.5, 1.0, 2.0, 3.0)  # dance period / beat period accepted for music in 3/4
CLEAR_MAJORITY = 2 / 3  # "recognised in a clear majority of generated dances"
BATCH_WINDOWS = 256  # style-learner windows per forward pass (bounded memory)


@dataclass(frozen=True)
class Counts:
    """How much is generated; ``--quick`` shrinks everything for a smoke run."""

    seeds: int = 3  # dances per held-out song and row
    songs_per_style: Optional[int] = None  # cap on held-out songs per music style (None = all)
    recognition_songs: int = 4  # held-out songs for the per-style generation
    recognition_seeds: int = 2  # seeds per song and style there
    tempi: tuple[int, ...] = TEMPI
    tempo_kinds: tuple[str, ...] = ("click", "drums")
    tempo_seconds: float = 25.0
    tempo_seeds: int = 2
    classifier_hop_s: float = 2.0  # hop of the classifier's training windows (train split)
    figure_windows: int = 150  # real windows per style in Fig. 3 / Fig. 4 (subsampled)


QUICK = Counts(seeds=1, songs_per_style=1, recognition_songs=1, recognition_seeds=1, tempi=(85, 130),
               tempo_seconds=15.0, tempo_seeds=1, classifier_hop_s=4.0, figure_windows=40)  # fmt: skip


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


@contextmanager
def timed(timings: dict[str, float], part: str):
    log(f"[{part}] ...")
    start = time.perf_counter()
    yield
    timings[part] = time.perf_counter() - start
    log(f"[{part}] {timings[part]:.1f} s")


# ------------------------------------------------------------------------------------------- helpers
def clean(value: Any) -> Any:
    """JSON-safe copy: numpy scalars/arrays to Python, NaN/inf to None."""
    if isinstance(value, dict):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return clean(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def fmt(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return f"{value:.{digits}f}"
    return str(value)


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def ratio_list(ratios: Sequence[float]) -> str:
    """ "1.00 x4, 2.01 x2": the per-dance period ratios, rounded, with counts."""
    values = sorted(fmt(r, 2) for r in ratios)
    return ", ".join(f"{v} x{values.count(v)}" if values.count(v) > 1 else v for v in dict.fromkeys(values))


def nanmean(values: Sequence[float]) -> float:
    values = np.asarray([v for v in values if v is not None], dtype=np.float64)
    return float(np.nanmean(values)) if values.size and np.isfinite(values).any() else float("nan")


def window_embeddings(model, dances: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The style learner on half-overlapping windows of every dance (T, 21, 2):
    (attention (N, H, P), embeddings (N, D)); dances shorter than one window give nothing."""
    windows = [motion_windows(np.asarray(d, np.float32), model.window_frames) for d in dances]
    windows = [w for w in windows if len(w)]
    (heads, protos), dim = model.style_encoder.attention_shape, model.style_encoder.embedding_dim
    if not windows:
        return np.zeros((0, heads, protos)), np.zeros((0, dim))
    stacked = np.concatenate(windows)
    parts = [model.style_attention(stacked[i : i + BATCH_WINDOWS]) for i in range(0, len(stacked), BATCH_WINDOWS)]
    return np.concatenate([a for a, _ in parts]), np.concatenate([e for _, e in parts])


def train_split_styles(model, data: TrainingData) -> tuple[dict[str, Style], dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Every style's Gaussian fitted on its TRAIN-split windows only (no held-out frame leaks in).
    Returns (styles, attention per style (N, H, P), embeddings per style (N, D))."""
    styles, attention, embeddings = {}, {}, {}
    for name in data.styles:
        att, emb = window_embeddings(model, [c.model_poses()[: c.train_end] for c in data.by_style[name]])
        if len(att) == 0:
            log(f"warning: style {name} has no train-split window of {model.window_frames} frames; not fitted")
            continue
        styles[name] = fit_style(att, name, model.fingerprint, emb, description="train split of the coach pack")
        attention[name], embeddings[name] = att, emb
    return styles, attention, embeddings


@dataclass
class Song:
    """One held-out song: the test split of a clip with real audio."""

    name: str
    style: str
    real: np.ndarray  # (T, 21, 2) the held-out real dance, model space
    music: MusicFeatures  # features (T, 36) sliced to the split, beats re-based to its frame 0
    clip: Clip


def held_out_song(clip: Clip) -> Song:
    lo, hi = clip.frames("test")
    n = hi - lo
    beats = np.asarray(clip.beat_times, np.float64) - lo / FPS
    beats = beats[(beats > -2.0) & (beats < n / FPS + 2.0)]
    period = M.beat_period(beats[(beats >= 0) & (beats <= n / FPS)])
    music = MusicFeatures(
        features=np.ascontiguousarray(clip.features[lo:hi], dtype=np.float32), beat_times=beats,
        tempo=60.0 / period if period > 0 else 0.0, duration=n / FPS,
    )  # fmt: skip
    return Song(clip.name, clip.style, clip.model_poses()[lo:hi].astype(np.float32), music, clip)


def dance_seed(base: int, song_index: int, k: int) -> int:
    return int(base) * 100_000 + song_index * 100 + k


def generate_unstyled(model, style: Style, music: MusicFeatures, seed: int) -> np.ndarray:
    """The "no style embedding" dance: as choreo.api.generate with the same seed (the same random draws,
    so the same initial pose), but the style embedding set to zeros."""
    rng = np.random.default_rng(seed)
    style.sample(1, rng)  # the draw api.generate spends on the style; keeps the initial pose identical
    pose0 = model.sample_init_pose(rng)
    zeros = np.zeros(model.style_encoder.embedding_dim, np.float32)
    return model.generate(music, zeros, init_pose=pose0, seed=seed)


def segments(dances: Sequence[np.ndarray], length: int) -> list[np.ndarray]:
    """Non-overlapping segments of ``length`` frames of every dance (a shorter dance gives none)."""
    return [d[s : s + length] for d in dances for s in range(0, len(d) - length + 1, length)]


def kinetic(dances: Sequence[np.ndarray], length: int) -> np.ndarray:
    segs = segments(dances, length)
    return np.stack([M.kinetic_features(s, FPS) for s in segs]) if segs else np.zeros((0, 3 * 21))


def bas_summary(rows: list[dict], song_of: Sequence[int], rng: np.random.Generator, n_boot: int = 1000) -> dict:
    """Mean own, mean shifted, gain = ratio of the means, and a 95 % bootstrap interval of the gain
    over songs (the songs, not the dances, are the independent units)."""
    own = np.array([r.get("bas_own", np.nan) for r in rows], np.float64)
    shifted = np.array([r.get("bas_shifted", np.nan) for r in rows], np.float64)
    ok = np.isfinite(own) & np.isfinite(shifted)
    own, shifted, song_of = own[ok], shifted[ok], np.asarray(song_of)[ok]
    out = {"own": float(own.mean()) if len(own) else float("nan"), "shifted": float(shifted.mean()) if len(own) else float("nan")}
    out["gain"] = out["own"] / out["shifted"] if len(own) and out["shifted"] > 0 else float("nan")
    songs = np.unique(song_of)
    if len(songs) >= 2:
        by_song = [np.flatnonzero(song_of == s) for s in songs]
        gains = []
        for _ in range(n_boot):
            pick = np.concatenate([by_song[i] for i in rng.integers(0, len(songs), len(songs))])
            denominator = shifted[pick].mean()
            gains.append(own[pick].mean() / denominator if denominator > 0 else np.nan)
        out["gain_ci"] = [float(np.nanpercentile(gains, 2.5)), float(np.nanpercentile(gains, 97.5))]
    else:
        out["gain_ci"] = [float("nan"), float("nan")]
    return out


def style_scores(pca: M.PCA, coach: dict[str, np.ndarray], embeddings: dict[str, np.ndarray]) -> dict:
    """Paper Eq. 7 per style (consistency: these vs the coach's train-split windows of the style;
    diversity: these vs themselves) and their mean over styles."""
    per_style = {}
    for style, emb in embeddings.items():
        if style not in coach or len(emb) == 0:
            continue
        per_style[style] = {
            "consistency": M.style_distance(emb, coach[style], pca, same_set=False),
            "diversity": M.style_distance(emb, emb, pca, same_set=True) if len(emb) >= 2 else float("nan"),
            "windows": int(len(emb)),
        }
    return {
        "per_style": per_style,
        "consistency": nanmean([v["consistency"] for v in per_style.values()]),
        "diversity": nanmean([v["diversity"] for v in per_style.values()]),
    }


def group_by_style(dances: Sequence[np.ndarray], styles: Sequence[str]) -> dict[str, list[np.ndarray]]:
    out: dict[str, list[np.ndarray]] = {}
    for dance, style in zip(dances, styles):
        out.setdefault(style, []).append(dance)
    return out


def embed_by_style(model, dances: Sequence[np.ndarray], styles: Sequence[str]) -> dict[str, np.ndarray]:
    return {s: window_embeddings(model, ds)[1] for s, ds in group_by_style(dances, styles).items()}


# ------------------------------------------------------------------------------------------- the run
def parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help="the model to evaluate (.pt or registry name)")
    parser.add_argument("--ablation-model", help="the same config trained without the contrastive loss (optional)")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the coach pack (default ../shared/data/coach-v1)")
    parser.add_argument("--cache", type=Path, default=None, help="music feature cache folder (choreo.data)")
    parser.add_argument("--out-dir", type=Path, default=Path("results"), help="results.json and the PNGs go here")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="few songs, seeds and tempi: a smoke run")
    parser.add_argument("--seeds", type=int, help="dances per held-out song and row (default 3, quick 1)")
    parser.add_argument("--tempi", type=int, nargs="+", help=f"BPMs of the tempo test (default {' '.join(map(str, TEMPI))})")
    parser.add_argument("--tempo-seconds", type=float, help="length of each tempo test track (default 25, quick 15)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--force", action="store_true", help="overwrite existing outputs")
    return parser.parse_args(argv)


def output_paths(out_dir: Path, styles: Sequence[str]) -> dict[str, Path]:
    paths = {"results": out_dir / "results.json", "pca": out_dir / "style-pca.png", "attention": out_dir / "style-attention.png"}
    paths.update({f"sheet-{s}": out_dir / f"sheet-{s}.png" for s in styles})
    return paths


def run(args: argparse.Namespace) -> dict:
    torch.set_num_threads(max(1, args.threads))
    counts = QUICK if args.quick else Counts()
    if args.seeds:
        counts = replace(counts, seeds=args.seeds)
    if args.tempi:
        counts = replace(counts, tempi=tuple(args.tempi))
    if args.tempo_seconds:
        counts = replace(counts, tempo_seconds=args.tempo_seconds)
    timings: dict[str, float] = {}
    rng = np.random.default_rng(args.seed)
    results: dict[str, Any] = {"settings": {**asdict(counts), "quick": bool(args.quick), "seed": args.seed,
                                            "model": str(args.model), "ablation_model": args.ablation_model,
                                            "data": str(args.data), "segment_s": SEGMENT_S, "pca_components": PCA_COMPONENTS}}  # fmt: skip

    # ---------------------------------------------------------------- models, data, train-split styles
    with timed(timings, "load models and data"):
        model = load_model(args.model)
        ablation = load_model(args.ablation_model) if args.ablation_model else None
        train_values = dict(getattr(model, "extra", {}).get("train_config") or {})
        config = TrainConfig.from_dict(train_values) if train_values else TrainConfig()
        config = replace(config, yaw_degrees=(0.0,))  # evaluation reads the front view only
        if ablation is not None:
            other = dict(getattr(ablation, "extra", {}).get("train_config") or {})
            for key in ("test_fraction", "align_dwm"):
                if key in other and other[key] != getattr(config, key):
                    log(f"warning: the ablation model was trained with {key}={other[key]} (main: {getattr(config, key)})")
        data = TrainingData(args.data, config, cache_dir=args.cache)
        default_styles = [s for s in DEFAULT_STYLES if s in data.styles]
        paths = output_paths(args.out_dir, default_styles)
        for path in paths.values():  # fail now, not after ten minutes of work
            check_writable(path, args.force)
    with timed(timings, "fit train-split styles"):
        styles, coach_attention, coach_embeddings = train_split_styles(model, data)
        ablation_styles = train_split_styles(ablation, data)[0] if ablation is not None else {}
        coach_all = np.concatenate(list(coach_embeddings.values()))
        pca = M.fit_pca(coach_all, PCA_COMPONENTS)
    results["data"] = data.summary()
    results["styles"] = {s: st.n_windows for s, st in styles.items()}

    # ---------------------------------------------------------------- held-out music: generation
    with timed(timings, "held-out music: generate"):
        songs = [held_out_song(c) for c in data.clips if c.has_audio and c.has_beats and c.style in styles]
        if counts.songs_per_style:
            by_style: dict[str, list[Song]] = {}
            for song in sorted(songs, key=lambda s: -len(s.real)):
                by_style.setdefault(song.style, []).append(song)
            songs = [s for group in by_style.values() for s in group[: counts.songs_per_style]]
        if not songs:
            raise ChoreoError(f"{args.data}: no clip with real audio and beats: nothing to evaluate on held-out music")
        rows: dict[str, dict[str, list]] = {}

        def add(row: str, song_index: int, poses: np.ndarray) -> None:
            entry = rows.setdefault(row, {"dances": [], "song": []})
            entry["dances"].append(np.asarray(poses, np.float32))
            entry["song"].append(song_index)

        for i, song in enumerate(songs):
            add("real", i, song.real)
            pool = [c for c in data.by_style[song.style] if c.train_end >= len(song.real)]
            for k in range(counts.seeds):
                seed = dance_seed(args.seed, i, k)
                add("choreo", i, generate(song.name, styles[song.style], model=model, seed=seed, music=song.music).poses)
                add("no style embedding", i, generate_unstyled(model, styles[song.style], song.music, seed))
                if ablation is not None and song.style in ablation_styles:
                    add("no contrastive", i, generate(song.name, ablation_styles[song.style], model=ablation, seed=seed, music=song.music).poses)
                if pool:
                    clip = pool[int(rng.integers(len(pool)))]
                    start = int(rng.integers(0, clip.train_end - len(song.real) + 1))
                    add("baseline", i, clip.model_poses()[start : start + len(song.real)])
        results["held_out_songs"] = [{"name": s.name, "style": s.style, "seconds": len(s.real) / FPS,
                                      "beats": int(((s.music.beat_times >= 0) & (s.music.beat_times <= len(s.real) / FPS)).sum()),
                                      "tempo_bpm": s.music.tempo} for s in songs]  # fmt: skip

    # ---------------------------------------------------------------- held-out music: metrics
    with timed(timings, "held-out music: metrics"):
        length = int(SEGMENT_S * FPS)
        reference = kinetic([s.real for s in songs], length)
        # z-scored with the held-out real segments of EVERY clip (all styles), not only those of the songs:
        # the songs are mostly ballroom, whose near-still toes would make any livelier segment an outlier
        # of hundreds of standard deviations that alone decides the distance.
        every_style = kinetic([c.model_poses()[c.train_end :] for c in data.clips], length)
        stats = M.FeatureStats.of(every_style) if len(every_style) >= 2 else None
        train_segments = segments([s.clip.model_poses()[: s.clip.train_end] for s in songs], length)
        n_generated = len(kinetic(rows["choreo"]["dances"], length))
        pick = rng.permutation(len(train_segments))[: max(2, n_generated)]
        real_vs_real = np.stack([M.kinetic_features(train_segments[j], FPS) for j in pick]) if len(pick) else np.zeros((0, 63))
        table: dict[str, dict] = {}
        for name, entry in rows.items():
            song_styles = [songs[i].style for i in entry["song"]]
            per_dance = []
            for poses, i in zip(entry["dances"], entry["song"]):
                row = M.dance_metrics(poses, songs[i].music.beat_times, FPS, seed=args.seed)
                if songs[i].style == "waltz":  # 3/4: a movement per bar (3 beats) follows the music too
                    row["tempo_ok"], row["tempo_ratio"] = M.tempo_following(row["dance_period_s"], row["beat_period_s"], WALTZ_MULTIPLES)
                row.update(song=songs[i].name, style=songs[i].style)
                per_dance.append(row)
            summary: dict[str, Any] = {"n_dances": len(per_dance), "bas": bas_summary(per_dance, entry["song"], rng)}
            summary["tempo_ok_share"] = nanmean([float(r["tempo_ok"]) for r in per_dance])
            for key in ("jitter", "frozen_share", "bone_cv"):
                summary[key] = nanmean([r[key] for r in per_dance])
            feats = real_vs_real if name == "real" else kinetic(entry["dances"], length)
            if stats is not None and len(feats) and len(reference):
                summary["fid_k"] = M.frechet_distance(feats, reference, stats)
                summary["div_k"] = M.diversity(reference if name == "real" else feats, stats)
                summary["fid_segments"] = int(len(feats))
            summary["style"] = style_scores(pca, coach_embeddings, embed_by_style(model, entry["dances"], song_styles))
            summary["bas_by_style"] = {
                s: bas_summary([r for r in per_dance if r["style"] == s], [i for i, st in zip(entry["song"], song_styles) if st == s], rng)
                for s in sorted(set(song_styles))
            }
            table[name] = {"summary": summary, "dances": per_dance}
        results["held_out"] = table

    # ---------------------------------------------------------------- style recognisability
    with timed(timings, "style recognisability"):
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
        classifier.fit(train_windows, train_labels, seed=args.seed)
        recognition: dict[str, Any] = {"held_out_real": classifier.accuracy_per_style(test_windows, test_labels),
                                       "train_windows": len(train_windows), "test_windows": len(test_windows)}  # fmt: skip
        by_music: dict[str, list[Song]] = {}
        for song in sorted(songs, key=lambda s: -len(s.real)):
            by_music.setdefault(song.style, []).append(song)
        chosen: list[Song] = []
        while len(chosen) < min(counts.recognition_songs, len(songs)):  # round robin over the music styles
            for group in by_music.values():
                if group and len(chosen) < counts.recognition_songs:
                    chosen.append(group.pop(0))
        recognition["songs"] = [s.name for s in chosen]
        generated: dict[str, dict[str, list[np.ndarray]]] = {"choreo": {}}
        if ablation is not None:
            generated["no contrastive"] = {}
        for style in styles:
            for i, song in enumerate(chosen):
                for k in range(counts.recognition_seeds):
                    seed = dance_seed(args.seed + 1, i, k)
                    generated["choreo"].setdefault(style, []).append(
                        generate(song.name, styles[style], model=model, seed=seed, music=song.music).poses)
                    if ablation is not None and style in ablation_styles:
                        generated["no contrastive"].setdefault(style, []).append(
                            generate(song.name, ablation_styles[style], model=ablation, seed=seed, music=song.music).poses)
        for name, by_style_dances in generated.items():
            dances = [d for ds in by_style_dances.values() for d in ds]
            labels = [s for s, ds in by_style_dances.items() for _ in ds]
            windows, window_labels = [], []
            for dance, label in zip(dances, labels):
                for w in M.split_windows(dance, CLASSIFIER_WINDOW_S, None, FPS):
                    windows.append(w)
                    window_labels.append(label)
            recognition[name] = {
                "windows": classifier.accuracy_per_style(windows, window_labels),
                "dances": classifier.accuracy_per_style(dances, labels),
                "style": style_scores(pca, coach_embeddings, {s: window_embeddings(model, ds)[1] for s, ds in by_style_dances.items()}),
            }
        recognition["real_style"] = style_scores(
            pca, coach_embeddings, embed_by_style(model, [c.model_poses()[c.train_end :] for c in data.clips], [c.style for c in data.clips]))
        results["recognition"] = recognition

    # ---------------------------------------------------------------- tempo following
    with timed(timings, "tempo following"):
        tempo_rows = []
        for kind in counts.tempo_kinds:
            for bpm in counts.tempi:
                signal = click_track(bpm, counts.tempo_seconds) if kind == "click" else drum_loop(bpm, counts.tempo_seconds, seed=args.seed)
                music = music_features(signal, SAMPLE_RATE)
                period = 60.0 / bpm
                dances = []
                for style in default_styles:
                    for k in range(counts.tempo_seeds):
                        seed = dance_seed(args.seed + 2, bpm, k)
                        poses = generate(f"{kind}-{bpm}", styles[style], model=model, seed=seed, music=music).poses
                        dance_period = M.dominant_period(poses, FPS)
                        follows, ratio = M.tempo_following(dance_period, period)
                        # the model only hears the beat tracker's beats: judged against those too
                        follows_detected, _ = M.tempo_following(dance_period, M.beat_period(music.beat_times))
                        report = M.beat_alignment_report(poses, music.beat_times, FPS, seed=args.seed)
                        dances.append({"style": style, "seed": seed, "dance_period_s": dance_period, "ratio": ratio,
                                       "follows": follows, "follows_detected": follows_detected, "bas_own": report["own"], "bas_shifted": report["shifted"]})  # fmt: skip
                own, shifted = nanmean([d["bas_own"] for d in dances]), nanmean([d["bas_shifted"] for d in dances])
                tempo_rows.append({
                    "kind": kind, "bpm": bpm, "beat_period_s": period, "detected_bpm": music.tempo,
                    "dance_period_s": float(np.nanmedian([d["dance_period_s"] for d in dances])) if dances else float("nan"),
                    "follow_share": nanmean([float(d["follows"]) for d in dances]),
                    "follow_detected_share": nanmean([float(d["follows_detected"]) for d in dances]),
                    "bas_own": own, "bas_shifted": shifted, "bas_gain": own / shifted if shifted > 0 else float("nan"),
                    "dances": dances,
                })  # fmt: skip
        results["tempo"] = tempo_rows

    # ---------------------------------------------------------------- pictures
    with timed(timings, "pictures"):
        figure_embeddings, figure_attention = {}, {}
        for style in styles:
            n = len(coach_embeddings[style])
            keep = np.sort(rng.permutation(n)[: counts.figure_windows])
            figure_embeddings[style], figure_attention[style] = coach_embeddings[style][keep], coach_attention[style][keep]
        write_png(paths["pca"], pca_figure(figure_embeddings, title="style embeddings of real train-split windows (PCA)"), force=args.force)
        write_png(paths["attention"], attention_figure(figure_attention, title="attention weights of real train-split windows"), force=args.force)
        for style in default_styles:
            render_sheet(generated["choreo"][style][0], paths[f"sheet-{style}"], n=12, force=args.force)
        results["pictures"] = {k: str(v) for k, v in paths.items() if k != "results"}

    results["targets"] = targets(results, default_styles)
    results["timings_s"] = timings
    save_json(paths["results"], clean(results), force=args.force)
    return results


# ------------------------------------------------------------------------------------------- reading
def targets(results: dict, default_styles: Sequence[str]) -> list[dict]:
    """The issue's targets, each with the numbers that decide it."""
    held = results["held_out"]
    choreo_bas, real_bas = held["choreo"]["summary"]["bas"], held["real"]["summary"]["bas"]
    tempo = results["tempo"]
    followed = [row["follow_share"] > 0.5 for row in tempo]
    recognised = {s: results["recognition"]["choreo"]["dances"].get(s, float("nan")) for s in default_styles}
    fid = {k: held[k]["summary"].get("fid_k", float("nan")) for k in ("choreo", "baseline") if k in held}
    out = [
        {"target": "BAS gain clearly above 1 (95 % interval above 1)",
         "value": f"{fmt(choreo_bas['gain'])} [{fmt(choreo_bas['gain_ci'][0])}, {fmt(choreo_bas['gain_ci'][1])}]",
         "met": bool(choreo_bas["gain_ci"][0] > 1.0) if math.isfinite(choreo_bas["gain_ci"][0]) else False},
        {"target": "BAS gain at least the real dances'", "value": f"{fmt(choreo_bas['gain'])} vs real {fmt(real_bas['gain'])}",
         "met": bool(choreo_bas["gain"] >= real_bas["gain"])},
        {"target": "dance tempo follows the music in most tested tempi", "value": f"{sum(followed)} of {len(followed)} tracks",
         "met": bool(sum(followed) > len(followed) / 2)},
    ]  # fmt: skip
    for style, acc in recognised.items():
        out.append({"target": f"{style} recognised in a clear majority (>= 2/3) of generated dances", "value": fmt(acc, 2),
                    "met": bool(acc >= CLEAR_MAJORITY)})  # fmt: skip
    if "baseline" in fid:
        out.append({"target": "FID_k far below the baseline's (< half)", "value": f"{fmt(fid['choreo'], 2)} vs baseline {fmt(fid['baseline'], 2)}",
                    "met": bool(fid["choreo"] < 0.5 * fid["baseline"])})  # fmt: skip
    return out


def print_tables(results: dict) -> None:
    held = results["held_out"]
    order = [r for r in ("real", "choreo", "no style embedding", "no contrastive", "baseline") if r in held]
    n_songs = len(results["held_out_songs"])
    seconds = sum(s["seconds"] for s in results["held_out_songs"])
    print(f"### Held-out music: {n_songs} songs ({seconds / 60:.1f} min), the test split of every clip with real audio\n")
    print("Rhythm (BAS: Bailando direction, sigma 50 ms; control = the same music's beats shifted by 1/4..3/4 beat; "
          "the gain own/shifted is the figure that counts; 95 % bootstrap interval over songs; tempo follows = share of dances "
          "whose dominant period is within 8 % of 1/2, 1 or 2 beats, for waltz also 1/3 or 3)\n")  # fmt: skip
    rows = []
    for name in order:
        s = held[name]["summary"]
        bas = s["bas"]
        rows.append([name, s["n_dances"], fmt(bas["own"]), fmt(bas["shifted"]), fmt(bas["gain"]),
                     f"{fmt(bas['gain_ci'][0])}–{fmt(bas['gain_ci'][1])}", fmt(s["tempo_ok_share"], 2)])  # fmt: skip
    print(markdown_table(["row", "dances", "BAS own", "BAS shifted", "gain", "gain 95 %", "tempo follows"], rows))
    print("\nBAS gain by style of the held-out music\n")
    music_styles = sorted({s["style"] for s in results["held_out_songs"]})
    rows = [[style, sum(s["style"] == style for s in results["held_out_songs"])]
            + [fmt(held[name]["summary"]["bas_by_style"].get(style, {}).get("gain")) for name in order] for style in music_styles]  # fmt: skip
    print(markdown_table(["music style", "songs", *order], rows))
    print(f"\nRealism and style (FID_k / Div_k on {SEGMENT_S:.0f}-s kinetic segments vs the held-out real segments; real row = "
          "train split vs held-out, same count; features z-scored with every style's held-out segments; Style_c / Style_d = paper Eq. 7 in a 3-D PCA of the evaluated model's "
          "embeddings, mean over styles)\n")  # fmt: skip
    rows = []
    for name in order:
        s = held[name]["summary"]
        rows.append([name, fmt(s.get("fid_k"), 2), fmt(s.get("div_k"), 2), fmt(s["bone_cv"]), fmt(s["jitter"], 0),
                     fmt(s["frozen_share"]), fmt(s["style"]["consistency"], 2), fmt(s["style"]["diversity"], 2)])  # fmt: skip
    print(markdown_table(["row", "FID_k ↓", "Div_k", "bone CV", "jitter", "frozen", "Style_c ↓", "Style_d ↑"], rows))

    rec = results["recognition"]
    names = [n for n in ("choreo", "no contrastive") if n in rec]
    print(f"\n### Style recognisability: independent classifier ({rec['train_windows']} real train-split windows of "
          f"{CLASSIFIER_WINDOW_S:.0f} s); generated = {len(rec['songs'])} held-out songs x "
          f"{results['settings']['recognition_seeds']} seeds per style\n")  # fmt: skip
    headers = ["style", "held-out real windows"]
    for n in names:
        headers += [f"{n}: windows", f"{n}: dances"]
    headers += ["Style_c real", "Style_c choreo", "Style_d real", "Style_d choreo"]
    rows = []
    styles = [s for s in rec["held_out_real"] if s not in ("overall", "balanced")]
    for style in styles + ["balanced"]:
        row = [style, fmt(rec["held_out_real"].get(style), 2)]
        for n in names:
            row += [fmt(rec[n]["windows"].get(style), 2), fmt(rec[n]["dances"].get(style), 2)]
        if style == "balanced":
            real_c, real_d = rec["real_style"]["consistency"], rec["real_style"]["diversity"]
            gen_c, gen_d = rec["choreo"]["style"]["consistency"], rec["choreo"]["style"]["diversity"]
        else:
            real_c = rec["real_style"]["per_style"].get(style, {}).get("consistency")
            real_d = rec["real_style"]["per_style"].get(style, {}).get("diversity")
            gen_c = rec["choreo"]["style"]["per_style"].get(style, {}).get("consistency")
            gen_d = rec["choreo"]["style"]["per_style"].get(style, {}).get("diversity")
        rows.append(row + [fmt(real_c, 2), fmt(gen_c, 2), fmt(real_d, 2), fmt(gen_d, 2)])
    print(markdown_table(headers, rows))

    tempo = results["tempo"]
    if tempo:
        print(f"\n### Tempo following: {results['settings']['tempo_seconds']:.0f}-s tracks, dances for "
              f"{', '.join(sorted({d['style'] for r in tempo for d in r['dances']}))} x {results['settings']['tempo_seeds']} seeds; "
              "follows = dance period within 8 % of 1/2, 1 or 2 beats\n")  # fmt: skip
        rows = [[r["kind"], r["bpm"], fmt(r["detected_bpm"], 1), fmt(r["beat_period_s"], 3), fmt(r["dance_period_s"], 3),
                 ratio_list([d["ratio"] for d in r["dances"]]), fmt(r["follow_share"], 2), fmt(r["follow_detected_share"], 2),
                 fmt(r["bas_gain"], 2)] for r in tempo]  # fmt: skip
        print(markdown_table(["track", "BPM", "detected BPM", "beat period s", "dance period s (median)",
                              "dance / beat period (each dance)", "follows", "follows detected beats", "BAS gain"], rows))  # fmt: skip

    print("\n### Targets of issue 6\n")
    print(markdown_table(["target", "measured", "met"], [[t["target"], t["value"], "yes" if t["met"] else "**no**"] for t in results["targets"]]))
    print("\n### Runtime\n")
    timings = results["timings_s"]
    print(markdown_table(["part", "seconds"], [[k, fmt(v, 1)] for k, v in timings.items()] + [["total", fmt(sum(timings.values()), 1)]]))


def main(argv: Optional[Sequence[str]] = None) -> dict:
    args = parse_args(argv)
    try:
        results = run(args)
    except ChoreoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    print_tables(results)
    return results


if __name__ == "__main__":
    main()
