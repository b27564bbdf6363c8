"""`choreo live`'s numbers (issue 23): latency, the dance as danced, and a steady 10-minute run (the beats
against the offline tracker: ``bench_live_rhythm.py``).

    python benchmarks/bench_live.py [--sections dance steady] [--model default] [--songs 4]
        [--seeds 0 1] [--styles waltz rumba ...] [--steady-minutes 10] [--out results.json]

- **dance**: on held-out songs with real audio (the last 20 % of every pack clip that has its song; the
  same as ``evaluate_model.py``), for every style and seed, the live dance (its audio pushed in 512-sample
  blocks, as fast as it goes, strictly causally) beside the offline dance of the same song and seed:
  recognition by the independent classifier (trained on real train-split windows only), BAS gain on the
  offline beats, join acceleration ratio, joins changing a bone by > 10 %, planted-foot speed, frozen share,
  and the latency per frame (from a block's arrival to its pose, inside the program).
- **steady**: one run of ``--steady-minutes`` in real time (the shared songs, looped), as ``choreo live
  FILE --pace real`` runs it: frames late (given more than one frame after their audio arrived), CPU
  (cores used: process CPU time / wall time), and the RSS each minute.

Tables go to stdout (markdown), progress to stderr.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from choreo_eval import sections as S  # noqa: E402
from choreo_eval.common import DEFAULT_DATA, Counts, clean, log, markdown_table  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
MUSIC = REPO.parent / "shared" / "data" / "music"
BLOCK = 512


def live_dance(model, style, audio: np.ndarray, sr: int, seed: int):
    """The live dance of ``audio`` (pushed in blocks): (poses, dancer)."""
    from choreo.live.dancer import LiveDancer

    dancer = LiveDancer(model, style, sr=sr, seed=seed)
    poses = [f.pose for i in range(0, len(audio), BLOCK) for f in dancer.push(audio[i : i + BLOCK])]
    return np.stack(poses), dancer


def held_out_audio(song, sr: int) -> np.ndarray | None:
    """The held-out split's audio of a pack clip (None without audio)."""
    from choreo.audio import load_audio
    from choreo.constants import FPS

    clip = song.clip
    if clip.audio_path is None or clip.audio_offset_s is None:
        return None
    lo, hi = clip.frames("test")
    y = load_audio(clip.audio_path, sr)
    start = int(round((clip.audio_offset_s + lo / FPS) * sr))
    return y[max(0, start) : max(0, start) + int(round((hi - lo) / FPS * sr))]


def dance_section(args) -> dict:
    from choreo import api
    from choreo import metrics as M
    from choreo.data import TrainingData
    from choreo.generators.gendance.config import TrainConfig
    from choreo.metrics import naturalness as N

    model = api.load_model(args.model)
    data = TrainingData(args.data, TrainConfig(yaw_degrees=(0.0,)))
    classifier, _ = S.fit_classifier(data, Counts(), 0)
    songs = [s for s in S.recognition_songs(S.choose_songs(data, Counts()), 99) if s.clip.audio_path is not None][: args.songs]
    styles = args.styles or list(model.bank.styles)
    rows, kept = [], {"live": ([], []), "offline": ([], [])}
    latency = []
    for song in songs:
        audio = held_out_audio(song, 22050)
        if audio is None or len(audio) < 22050 * 10:
            continue
        log(f"{song.name}: {len(audio) / 22050:.0f} s")
        for style in styles:
            for seed in args.seeds:
                poses, dancer = live_dance(model, style, audio, 22050, seed)
                latency += list(dancer.latency_ms)
                offline = api.generate(song.name, style, model=model, seed=seed, music=song.music)
                for kind, x, joins in (("live", poses, dancer.metadata()["joins"]), ("offline", offline.poses, offline.metadata.get("joins", []))):
                    bas = M.beat_alignment_report(x, song.music.beat_times)
                    rows.append({"song": song.name, "style": style, "seed": seed, "kind": kind, "bas_gain": bas["gain"],
                                 "join_acc": N.join_acceleration_ratio(x, joins), "bone_10": N.join_bone_change(x, joins)["share_above"],
                                 "foot_cm_s": N.planted_foot_speed(x) * N.CM_PER_TORSO, "frozen": M.frozen_share(x)})
                    kept[kind][0].append(x)
                    kept[kind][1].append(style)
    out = {"songs": [s.name for s in songs], "rows": rows, "latency_ms": {"p50": float(np.percentile(latency, 50)),
           "p95": float(np.percentile(latency, 95)), "max": float(np.max(latency))}, "recognition": {}}
    for kind, (dances, labels) in kept.items():
        out["recognition"][kind] = classifier.accuracy_per_style(dances, labels)
    header = ["style", "recognised live / offline", "BAS gain live / offline", "join acc live / offline", "bone >10 % live / offline",
              "foot cm/s live / offline", "frozen live"]
    table = []
    for style in styles + ["all"]:
        pick = [r for r in rows if style == "all" or r["style"] == style]

        def med(kind, key):
            v = [r[key] for r in pick if r["kind"] == kind and np.isfinite(r[key])]
            return float(np.median(v)) if v else float("nan")

        rec = [out["recognition"][k].get(style if style != "all" else "balanced", float("nan")) for k in ("live", "offline")]
        table.append([style, f"{rec[0]:.2f} / {rec[1]:.2f}"] + [f"{med('live', k):.2f} / {med('offline', k):.2f}" for k in ("bas_gain", "join_acc", "bone_10", "foot_cm_s")]
                     + [f"{med('live', 'frozen'):.3f}"])
    print(f"\n## The dance as danced live ({len(songs)} held-out songs, seeds {args.seeds}; latency per frame p50 "
          f"{out['latency_ms']['p50']:.2f} ms, p95 {out['latency_ms']['p95']:.2f} ms, max {out['latency_ms']['max']:.1f} ms)\n")
    print(markdown_table(header, table))
    return out


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def steady_section(args) -> dict:
    from choreo import api
    from choreo.audio import load_audio
    from choreo.live.session import Session

    sr = 22050
    songs = sorted(MUSIC.glob("*.ogg"))
    if not songs:
        log("steady: no songs in ../shared/data/music: skipped")
        return {}
    y = np.concatenate([load_audio(p, sr) for p in songs])
    total = int(args.steady_minutes * 60 * sr)
    y = np.tile(y, int(np.ceil(total / len(y))))[:total]

    class Paced:  # a file source at real-time pace, without the decoding
        recorded = None

        def __iter__(self):
            start = time.perf_counter()
            for i in range(0, len(y), BLOCK):
                wait = start + (i + BLOCK) / sr - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                yield y[i : i + BLOCK]

        def close(self):
            pass

    from choreo.live.dancer import LiveDancer

    dancer = LiveDancer(api.load_model(args.model), args.steady_style, sr=sr, seed=0)
    rss = []

    class Probe:  # samples the RSS once a minute of music
        def send(self, frame):
            if frame.index % (60 * 30) == 0:
                rss.append(round(_rss_mb(), 1))

    cpu0 = resource.getrusage(resource.RUSAGE_SELF)
    session = Session(dancer, Paced(), [Probe()])
    summary = session.run()
    cpu1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    out = dict(summary, cores=round(cpu / max(summary["wall_seconds"], 1e-9), 3), rss_mb_per_minute=rss,
               late_share=summary["late_frames"] / max(summary["frames"], 1))
    print(f"\n## Steady: {args.steady_minutes:g} min in real time ({args.steady_style})\n")
    print(markdown_table(["frames", "late (> 1 frame)", "latency p95", "cores used", "RSS first / last minute (MB)"],
                         [[out["frames"], f"{out['late_share'] * 100:.2f} %", f"{out['latency_p95_ms']:.2f} ms", f"{out['cores']:.2f}",
                           f"{rss[0] if rss else float('nan')} / {rss[-1] if rss else float('nan')}"]]))
    return out


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sections", nargs="+", default=["dance", "steady"], choices=["dance", "steady"])
    p.add_argument("--model", default="default")
    p.add_argument("--data", type=Path, default=DEFAULT_DATA)
    p.add_argument("--songs", type=int, default=4)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--styles", nargs="+")
    p.add_argument("--steady-minutes", type=float, default=10.0)
    p.add_argument("--steady-style", default="house")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)
    results = {}
    for name in args.sections:
        results[name] = {"dance": dance_section, "steady": steady_section}[name](args)
    if args.out:
        args.out.write_text(json.dumps(clean(results), indent=1))
    return results


if __name__ == "__main__":
    main()
