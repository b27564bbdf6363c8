"""A quick look at a tokens-family model: tokenizer reconstruction, motion, speed, style recognisability.

    python benchmarks/evaluate_tokens.py MODEL.pt [--data ../shared/data/coach-v1] [--cache DIR]
        [--out-dir DIR] [--songs 2] [--seeds 2] [--strength 1.0] [--temperature T] [--top-k K] [--no-audio]

* tokenizer: mean per-joint error (torso units) of decode(encode(x)) on every non-overlapping 64-frame
  TEST-split window (front view), beside a constant pose (each window's own mean pose; the train mean pose).
* dances: for every style, dances on ``--songs`` held-out songs (the test split of clips with real audio,
  as in benchmarks/evaluate_model.py: choreo_eval.common.held_out_song), ``--seeds`` seeds each, from the style's Gaussian fitted on
  train-split windows; frozen share (frames with mean joint speed < 0.05 torso/s), mean joint speed
  beside the real clips of the style, and per-style recognition by ``choreo.metrics.StyleClassifier``
  (fitted on real train-split 4-s windows) of the dances and of their 4-s windows.
* speed: wall and CPU time of one 3-minute (5400-frame) dance on 1 thread.
* contact sheets ``OUT/sheet-<style>.png`` (generated) and ``OUT/real-<style>.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from choreo_eval.common import held_out_song  # noqa: E402

from choreo import metrics as M  # noqa: E402
from choreo.api import motion_windows  # noqa: E402
from choreo.data import DataConfig  # noqa: E402
from choreo.data import TrainingData  # noqa: E402
from choreo.generators.base import load_generator  # noqa: E402
from choreo.generators.tokens.train import tokenizer_eval  # noqa: E402
from choreo.styles import fit_style  # noqa: E402
from choreo.video import render_sheet  # noqa: E402

FPS = 30


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("--data", default=str(REPO.parent / "shared" / "data" / "coach-v1"))
    parser.add_argument("--cache", default=None)
    parser.add_argument("--out-dir", default=None)
    parser.add_argument("--songs", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--strength", type=float, default=1.0)
    parser.add_argument("--temperature", type=float, default=None)
    parser.add_argument("--top-k", type=int, default=None)
    parser.add_argument("--no-audio", action="store_true", help="generate from the rhythm channels only")
    parser.add_argument("--styles", default=None, help="comma-separated subset of styles")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    generator = load_generator(args.model)
    changes = {}
    if args.temperature is not None:
        changes["temperature"] = args.temperature
    if args.top_k is not None:
        changes["top_k"] = args.top_k
    if args.no_audio:
        changes["use_audio"] = False
    if changes:
        generator.config = dataclasses.replace(generator.config, **changes)
    out_dir = Path(args.out_dir or Path(args.model).parent / "eval")
    out_dir.mkdir(parents=True, exist_ok=True)
    data = TrainingData(args.data, DataConfig(), cache_dir=args.cache)
    results: dict = {"model": str(args.model), "config": dataclasses.asdict(generator.config), "strength": args.strength}

    results["tokenizer"] = tokenizer_eval(generator.tokenizer, data, window=64, max_windows=10_000)
    print("tokenizer (test split):", json.dumps(results["tokenizer"]), flush=True)

    # speed: one 3-minute dance
    songs = sorted((held_out_song(c) for c in data.clips if c.has_audio and c.has_beats), key=lambda s: -len(s.real))
    long = songs[0].music
    reps = int(np.ceil(5400 / len(long.features)))
    feats = np.concatenate([long.features] * reps)[:5400]
    beats = np.concatenate([long.beat_times + k * len(long.features) / FPS for k in range(reps)])
    three_min = dataclasses.replace(long, features=feats, beat_times=beats, duration=180.0)
    emb0 = generator.style_encoder.embed(data.clips[0].model_poses()[None, : generator.window_frames])[0]
    timing = {}
    for strength in (1.0, 2.0):
        wall, cpu = time.perf_counter(), time.process_time()
        generator.generate(three_min, emb0, seed=0, style_strength=strength)
        timing[f"strength_{strength:g}"] = {"wall_s": round(time.perf_counter() - wall, 3), "cpu_s": round(time.process_time() - cpu, 3)}
    results["speed_5400_frames"] = timing
    print("speed:", timing, flush=True)

    # styles from train-split windows
    styles = {}
    for name in data.styles:
        windows = [motion_windows(c.model_poses()[: c.train_end], generator.window_frames) for c in data.by_style[name]]
        windows = np.concatenate([w for w in windows if len(w)])
        att, emb = generator.style_attention(windows)
        styles[name] = fit_style(att, name, generator.fingerprint, emb)
    wanted = args.styles.split(",") if args.styles else data.styles

    classifier = M.StyleClassifier()
    train_w, train_l = [], []
    for clip in data.clips:
        for w in M.split_windows(clip.model_poses()[: clip.train_end], 4.0, 2.0, FPS):
            train_w.append(w)
            train_l.append(clip.style)
    classifier.fit(train_w, train_l, seed=0)

    by_music: dict = {}
    for song in songs:
        by_music.setdefault(song.style, []).append(song)
    chosen, groups = [], list(by_music.values())
    while len(chosen) < min(args.songs, len(songs)):
        for group in groups:
            if group and len(chosen) < args.songs:
                chosen.append(group.pop(0))
    results["songs"] = [s.name for s in chosen]
    dances, labels, per_style = [], [], {}
    for name in wanted:
        style_dances = []
        for i, song in enumerate(chosen):
            for k in range(args.seeds):
                seed = 1000 * i + k
                rng = np.random.default_rng(seed)
                emb = generator.embed_from_attention(styles[name].sample(1, rng))[0]
                pose0 = generator.sample_init_pose(rng)
                style_dances.append(generator.generate(song.music, emb, seed=seed, init_pose=pose0, style_strength=args.strength))
        real = [c.model_poses()[: c.train_end] for c in data.by_style[name]]
        per_style[name] = {
            "frozen_share": float(np.mean([M.frozen_share(d) for d in style_dances])),
            "mean_speed": float(np.mean([M.mean_joint_speed(d).mean() for d in style_dances])),
            "real_mean_speed": float(np.mean([M.mean_joint_speed(r).mean() for r in real])),
            "real_frozen_share": float(np.mean([M.frozen_share(r) for r in real])),
        }
        render_sheet(style_dances[0][:600], out_dir / f"sheet-{name}.png", n=12, force=True)
        render_sheet(real[0][:600], out_dir / f"real-{name}.png", n=12, force=True)
        dances += style_dances
        labels += [name] * len(style_dances)
        print(name, per_style[name], flush=True)
    windows, window_labels = [], []
    for d, lab in zip(dances, labels):
        for w in M.split_windows(d, 4.0, None, FPS):
            windows.append(w)
            window_labels.append(lab)
    results["per_style"] = per_style
    results["frozen_share"] = float(np.mean([M.frozen_share(d) for d in dances]))
    results["recognition_dances"] = classifier.accuracy_per_style(dances, labels)
    results["recognition_windows"] = classifier.accuracy_per_style(windows, window_labels)
    results["predicted"] = dict(zip([f"{lab}#{i}" for i, lab in enumerate(labels)], classifier.predict(dances)))
    print("frozen share (all dances):", round(results["frozen_share"], 4))
    print("recognition, dances:", json.dumps({k: round(v, 2) for k, v in results["recognition_dances"].items()}))
    print("recognition, 4-s windows:", json.dumps({k: round(v, 2) for k, v in results["recognition_windows"].items()}))
    (out_dir / "results.json").write_text(json.dumps(results, indent=1))
    print(f"wrote {out_dir / 'results.json'}")


if __name__ == "__main__":
    main()
