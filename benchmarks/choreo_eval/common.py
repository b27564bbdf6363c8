"""Shared pieces of benchmarks/evaluate_model.py: counts, formatting, the models under test, held-out songs."""

from __future__ import annotations

import inspect
import math
import sys
import time
import zlib
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from choreo import metrics as M
from choreo.api import load_model, motion_windows
from choreo.audio import MusicFeatures
from choreo.constants import FPS
from choreo.data import Clip, TrainingData
from choreo.styles import Style, fit_style

REPO = Path(__file__).resolve().parents[2]
DEFAULT_DATA = REPO.parent / "shared" / "data" / "coach-v1"
DEFAULT_STYLES = ("popping", "locking", "anime")  # the paper's three
TEMPI = (70, 85, 100, 115, 130, 145, 160)
SEGMENT_S = 5.0  # FID_k segment length
PCA_COMPONENTS = 3  # the paper projects style embeddings to 3-D (Fig. 3)
CLASSIFIER_WINDOW_S = 4.0
WALTZ_MULTIPLES = (1 / 3, 0.5, 1.0, 2.0, 3.0)  # dance period / beat period accepted for music in 3/4
BATCH_WINDOWS = 256  # style-learner windows per forward pass (bounded memory)
LONG_DANCE_S = 180.0  # the generation-speed test: a 3-minute dance, features given


@dataclass(frozen=True)
class Counts:
    """How much is generated; ``--quick`` shrinks everything for a smoke run."""

    seeds: int = 3  # dances per held-out song and row
    songs_per_style: Optional[int] = None  # cap on held-out songs per music style (None = all)
    recognition_songs: int = 4  # held-out songs for the per-style generation
    recognition_seeds: int = 3  # seeds per song and style there
    tempi: tuple[int, ...] = TEMPI
    tempo_kinds: tuple[str, ...] = ("click", "drums")
    tempo_seconds: float = 25.0
    tempo_seeds: int = 6
    classifier_hop_s: float = 2.0  # hop of the classifier's training windows (train split)
    novelty_train_hop_s: float = 1 / 3  # hop of the training windows the novelty compares with
    figure_windows: int = 150  # real windows per style in Fig. 3 / Fig. 4 (subsampled)


QUICK = Counts(seeds=1, songs_per_style=1, recognition_songs=1, recognition_seeds=1, tempi=(85, 130),
               tempo_seconds=15.0, tempo_seeds=1, classifier_hop_s=4.0, novelty_train_hop_s=1.0, figure_windows=40)  # fmt: skip


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


@contextmanager
def timed(timings: dict[str, float], part: str):
    log(f"[{part}] ...")
    start = time.perf_counter()
    yield
    timings[part] = timings.get(part, 0.0) + time.perf_counter() - start
    log(f"[{part}] {timings[part]:.1f} s")


# ------------------------------------------------------------------------------------------- formatting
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


def pct(value: Any, digits: int = 1) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{100 * value:.{digits}f} %"


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(str(h) for h in headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def ratio_list(ratios: Sequence[float]) -> str:
    """ "1.00 x4, 2.01 x2": the per-dance period ratios, rounded, with counts."""
    values = sorted(fmt(r, 2) for r in ratios)
    return ", ".join(f"{v} x{values.count(v)}" if values.count(v) > 1 else v for v in dict.fromkeys(values))


def nanmean(values: Sequence[float]) -> float:
    values = np.asarray([v for v in values if v is not None], dtype=np.float64)
    return float(np.nanmean(values)) if values.size and np.isfinite(values).any() else float("nan")


def nanmedian(values: Sequence[float]) -> float:
    values = np.asarray([v for v in values if v is not None], dtype=np.float64)
    return float(np.nanmedian(values)) if values.size and np.isfinite(values).any() else float("nan")


def finite(value: Any) -> bool:
    return isinstance(value, (int, float, np.number)) and math.isfinite(value)


# ------------------------------------------------------------------------------------------- the models
def encoder_of(model):
    """The style encoder that embeds reference windows: a family's ``style_encoder``, or the model itself
    (GenDance before families held their encoder apart)."""
    return getattr(model, "style_encoder", None) or model


def embedding_dim(model) -> int:
    encoder = encoder_of(model)
    if hasattr(encoder, "embedding_dim"):
        return int(encoder.embedding_dim)
    return int(model.config.style_gru_units)


def style_fingerprint(model) -> str:
    """The fingerprint a style fitted with this model's encoder must carry to be accepted by the model."""
    accepted = getattr(model, "style_fingerprints", None)
    encoder_fp = getattr(encoder_of(model), "fingerprint", None)
    if accepted and encoder_fp not in accepted:
        return sorted(accepted)[0]
    return encoder_fp or model.fingerprint


@dataclass
class Entry:
    """One model under test, with the styles fitted on the train split with its own encoder."""

    label: str
    source: str
    model: Any
    trained_styles: Optional[tuple[str, ...]] = None  # None: the checkpoint does not say
    styles: dict[str, Style] = field(default_factory=dict)
    attention: dict[str, np.ndarray] = field(default_factory=dict)  # per style (N, H, P) train-split windows
    embeddings: dict[str, np.ndarray] = field(default_factory=dict)  # per style (N, D)
    pca: Any = None  # M.PCA of every train-split embedding, PCA_COMPONENTS axes

    def unseen(self, style: str) -> Optional[bool]:
        """True when the model never trained on ``style`` (None: unknown)."""
        return None if self.trained_styles is None else style not in self.trained_styles


def default_label(source: str) -> str:
    path = Path(source)
    if path.suffix == ".pt":
        return path.parent.name if path.stem == "model" else path.stem
    return path.name if path.is_dir() else str(source)


def load_entry(source: str, label: Optional[str]) -> Entry:
    model = load_model(source)
    extra = getattr(model, "extra", None) or {}
    trained = extra.get("styles")
    excluded = set(extra.get("excluded_styles") or [])
    trained_styles = tuple(s for s in trained if s not in excluded) if isinstance(trained, (list, tuple)) else None
    return Entry(label or default_label(source), str(source), model, trained_styles)


def window_embeddings(model, dances: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The style encoder on half-overlapping windows of every dance (T, 21, 2):
    (attention (N, H, P), embeddings (N, D)); dances shorter than one window give nothing."""
    encoder = encoder_of(model)
    windows = [motion_windows(np.asarray(d, np.float32), encoder.window_frames) for d in dances]
    windows = [w for w in windows if len(w)]
    if not windows:
        probe = encoder.style_attention(np.zeros((1, encoder.window_frames, 21, 2), np.float32))
        return np.zeros((0,) + probe[0].shape[1:]), np.zeros((0, probe[1].shape[1]))
    stacked = np.concatenate(windows)
    parts = [encoder.style_attention(stacked[i : i + BATCH_WINDOWS]) for i in range(0, len(stacked), BATCH_WINDOWS)]
    return np.concatenate([a for a, _ in parts]), np.concatenate([e for _, e in parts])


def fit_train_split_styles(entry: Entry, data: TrainingData) -> None:
    """Every style's Gaussian fitted on its TRAIN-split windows only, with the entry's own encoder (no
    held-out frame leaks in). A style the model never trained on is fitted the same way: from its clips."""
    fingerprint = style_fingerprint(entry.model)
    for name in data.styles:
        if entry.unseen(name):
            fit_unseen_style(entry, data, name)
            continue
        att, emb = window_embeddings(entry.model, [c.model_poses()[: c.train_end] for c in data.by_style[name]])
        if len(att) == 0:
            log(f"warning: style {name} has no train-split window of {encoder_of(entry.model).window_frames} frames; not fitted")
            continue
        entry.styles[name] = fit_style(att, name, fingerprint, emb, description="train split of the coach pack")
        entry.attention[name], entry.embeddings[name] = att, emb
    entry.pca = M.fit_pca(np.concatenate(list(entry.embeddings.values())), PCA_COMPONENTS)


def fit_unseen_style(entry: Entry, data: TrainingData, name: str) -> None:
    """A style the model never trained on, fitted the way a user does: ``choreo.api.fit_style`` on clip
    files (each clip's train split written as a model-space .npy), so that families which dance the
    user's own moves (the motion graph) find the clips through the style file, as they would for a user."""
    import atexit
    import shutil
    import tempfile

    from choreo.api import fit_style as fit_from_clips

    folder = Path(tempfile.mkdtemp(prefix=f"choreo-eval-{name}-"))
    # The style file names these clips, and the motion graph reads them when it dances the style: they stay
    # while this process runs, and go when it ends (tests and evaluations left one folder per run in TMPDIR).
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    paths = []
    for clip in data.by_style[name]:
        path = folder / f"{Path(clip.name).name}.npy"
        np.save(path, clip.model_poses()[: clip.train_end])
        paths.append(path)
    style, failures = fit_from_clips(paths, name, model=entry.model, description="train split of the coach pack, fitted from clip files")
    for path, reason in failures:
        log(f"warning: {path}: {reason}")
    entry.styles[name] = style
    att, emb = window_embeddings(entry.model, [c.model_poses()[: c.train_end] for c in data.by_style[name]])
    entry.attention[name], entry.embeddings[name] = att, emb


def generate_unstyled(model, music: MusicFeatures, seed: int) -> np.ndarray:
    """The "no style embedding" dance: the generator itself with a zero style embedding (its own initial
    pose for the seed); both the families' interface ``generate(music, embedding, *, seed)`` and the
    older GenDance ``generate(features, beat_times, embedding, seed=...)`` are served."""
    zeros = np.zeros(embedding_dim(model), np.float32)
    parameters = list(inspect.signature(model.generate).parameters)
    if parameters and parameters[0] == "music":
        return np.asarray(model.generate(music, zeros, seed=seed), np.float32)
    return np.asarray(model.generate(music.features, music.beat_times, zeros, seed=seed), np.float32)


# ------------------------------------------------------------------------------------------- songs
@dataclass
class Song:
    """One held-out song: the test split of a clip with real audio."""

    name: str
    style: str
    real: np.ndarray  # (T, 21, 2) the held-out real dance, model space
    music: MusicFeatures  # features (T, 36) sliced to the split, beats re-based to its frame 0
    clip: Clip


def held_out_beats(clip: Clip) -> np.ndarray:
    """The clip's beat times re-based to the first frame of its test split (2 s of margin kept)."""
    lo, hi = clip.frames("test")
    beats = np.asarray(clip.beat_times if clip.beat_times is not None else [], np.float64) - lo / FPS
    return beats[(beats > -2.0) & (beats < (hi - lo) / FPS + 2.0)]


def held_out_song(clip: Clip) -> Song:
    lo, hi = clip.frames("test")
    n = hi - lo
    beats = held_out_beats(clip)
    period = M.beat_period(beats[(beats >= 0) & (beats <= n / FPS)])
    music = MusicFeatures(
        features=np.ascontiguousarray(clip.features[lo:hi], dtype=np.float32), beat_times=beats,
        tempo=60.0 / period if period > 0 else 0.0, duration=n / FPS,
    )  # fmt: skip
    return Song(clip.name, clip.style, clip.model_poses()[lo:hi].astype(np.float32), music, clip)


def sub_rng(seed: int, *keys: str) -> np.random.Generator:
    """A random generator of its own for one purpose (``keys`` name it, e.g. a row): what one row draws
    does not depend on which other rows or models are in the run."""
    return np.random.default_rng([abs(int(seed))] + [zlib.crc32(k.encode()) for k in keys])


def dance_seed(base: int, song_index: int, k: int) -> int:
    return int(base) * 100_000 + song_index * 100 + k


def random_train_window(data: TrainingData, style: str, length: int, rng: np.random.Generator,
                        shorter: bool = False) -> Optional[np.ndarray]:  # fmt: skip
    """A random train-split real window of ``style`` with ``length`` frames (None: no clip is that long;
    with ``shorter``, then as long as the style's longest train split instead)."""
    clips = data.by_style.get(style, [])
    if shorter and clips:
        length = min(length, max(c.train_end for c in clips))
    pool = [c for c in clips if c.train_end >= length]
    if not pool or length < 2:
        return None
    clip = pool[int(rng.integers(len(pool)))]
    start = int(rng.integers(0, clip.train_end - length + 1))
    return clip.model_poses()[start : start + length].astype(np.float32)


# ------------------------------------------------------------------------------------------- scoring
def segments(dances: Sequence[np.ndarray], length: int) -> list[np.ndarray]:
    """Non-overlapping segments of ``length`` frames of every dance (a shorter dance gives none)."""
    return [w for d in dances for w in M.cut_windows(d, length, keep_short=False)]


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


def style_scores(entry: Entry, embeddings: dict[str, np.ndarray]) -> dict:
    """Paper Eq. 7 per style in the entry's PCA space (consistency: these vs the coach's train-split
    windows of the style; diversity: these vs themselves) and their mean over styles."""
    per_style = {}
    for style, emb in embeddings.items():
        if style not in entry.embeddings or len(emb) == 0:
            continue
        per_style[style] = {
            "consistency": M.style_distance(emb, entry.embeddings[style], entry.pca, same_set=False),
            "diversity": M.style_distance(emb, emb, entry.pca, same_set=True) if len(emb) >= 2 else float("nan"),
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


def swing_of(poses: np.ndarray, beat_times: np.ndarray) -> float:
    """The beat-folded speed swing of a dance on its song's beat grid (beats before frame 0 and after the
    end are kept: they put the dance's first and last frames on the grid)."""
    return M.speed_swing(poses, np.asarray(beat_times, np.float64))
