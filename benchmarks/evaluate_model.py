"""Evaluation tables for the README: one or more models beside real dances and a simple baseline.

    python benchmarks/evaluate_model.py --model gendance-v2 --model RUN/model.pt [--label v2 --label mine]
        [--fit-styles-from-clips locking] [--data ../shared/data/coach-v1] [--cache DIR] [--out-dir results]
        [--seed 0] [--quick] [--force]

Every model is measured on the same held-out songs with the same seeds, beside the same ``real`` and
``baseline`` rows, and one table holds a row per model. The held-out split is the last 20 % of every
clip of the coach pack (``choreo.data.split_point``), which training never sees. Each model gets its
own styles, fitted on train-split windows only with its own style encoder; a style the model never
trained on (``--fit-styles-from-clips STYLE``, or any style its checkpoint does not list) is fitted
the same way, from its train-split clips, and reported in the leave-one-style-out table.

1. Held-out music: the test split of every clip with real audio, its music features sliced to the split
   and its beats re-based. Rows: ``real`` (the held-out dance on its own music), per model ``LABEL``
   (``choreo.api.generate`` in the clip's style) and ``LABEL, no style embedding`` (the generator
   itself with a zero style embedding), ``baseline`` (a random train-split real window of the same style
   and length). Metrics: BAS own / shifted beats / gain (Bailando direction, sigma 50 ms) with a 95 %
   bootstrap interval over songs, tempo following, beat-folded speed swing, FID_k and Div_k on 5-s
   kinetic segments (z-scored with the held-out segments of every clip), bone-length CV, jitter,
   frozen share, novelty (2-s windows vs the nearest training window, over held-out real windows) and
   paper Eq. 7 style consistency / diversity in a 3-D PCA of the model's embeddings.
2. Every style: dances for every style on a few held-out songs, per model. Recognition by an independent
   classifier (``choreo.metrics.StyleClassifier``, trained on real train-split windows only) against its
   accuracy on held-out real windows; FID_k per style vs the baseline's (and the median style); novelty,
   swing and frozen share (max over dances, per seed) per style; Style_c / Style_d vs real.
3. Tempo following: click tracks and drum loops from 70 to 160 BPM, dances for popping, locking, anime.
4. Generation speed: one 3-minute dance from held-out features. Pictures: ``style-pca.png`` (paper
   Fig. 3), ``style-attention.png`` (Fig. 4) and ``sheet-<style>.png`` of the first model;
   ``<label>-sheet-<style>.png`` of the others.
5. Issue 10's targets per model: the measured value and met yes / **no**.

Markdown tables go to stdout, progress and warnings to stderr; ``OUT/results.json`` holds every number.
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the choreo_eval parts beside this script

from choreo_eval import sections as S  # noqa: E402
from choreo_eval.common import (  # noqa: E402
    DEFAULT_DATA, DEFAULT_STYLES, PCA_COMPONENTS, QUICK, SEGMENT_S, TEMPI, Counts, clean, fit_train_split_styles,
    load_entry, log, sub_rng, timed,
)  # fmt: skip
from choreo_eval.tables import loso_reference, print_tables, targets  # noqa: E402

from choreo.generators.gendance.config import TrainConfig  # noqa: E402
from choreo.constants import FPS  # noqa: E402
from choreo.data import TrainingData  # noqa: E402
from choreo.errors import ChoreoError  # noqa: E402
from choreo.figures import attention_figure, pca_figure, write_png  # noqa: E402
from choreo.io_utils import check_writable, save_json  # noqa: E402
from choreo.video import render_sheet  # noqa: E402


def parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", action="append", required=True, help="a model to evaluate (.pt or registry name); repeat for more rows")
    parser.add_argument("--label", action="append", default=[], help="the row name of each --model, in order (default: its name)")
    parser.add_argument("--ablation-model", help="shorthand for one more --model labelled '<first label>, no contrastive'")
    parser.add_argument("--fit-styles-from-clips", action="append", default=[], metavar="STYLE",
                        help="a style some model never trained on: fitted from its train-split clips and reported "
                             "beside the first model that did train on it (default: every style a checkpoint does not list)")  # fmt: skip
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
    args = parser.parse_args(argv)
    if len(args.label) > len(args.model):
        parser.error(f"{len(args.label)} --label for {len(args.model)} --model")
    return args


def slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", label).strip("-") or "model"


def output_paths(out_dir: Path, labels: Sequence[str], styles: Sequence[str]) -> dict[str, Path]:
    paths = {"results": out_dir / "results.json", "pca": out_dir / "style-pca.png", "attention": out_dir / "style-attention.png"}
    for i, label in enumerate(labels):
        prefix = "" if i == 0 else f"{slug(label)}-"
        paths.update({f"sheet-{label}-{s}": out_dir / f"{prefix}sheet-{s}.png" for s in styles})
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
    sources = list(args.model) + ([args.ablation_model] if args.ablation_model else [])
    results: dict[str, Any] = {"settings": {**asdict(counts), "quick": bool(args.quick), "seed": args.seed, "models": sources,
                                            "data": str(args.data), "segment_s": SEGMENT_S, "pca_components": PCA_COMPONENTS}}  # fmt: skip

    # ---------------------------------------------------------------- models, data, train-split styles
    with timed(timings, "load models and data"):
        labels = list(args.label) + [None] * (len(args.model) - len(args.label))
        entries = [load_entry(source, label) for source, label in zip(args.model, labels)]
        if args.ablation_model:
            entries.append(load_entry(args.ablation_model, f"{entries[0].label}, no contrastive"))
        if len({e.label for e in entries}) < len(entries):
            raise ChoreoError("two models share a row name: give each --model its own --label")
        train_values = dict(getattr(entries[0].model, "extra", {}).get("train_config") or {})
        config = TrainConfig.from_dict(train_values) if train_values else TrainConfig()
        config = replace(config, yaw_degrees=(0.0,))  # evaluation reads the front view only
        for entry in entries[1:]:
            other = dict(getattr(entry.model, "extra", {}).get("train_config") or {})
            for key in ("test_fraction", "align_dwm"):
                if key in other and other[key] != getattr(config, key):
                    log(f"warning: {entry.label} was trained with {key}={other[key]} (first model: {getattr(config, key)})")
        data = TrainingData(args.data, config, cache_dir=args.cache)
        default_styles = [s for s in DEFAULT_STYLES if s in data.styles]
        paths = output_paths(args.out_dir, [e.label for e in entries], default_styles)
        for path in paths.values():  # fail now, not after ten minutes of work
            check_writable(path, args.force)
        unknown = [s for s in args.fit_styles_from_clips if s not in data.styles]
        if unknown:
            raise ChoreoError(f"--fit-styles-from-clips {', '.join(unknown)}: not a style of {args.data} ({', '.join(data.styles)})")
    with timed(timings, "fit train-split styles"):
        for entry in entries:
            fit_train_split_styles(entry, data)
        refs = S.References(data, counts)
    results["data"] = data.summary()
    results["models"] = [{"label": e.label, "source": e.source, "family": getattr(e.model, "family", "gendance"),
                          "trained_styles": list(e.trained_styles) if e.trained_styles is not None else None,
                          "styles": {s: st.n_windows for s, st in e.styles.items()}} for e in entries]  # fmt: skip

    # ---------------------------------------------------------------- held-out music
    with timed(timings, "held-out music: generate"):
        songs = S.choose_songs(data, counts)
        if not songs:
            raise ChoreoError(f"{args.data}: no clip with real audio and beats: nothing to evaluate on held-out music")
        rows = S.held_out_rows(entries, songs, data, counts, args.seed)
        results["held_out_songs"] = [{"name": s.name, "style": s.style, "seconds": len(s.real) / FPS,
                                      "beats": int(((s.music.beat_times >= 0) & (s.music.beat_times <= len(s.real) / FPS)).sum()),
                                      "tempo_bpm": s.music.tempo} for s in songs]  # fmt: skip
    with timed(timings, "held-out music: metrics"):
        results["held_out"] = S.held_out_metrics(rows, songs, entries, refs, args.seed, counts.seeds)

    # ---------------------------------------------------------------- every style
    with timed(timings, "every style: classifier"):
        classifier, results["recognition"] = S.fit_classifier(data, counts, args.seed)
    with timed(timings, "every style: generate and score"):
        chosen = S.recognition_songs(songs, counts.recognition_songs)
        results["every_style"], generated = S.every_style(entries, chosen, data, classifier, refs, counts, args.seed)

    # ---------------------------------------------------------------- styles fitted from clips
    loso_styles = list(dict.fromkeys(args.fit_styles_from_clips + [s for e in entries for s in data.styles if e.unseen(s)]))
    loso: dict[str, Any] = {"styles": loso_styles, "rows": {}}
    for entry in entries:
        for style in loso_styles:
            m = results["every_style"]["models"][entry.label]
            if style not in m["per_style"]:
                continue
            reference = None if entry.unseen(style) is False else loso_reference(results, style, entry.label)
            ref_value = results["every_style"]["models"][reference]["windows"].get(style) if reference else None
            loso["rows"].setdefault(entry.label, {})[style] = {
                "unseen": entry.unseen(style), "recognition": m["windows"].get(style), "recognition_dances": m["dances"].get(style),
                "reference": reference, "reference_recognition": ref_value,
            }  # fmt: skip
    results["loso"] = loso

    # ---------------------------------------------------------------- tempo following, speed
    with timed(timings, "tempo following"):
        tracks = S.tempo_tracks(counts, args.seed)
        results["tempo"] = {e.label: S.tempo_following(e, tracks, default_styles, counts, args.seed) for e in entries}
    with timed(timings, "generation speed"):
        music = S.long_dance_music(songs)
        style = default_styles[0] if default_styles else data.styles[0]
        results["speed"] = {e.label: S.generation_speed(e, music, style, args.seed) for e in entries}

    # ---------------------------------------------------------------- pictures
    with timed(timings, "pictures"):
        first, rng = entries[0], sub_rng(args.seed, "figures")
        figure_embeddings, figure_attention = {}, {}
        for style in first.styles:
            n = len(first.embeddings[style])
            keep = np.sort(rng.permutation(n)[: counts.figure_windows])
            figure_embeddings[style], figure_attention[style] = first.embeddings[style][keep], first.attention[style][keep]
        write_png(paths["pca"], pca_figure(figure_embeddings, title=f"{first.label}: style embeddings of real train-split windows (PCA)"), force=args.force)
        write_png(paths["attention"], attention_figure(figure_attention, title=f"{first.label}: attention weights of real train-split windows"), force=args.force)
        for entry in entries:
            for style in default_styles:
                if generated[entry.label].get(style):
                    render_sheet(generated[entry.label][style][0], paths[f"sheet-{entry.label}-{style}"], n=12, force=args.force)
        results["pictures"] = {k: str(v) for k, v in paths.items() if k != "results"}

    results["targets"] = {e.label: targets(results, e.label) for e in entries}
    results["timings_s"] = timings
    save_json(paths["results"], clean(results), force=args.force)
    return results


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
