"""Issue 19's measures of "one dancer, not a collage", per style, for one or more models, on held-out music.

    python benchmarks/evaluate_motion.py [--model default] [--model RUN/model.pt --label mine]
        [--seeds 0 1 2] [--songs 8] [--styles waltz rumba ...] [--data ../shared/data/coach-v1]
        [--cache DIR] [--out results.json] [--quick] [--force]

Held-out music, fitted styles and real windows come from ``benchmarks/choreo_eval`` (the helpers of
``evaluate_model.py``): the last 20 % of every pack clip with real audio is a held-out song
(``choreo_eval.common.held_out_song``), ``--songs`` of them round robin over the music styles, longest
first (``sections.recognition_songs``); each model's styles are fitted on train-split windows only with its
own encoder (``common.fit_train_split_styles``). For every model, style, song and seed a dance is made with
``choreo.api.generate``; every measure is from :mod:`choreo.metrics.naturalness`:

- two-sample accuracy: 1-s windows of the style's generated dances against its held-out real windows
  (grouped cross-validation by dance; 0.5 = indistinguishable), beside the real-vs-real anchor (the style's
  train split against its held-out split); per model also pooled over every style (one classifier);
- join acceleration ratio (near a join / inside a move; median over dances) and the share of joins whose
  torso, thigh or shin changes its full length by more than 10 % (pooled over joins), each beside the real
  anchor: the style's whole model-space clips cut at pseudo-joins (every 2 beats of their beat grid, or of
  ``bank.motion_beat_grid`` for clips without music, where graph-v1 would cut them);
- planted-foot speed in cm/s (0.5 m torso) of the dance as generated (with any travel), beside the style's
  real 3D clips WITH their travel (raw keypoints, front view, in torso lengths) and the same clips in model
  space (travel removed: what a bank of model-space clips replays);
- one-frame spikes and swaps per minute, generated and real (raw clips), pooled over minutes;
- hip travel (path of the 1-s smoothed MidHip x) in m/min, generated and real raw clips (3D and 2D,
  with travel), and the generated dances' largest |x| of the hip (torso lengths; in a 4:3 frame fitted to
  a standing dancer while <= 2.2);
- loud/quiet speed ratio (mean joint speed in the quietest quarter of the song over its loudest quarter),
  median over dances on songs with >= 6 dB of contrast, beside the real held-out dance on the same songs.

Joins: ``dance.metadata["joins"]`` when the generator gives them; otherwise every 2 beats of
``choreo.generators.graph.song_beat_grid(beats, T, 110)``, where graph-v1 joins its moves.
Markdown tables go to stdout, progress to stderr, every number to ``--out`` (JSON).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the choreo_eval parts beside this script

from choreo_eval import sections as S  # noqa: E402
from choreo_eval.common import (  # noqa: E402
    DEFAULT_DATA, Counts, Song, clean, dance_seed, fit_train_split_styles, fmt, load_entry, log, markdown_table,
    nanmedian, pct, timed,
)  # fmt: skip

from choreo import skeleton  # noqa: E402
from choreo.api import generate  # noqa: E402
from choreo.audio import RMS, MusicFeatures  # noqa: E402
from choreo.generators.gendance.config import TrainConfig  # noqa: E402
from choreo.constants import FPS  # noqa: E402
from choreo.data import TrainingData, list_sources  # noqa: E402
from choreo.errors import ChoreoError  # noqa: E402
from choreo.generators.bank import motion_beat_grid  # noqa: E402
from choreo.generators.graph import song_beat_grid  # noqa: E402
from choreo.io_utils import check_writable, save_json  # noqa: E402
from choreo.metrics import naturalness as N  # noqa: E402
from choreo.motion_io import read_motion  # noqa: E402

GRAPH_STEP_BEATS, GRAPH_DEFAULT_BPM = 2, 110.0  # graph-v1's GraphConfig.step_beats and default_bpm
BONE_THRESHOLD = 0.10
QUICK_STYLES, QUICK_SONGS, QUICK_SECONDS = ("popping", "waltz"), 2, 12.0
M_PER_TORSO = N.CM_PER_TORSO / 100.0


def parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", action="append", help="a model (.pt or registry name); repeat for more (default: default)")
    parser.add_argument("--label", action="append", default=[], help="the name of each --model, in order")
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="dance seeds per song (default 0 1 2; quick 0)")
    parser.add_argument("--songs", type=int, default=None, help="held-out songs per style (default 8; quick 2)")
    parser.add_argument("--styles", nargs="+", default=None, help="styles to measure (default: every style of the pack)")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the coach pack (default ../shared/data/coach-v1)")
    parser.add_argument("--cache", type=Path, default=None, help="music feature cache folder (choreo.data)")
    parser.add_argument("--out", type=Path, default=None, help="write every number here (JSON)")
    parser.add_argument("--quick", action="store_true", help=f"a smoke run: styles {' '.join(QUICK_STYLES)}, "
                        f"{QUICK_SONGS} songs cut to {QUICK_SECONDS:.0f} s, one seed")  # fmt: skip
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--force", action="store_true", help="overwrite --out")
    args = parser.parse_args(argv)
    args.model = args.model or ["default"]
    if len(args.label) > len(args.model):
        parser.error(f"{len(args.label)} --label for {len(args.model)} --model")
    args.seeds = args.seeds if args.seeds is not None else ([0] if args.quick else [0, 1, 2])
    args.songs = args.songs if args.songs is not None else (QUICK_SONGS if args.quick else 8)
    return args


# ------------------------------------------------------------------------------------------- inputs
def shortened(song: Song, seconds: float) -> Song:
    """The first ``seconds`` of a held-out song (its real dance and music features; beats kept within)."""
    n = min(len(song.real), int(round(seconds * FPS)))
    beats = song.music.beat_times[song.music.beat_times < n / FPS + 2.0]
    music = MusicFeatures(features=np.ascontiguousarray(song.music.features[:n]), beat_times=beats,
                          tempo=song.music.tempo, duration=n / FPS)  # fmt: skip
    return replace(song, real=song.real[:n], music=music)


def graph_joins(beat_times: np.ndarray, n_frames: int) -> np.ndarray:
    """Where graph-v1 joins its moves: the first frame of every step of ``GRAPH_STEP_BEATS`` beats of the
    song's beat grid (``song_beat_grid``, its fill-in and extension of the music's beats), frame 0 excluded."""
    grid = song_beat_grid(beat_times, n_frames, GRAPH_DEFAULT_BPM)
    starts = np.round(grid[::GRAPH_STEP_BEATS] * FPS).astype(np.int64)
    return np.unique(starts[(starts > 0) & (starts < n_frames)])


def dance_joins(dance, beat_times: np.ndarray) -> tuple[np.ndarray, str]:
    """(join frames, where they came from): the generator's own ``metadata["joins"]``, else graph-v1's grid."""
    joins = (dance.metadata or {}).get("joins")
    if joins is not None:
        return np.asarray(joins, np.int64), "metadata"
    return graph_joins(beat_times, len(dance.poses)), "graph grid"


def raw_clip(path: Path) -> tuple[np.ndarray, int]:
    """A pack clip WITH its travel: front view of the raw keypoints (3D projected), missing joints filled,
    divided by its median torso length. -> ((T, 21, 2) torso lengths, dims of the source)."""
    motion = read_motion(path)
    if motion.joints3d is not None:
        poses, dims = skeleton.project(skeleton.fill_missing(motion.joints3d, motion.confidence)), 3
    else:
        poses, dims = skeleton.fill_missing(motion.poses, motion.confidence), 2
    return (poses / skeleton.torso_length(poses)).astype(np.float64), dims


# ------------------------------------------------------------------------------------------- measures
def pooled_glitches(dances: Sequence[np.ndarray]) -> dict:
    """One-frame spikes and swaps per minute over all ``dances`` together (events / total minutes)."""
    rows = [N.spikes_per_minute(d) for d in dances if len(d) >= 3]
    minutes = sum(r["minutes"] for r in rows)
    if minutes <= 0:
        return {"spikes": float("nan"), "swaps": float("nan"), "events": float("nan"), "minutes": 0.0}
    return {k: sum(r[k] * r["minutes"] for r in rows) / minutes for k in ("spikes", "swaps", "events")} | {"minutes": minutes}


def joins_summary(items: Sequence[tuple[np.ndarray, np.ndarray]]) -> dict:
    """Join acceleration ratio (median over dances) and bone changes (pooled over joins) of (poses, joins)."""
    ratios = [N.join_acceleration_ratio(p, j) for p, j in items]
    changes = np.concatenate([N.join_bone_changes(p, j) for p, j in items]) if items else np.zeros(0)
    changes = changes[np.isfinite(changes)]
    return {
        "accel_ratio": nanmedian(ratios), "accel_ratios": ratios, "joins": int(len(changes)),
        "bone_share_above": float(np.mean(changes > BONE_THRESHOLD)) if len(changes) else float("nan"),
        "bone_max": float(changes.max()) if len(changes) else float("nan"),
        "bone_median": float(np.median(changes)) if len(changes) else float("nan"),
    }  # fmt: skip


def loud_quiet(items: Sequence[tuple[np.ndarray, np.ndarray]]) -> dict:
    """loud_quiet_speed_ratio of every (poses, rms): the median ratio over the dances whose song passes the
    contrast guard, and how many did."""
    rows = [N.loud_quiet_speed_ratio(p, r) for p, r in items]
    ratios = [r["ratio"] for r in rows if np.isfinite(r["ratio"])]
    return {"ratio": nanmedian(ratios), "dances": len(ratios), "of": len(rows), "rows": rows,
            "ratio_unguarded": nanmedian([r["quiet_speed"] / r["loud_speed"] for r in rows if r["loud_speed"] > 0])}


def real_references(data: TrainingData, style: str, songs: Sequence[Song], raw: dict[str, tuple[np.ndarray, int]]) -> dict:
    """Everything real of one style that the generated dances are set beside (``songs``: every held-out song,
    whose real dances of this style give the loud/quiet anchor)."""
    clips = data.by_style[style]
    held_out = [c.model_poses()[c.train_end :] for c in clips]
    train = [c.model_poses()[: c.train_end] for c in clips]
    details: dict = {}
    out: dict[str, Any] = {"clips": [c.name for c in clips]}
    names = [c.name for c in clips]  # one clip's two splits in one fold
    out["two_sample"] = N.two_sample_accuracy(train, held_out, groups=(names, names), details=details)
    out["two_sample_details"] = details
    items = []
    for clip in clips:
        poses = clip.model_poses()
        grid = clip.beat_times if clip.has_beats else motion_beat_grid(poses)
        items.append((poses, N.pseudo_joins(len(poses), grid, every_beats=GRAPH_STEP_BEATS)))
    out["joins"] = joins_summary(items)
    mine = [raw[c.name] for c in clips if c.name in raw]
    three_d = [p for p, dims in mine if dims == 3]
    out["feet_raw_3d"] = nanmedian([N.planted_foot_speed(p) for p in three_d])
    out["feet_model_3d"] = nanmedian([N.planted_foot_speed(c.model_poses()) for c in clips if c.name in raw and raw[c.name][1] == 3])
    out["clips_3d"] = len(three_d)
    out["glitches_raw"] = pooled_glitches([p for p, _ in mine])
    travel = [N.hip_travel(p, centre=None) for p, _ in mine]
    minutes = [len(p) / FPS / 60 for p, _ in mine]
    out["travel_per_minute"] = (float(np.dot([t["per_minute"] for t in travel], minutes) / sum(minutes)) if minutes else float("nan"))
    out["travel_range_median"] = nanmedian([t["range"] for t in travel])
    out["loud_quiet"] = loud_quiet([(s.real, s.music.features[:, RMS]) for s in songs if s.style == style])
    recurring = [N.recurring_steps(c.model_poses(), c.beat_times) for c in clips if c.has_beats]
    out["recurring"] = float(np.nanmean(recurring)) if np.isfinite(recurring).any() else float("nan")
    out["recurring_clips"] = int(np.isfinite(recurring).sum())
    return out


def generated_measures(entry, style: str, songs: Sequence[Song], seeds: Sequence[int], held_out: Sequence[np.ndarray]) -> tuple[dict, list]:
    """Dances of ``style`` on every song and seed, and their measures. -> (summary, the dances)."""
    dances, song_of, rows, join_items, rms_items, sources = [], [], [], [], [], set()
    for i, song in enumerate(songs):
        for seed in seeds:
            s = dance_seed(seed, i, 0)
            dance = generate(song.name, entry.styles[style], model=entry.model, seed=s, music=song.music)
            poses = np.asarray(dance.poses, np.float64)
            joins, source = dance_joins(dance, song.music.beat_times)
            sources.add(source)
            dances.append(poses)
            song_of.append(song.name)
            join_items.append((poses, joins))
            rms_items.append((poses, song.music.features[:, RMS]))
            travel = N.hip_travel(poses)
            rows.append({"song": song.name, "seed": s, "frames": len(poses), "joins": int(len(joins)),
                         "feet": N.planted_foot_speed(poses), "travel": travel,
                         "recurring": N.recurring_steps(poses, song.music.beat_times)})  # fmt: skip
    details: dict = {}
    held_names = [f"real {k}" for k in range(len(held_out))]  # the dances of one song (its seeds) in one fold
    accuracy = N.two_sample_accuracy(dances, held_out, groups=(song_of, held_names), details=details)
    summary: dict[str, Any] = {"two_sample": accuracy, "two_sample_details": details}
    summary["joins"] = joins_summary(join_items)
    summary["join_source"] = sorted(sources)
    summary["feet"] = nanmedian([r["feet"] for r in rows])
    summary["glitches"] = pooled_glitches(dances)
    minutes = np.array([r["frames"] / FPS / 60 for r in rows])
    summary["travel_per_minute"] = float(np.dot([r["travel"]["per_minute"] for r in rows], minutes) / minutes.sum()) if rows else float("nan")
    summary["max_abs_x"] = float(max((r["travel"]["max_abs_x"] for r in rows), default=float("nan")))
    summary["in_frame_share"] = float(np.mean([r["travel"]["in_frame"] for r in rows])) if rows else float("nan")
    summary["loud_quiet"] = loud_quiet(rms_items)
    summary["recurring"] = float(np.nanmean([r["recurring"] for r in rows])) if rows else float("nan")
    summary["dances"] = rows
    return summary, dances, song_of


# ------------------------------------------------------------------------------------------- run
def run(args: argparse.Namespace) -> dict:
    torch.set_num_threads(max(1, args.threads))
    timings: dict[str, float] = {}
    results: dict[str, Any] = {"settings": {"models": args.model, "seeds": args.seeds, "songs": args.songs, "quick": bool(args.quick),
                                            "data": str(args.data), "bone_threshold": BONE_THRESHOLD}}  # fmt: skip
    with timed(timings, "load models and data"):
        labels = list(args.label) + [None] * (len(args.model) - len(args.label))
        entries = [load_entry(source, label) for source, label in zip(args.model, labels)]
        if len({e.label for e in entries}) < len(entries):
            raise ChoreoError("two models share a name: give each --model its own --label")
        train_values = dict(getattr(entries[0].model, "extra", {}).get("train_config") or {})
        config = TrainConfig.from_dict(train_values) if train_values else TrainConfig()
        config = replace(config, yaw_degrees=(0.0,))  # the front view only
        data = TrainingData(args.data, config, cache_dir=args.cache)
        styles = list(args.styles or (QUICK_STYLES if args.quick else data.styles))
        unknown = [s for s in styles if s not in data.styles]
        if unknown:
            raise ChoreoError(f"--styles {', '.join(unknown)}: not a style of {args.data} ({', '.join(data.styles)})")
    with timed(timings, "fit train-split styles"):
        for entry in entries:
            fit_train_split_styles(entry, data)
    with timed(timings, "held-out songs and real references"):
        every_song = S.choose_songs(data, Counts())
        songs = S.recognition_songs(every_song, args.songs)
        if not songs:
            raise ChoreoError(f"{args.data}: no clip with real audio and beats: no held-out song")
        if args.quick:
            songs = [shortened(s, QUICK_SECONDS) for s in songs]
        results["songs"] = [{"name": s.name, "style": s.style, "seconds": len(s.real) / FPS} for s in songs]
        names = {c.name for c in data.clips if c.style in styles}
        raw = {src.name: raw_clip(src.motion_path) for src in list_sources(args.data) if src.name in names}
        real = {style: real_references(data, style, every_song, raw) for style in styles}
        results["real"] = real
    results["models"] = {}
    for entry in entries:
        with timed(timings, f"{entry.label}: generate and measure"):
            per_style, every_dance, every_song_name, every_real = {}, [], [], []
            for style in styles:
                if style not in entry.styles:
                    log(f"warning: {entry.label} has no style {style}")
                    continue
                held_out = [c.model_poses()[c.train_end :] for c in data.by_style[style]]
                per_style[style], dances, song_of = generated_measures(entry, style, songs, args.seeds, held_out)
                every_dance += dances
                every_song_name += song_of
                every_real += held_out
                log(f"  {style}: two-sample {fmt(per_style[style]['two_sample'], 2)}")
            pooled_details: dict = {}
            pooled = N.two_sample_accuracy(every_dance, every_real, groups=(every_song_name, [f"real {k}" for k in range(len(every_real))]),
                                           details=pooled_details)  # fmt: skip
            results["models"][entry.label] = {
                "source": entry.source, "family": getattr(entry.model, "family", "?"), "per_style": per_style,
                "two_sample_pooled": pooled, "two_sample_pooled_details": pooled_details,
                "two_sample_mean_of_styles": float(np.nanmean([v["two_sample"] for v in per_style.values()])) if per_style else float("nan"),
            }  # fmt: skip
    results["timings_s"] = timings
    return results


# ------------------------------------------------------------------------------------------- tables
def cm(value: Any) -> str:
    return fmt(value * N.CM_PER_TORSO if value is not None and np.isfinite(value) else None, 1)


def lq(summary: dict) -> str:
    return f"{fmt(summary['ratio'], 2)} ({summary['dances']}/{summary['of']})"


def print_tables(results: dict) -> None:
    real = results["real"]
    settings = results["settings"]
    listed = ", ".join(f"{s['name']} {s['seconds']:.0f} s" for s in results["songs"])
    quick = "; QUICK" if settings["quick"] else ""
    print(f"Held-out songs: {len(results['songs'])} ({listed}); seeds {' '.join(map(str, settings['seeds']))}{quick}.\n")
    for label, model in results["models"].items():
        joins = sorted({s for v in model["per_style"].values() for s in v["join_source"]})
        print(f"### {label} ({model['family']}): joins from {', '.join(joins)}\n")
        print(f"Two-sample accuracy pooled over styles (one classifier): **{fmt(model['two_sample_pooled'], 3)}**; "
              f"mean of the styles: {fmt(model['two_sample_mean_of_styles'], 3)}.\n")  # fmt: skip
        rows = []
        for style, g in model["per_style"].items():
            r = real[style]
            rows.append([style, fmt(g["two_sample"], 2), fmt(r["two_sample"], 2), fmt(g["joins"]["accel_ratio"], 2),
                         fmt(r["joins"]["accel_ratio"], 2), pct(g["joins"]["bone_share_above"], 0), pct(r["joins"]["bone_share_above"], 0),
                         fmt(g["joins"]["bone_max"], 2), g["joins"]["joins"]])  # fmt: skip
        print(markdown_table(["style", "2-sample acc", "real vs real", "join accel ratio", "real (pseudo-joins)",
                              "joins bone >10 %", "real", "max bone change", "joins"], rows))  # fmt: skip
        print()
        rows = []
        for style, g in model["per_style"].items():
            r = real[style]
            rows.append([style, cm(g["feet"]), cm(r["feet_raw_3d"]), cm(r["feet_model_3d"]), fmt(g["glitches"]["events"], 2),
                         fmt(r["glitches_raw"]["events"], 2), fmt(g["travel_per_minute"] * M_PER_TORSO, 2),
                         fmt(r["travel_per_minute"] * M_PER_TORSO, 2), fmt(g["max_abs_x"], 2), pct(g["in_frame_share"], 0),
                         lq(g["loud_quiet"]), lq(r["loud_quiet"]), fmt(g.get("recurring"), 2),
                         f"{fmt(r.get('recurring'), 2)} ({r.get('recurring_clips', 0)})"])  # fmt: skip
        print(markdown_table(["style", "planted foot cm/s", "real 3D, with travel", "real 3D, model space", "spikes/min",
                              "real", "hip travel m/min", "real", "max abs hip x (torso)", "in frame",
                              "quiet/loud speed (songs)", "real", "recurring steps", "real (clips)"], rows))  # fmt: skip
        print()
    print("Reading: 2-sample acc 0.5 = generated windows cannot be told from held-out real ones. Join accel ratio = mean "
          "joint acceleration within 3 frames of a join over that farther than 6 frames from any (re-centred). Bone change = "
          "95th-percentile length of torso, thighs and shins over 1 s before vs after a join. Feet: median horizontal speed of "
          "planted foot points, dance as generated (with travel), 0.5 m torso. Travel: path of the 1-s smoothed hip x. "
          "Quiet/loud: median over dances on songs with >= 6 dB loud/quiet contrast (counted in brackets). Recurring steps: "
          "of the 8 two-beat steps after each, how many repeat it (RMS < 0.15 torso), mean; real: the style's whole clips "
          "with beats (counted in brackets).")  # fmt: skip


def main(argv: Optional[Sequence[str]] = None) -> dict:
    args = parse_args(argv)
    if args.out is not None:
        check_writable(args.out, args.force)
    try:
        results = run(args)
    except ChoreoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    if args.out is not None:
        save_json(args.out, clean(results), force=args.force)
    print_tables(results)
    return results


if __name__ == "__main__":
    main()
