"""Issue 10's targets per model, and the Markdown tables of benchmarks/evaluate_model.py."""

from __future__ import annotations

from typing import Any, Optional

from .common import CLASSIFIER_WINDOW_S, DEFAULT_STYLES, SEGMENT_S, finite, fmt, markdown_table, nanmedian, pct, ratio_list
from .sections import UNSTYLED

# Issue 10, "What the numbers must reach".
REAL_SHARE = 0.9  # each style recognised >= 0.9 x its held-out real windows
ABSOLUTE_STYLES, ABSOLUTE_MIN = DEFAULT_STYLES, 0.6  # popping, locking, anime >= 0.6
BALANCED_MIN = 0.7
LOSO_SHARE, LOSO_MIN = 0.5, 0.3  # a style fitted from clips: >= half the full model's, >= 0.3
FID_FACTOR = 1.3  # FID_k <= 1.3 x the random-real-window baseline
DIV_SHARE = STYLE_D_SHARE = 0.8
BAS_GAIN_MIN, BAS_CI_LOW_MIN = 1.5, 1.2
SWING_MAX = 0.6
TEMPO_SHARE = 12 / 14
FROZEN_MAX = 0.02
NOVELTY_MIN = 0.5
SPEED_MAX_S = 1.5


def _target(target: str, value: str, met: Optional[bool]) -> dict:
    return {"target": target, "value": value, "met": met}


def _le(value: Any, bound: float) -> Optional[bool]:
    return bool(value <= bound) if finite(value) and finite(bound) else False


def _ge(value: Any, bound: float) -> Optional[bool]:
    return bool(value >= bound) if finite(value) and finite(bound) else False


def loso_reference(results: dict, style: str, label: str) -> Optional[str]:
    """The model a leave-``style``-out model is compared with: the first one that trained on the style."""
    for model in results["models"]:
        if model["label"] != label and style in (model.get("trained_styles") or []):
            return model["label"]
    return None


def targets(results: dict, label: str) -> list[dict]:
    """Issue 10's targets for the model ``label``, each with the numbers that decide it."""
    held, rec = results["held_out"], results["every_style"]
    mine = rec["models"][label]
    real_rec = results["recognition"]["held_out_real"]
    gen_rec = mine["windows"]
    styles = [s for s in real_rec if s not in ("overall", "balanced")]
    out = []
    short = [f"{s} {fmt(gen_rec.get(s), 2)} < {fmt(REAL_SHARE * real_rec[s], 2)}" for s in styles
             if not _ge(gen_rec.get(s), REAL_SHARE * real_rec[s])]  # fmt: skip
    out.append(_target(f"each style recognised >= {REAL_SHARE} x its held-out real windows",
                       f"{len(styles) - len(short)} of {len(styles)}" + (f" (short: {'; '.join(short)})" if short else ""), not short))  # fmt: skip
    for style in ABSOLUTE_STYLES:
        if style in gen_rec:
            out.append(_target(f"{style} recognised >= {ABSOLUTE_MIN}", fmt(gen_rec[style], 2), _ge(gen_rec[style], ABSOLUTE_MIN)))
    out.append(_target(f"balanced recognition >= {BALANCED_MIN} (real {fmt(real_rec['balanced'], 2)})", fmt(gen_rec.get("balanced"), 2),
                       _ge(gen_rec.get("balanced"), BALANCED_MIN)))  # fmt: skip
    for style in results.get("loso", {}).get("styles", []):
        row = results["loso"]["rows"].get(label, {}).get(style)
        if row and row.get("unseen") is not False:
            ref = row.get("reference_recognition")
            bound = max(LOSO_SHARE * ref, LOSO_MIN) if finite(ref) else LOSO_MIN
            out.append(_target(f"{style} fitted from clips (never trained on): >= {LOSO_SHARE} x {row.get('reference') or '?'} and >= {LOSO_MIN}",
                               f"{fmt(row['recognition'], 2)} vs {fmt(ref, 2)}", _ge(row["recognition"], bound)))  # fmt: skip
    fid, base_fid = held[label]["summary"].get("fid_k"), held["baseline"]["summary"].get("fid_k")
    out.append(_target(f"FID_k <= {FID_FACTOR} x baseline (held-out music)", f"{fmt(fid, 2)} vs {fmt(base_fid, 2)}",
                       _le(fid, FID_FACTOR * base_fid) if finite(base_fid) else False))  # fmt: skip
    med, base_med = mine.get("fid_k_median_style"), rec["baseline"].get("fid_k_median_style")
    out.append(_target(f"FID_k of the median style <= {FID_FACTOR} x baseline's", f"{fmt(med, 2)} vs {fmt(base_med, 2)}",
                       _le(med, FID_FACTOR * base_med) if finite(base_med) else False))  # fmt: skip
    div, real_div = held[label]["summary"].get("div_k"), held["real"]["summary"].get("div_k")
    out.append(_target(f"Div_k >= {DIV_SHARE} x real", f"{fmt(div, 2)} vs {fmt(real_div, 2)}", _ge(div, DIV_SHARE * real_div) if finite(real_div) else False))
    sd, real_sd = mine["style"]["diversity"], mine["real_style"]["diversity"]
    out.append(_target(f"Style_d >= {STYLE_D_SHARE} x real (own encoder)", f"{fmt(sd, 2)} vs {fmt(real_sd, 2)}",
                       _ge(sd, STYLE_D_SHARE * real_sd) if finite(real_sd) else False))  # fmt: skip
    bas = held[label]["summary"]["bas"]
    low = bas["gain_ci"][0]
    out.append(_target(f"BAS gain >= {BAS_GAIN_MIN}, 95 % interval above {BAS_CI_LOW_MIN}",
                       f"{fmt(bas['gain'], 2)} [{fmt(low, 2)}, {fmt(bas['gain_ci'][1], 2)}]",
                       _ge(bas["gain"], BAS_GAIN_MIN) and finite(low) and low > BAS_CI_LOW_MIN))  # fmt: skip
    swings = {s: v["swing"] for s, v in mine["per_style"].items()}
    over = [f"{s} {fmt(v, 2)}" for s, v in swings.items() if not _le(v, SWING_MAX)]
    worst = max((v for v in swings.values() if finite(v)), default=float("nan"))
    out.append(_target(f"beat-folded speed swing <= {SWING_MAX} for every style", f"max {fmt(worst, 2)}" + (f" (over: {', '.join(over)})" if over else ""),
                       not over))  # fmt: skip
    tempo = results["tempo"].get(label, [])
    followed = sum(row["follow_share"] > 0.5 for row in tempo)
    out.append(_target("tempo follows on >= 12 of 14 click/drum tracks", f"{followed} of {len(tempo)}",
                       bool(tempo) and followed >= TEMPO_SHARE * len(tempo) - 1e-9))  # fmt: skip
    frozen = [(v, s, k) for s, row in mine["per_style"].items() for k, v in row["frozen_max_by_seed"].items() if finite(v)]
    worst_frozen = max(frozen, default=(float("nan"), "–", "–"))
    n_over = sum(v > FROZEN_MAX for v, _, _ in frozen)
    out.append(_target(f"frozen share <= {FROZEN_MAX:.0%} for every style and seed",
                       f"max {pct(worst_frozen[0])} ({worst_frozen[1]}, seed {worst_frozen[2]}); {n_over} of {len(frozen)} over",
                       bool(frozen) and n_over == 0))  # fmt: skip
    novelty = {s: v["novelty"]["ratio"] for s, v in mine["per_style"].items()}
    low_styles = [f"{s} {fmt(v, 2)}" for s, v in novelty.items() if not _ge(v, NOVELTY_MIN)]
    least = min((v for v in novelty.values() if finite(v)), default=float("nan"))
    out.append(_target(f"novelty >= {NOVELTY_MIN} for every style (new dances, not replays)",
                       f"min {fmt(least, 2)}, all {fmt(mine['novelty']['ratio'], 2)}" + (f" (low: {', '.join(low_styles)})" if low_styles else ""),
                       not low_styles))  # fmt: skip
    speed = results.get("speed", {}).get(label)
    if speed:
        out.append(_target(f"a {speed['dance_s'] / 60:.0f}-min dance, features given, in <= {SPEED_MAX_S} s", f"{fmt(speed['seconds'], 2)} s",
                           _le(speed["seconds"], SPEED_MAX_S)))  # fmt: skip
    return out


# ------------------------------------------------------------------------------------------- printing
def _row_order(results: dict) -> list[str]:
    held = results["held_out"]
    order = ["real"]
    for model in results["models"]:
        order += [n for n in (model["label"], model["label"] + UNSTYLED) if n in held]
    return order + (["baseline"] if "baseline" in held else [])


def print_tables(results: dict) -> None:
    held, order = results["held_out"], _row_order(results)
    labels = [m["label"] for m in results["models"]]
    n_songs = len(results["held_out_songs"])
    seconds = sum(s["seconds"] for s in results["held_out_songs"])
    seeds = results["settings"]["seeds"]
    print(f"### Held-out music: {n_songs} songs ({seconds / 60:.1f} min), the test split of every clip with real audio, {seeds} seed(s)\n")
    print("Rhythm (BAS: Bailando direction, sigma 50 ms; control = the same music's beats shifted by 1/4..3/4 beat; "
          "gain = own/shifted, 95 % bootstrap interval over songs; tempo follows = share of dances whose dominant period is "
          "within 8 % of 1/2, 1 or 2 beats, for waltz also 1/3 or 3; swing = beat-folded speed swing, median over dances)\n")  # fmt: skip
    rows = []
    for name in order:
        s = held[name]["summary"]
        bas = s["bas"]
        rows.append([name, s["n_dances"], fmt(bas["own"]), fmt(bas["shifted"]), fmt(bas["gain"]),
                     f"{fmt(bas['gain_ci'][0])}–{fmt(bas['gain_ci'][1])}", fmt(s["tempo_ok_share"], 2), fmt(s.get("swing_median"), 2)])  # fmt: skip
    print(markdown_table(["row", "dances", "BAS own", "BAS shifted", "gain", "gain 95 %", "tempo follows", "swing"], rows))
    print("\nBAS gain by style of the held-out music\n")
    music_styles = sorted({s["style"] for s in results["held_out_songs"]})
    rows = [[style, sum(s["style"] == style for s in results["held_out_songs"])]
            + [fmt(held[name]["summary"]["bas_by_style"].get(style, {}).get("gain"), 2) for name in order] for style in music_styles]  # fmt: skip
    print(markdown_table(["music style", "songs", *order], rows))
    print(f"\nRealism and style (FID_k / Div_k on {SEGMENT_S:.0f}-s kinetic segments vs the held-out real segments; real row = "
          "train split vs held-out, same count; features z-scored with every style's held-out segments; frozen = mean / max over "
          "dances; novelty = median distance of 2-s windows to the nearest training window over that of held-out real windows; "
          "Style_c / Style_d = paper Eq. 7 in a 3-D PCA of the row's model's embeddings (real and baseline: the first model's), mean over styles)\n")  # fmt: skip
    rows = []
    for name in order:
        s = held[name]["summary"]
        rows.append([name, fmt(s.get("fid_k"), 2), fmt(s.get("div_k"), 2), fmt(s["bone_cv"]), fmt(s["jitter"], 0),
                     f"{pct(s['frozen_share'])} / {pct(s.get('frozen_max'))}", fmt(s["novelty"]["ratio"], 2),
                     fmt(s["style"]["consistency"], 2), fmt(s["style"]["diversity"], 2)])  # fmt: skip
    print(markdown_table(["row", "FID_k ↓", "Div_k", "bone CV", "jitter", "frozen", "novelty", "Style_c ↓", "Style_d ↑"], rows))

    rec, every = results["recognition"], results["every_style"]
    print(f"\n### Every style: {len(every['songs'])} held-out songs x {results['settings']['recognition_seeds']} seed(s) per style and model\n")
    print(f"Recognition by the independent classifier ({rec['train_windows']} real train-split windows of {CLASSIFIER_WINDOW_S:.0f} s, "
          f"never generated ones): share of {CLASSIFIER_WINDOW_S:.0f}-s windows (whole dances in brackets) recognised as their style; "
          f"target >= {REAL_SHARE} x held-out real windows. * = the model never trained on the style (fitted from its clips)\n")  # fmt: skip
    styles = [s for s in rec["held_out_real"] if s not in ("overall", "balanced")]
    rows = []
    for style in styles + ["balanced"]:
        real = rec["held_out_real"].get(style)
        row = [style, fmt(real, 2)]
        for label in labels:
            m = every["models"][label]
            star = "*" if m["per_style"].get(style, {}).get("unseen") else ""
            value = m["windows"].get(style)
            mark = "" if style == "balanced" or _ge(value, REAL_SHARE * real) else " ✗"
            row.append(f"{fmt(value, 2)} ({fmt(m['dances'].get(style), 2)}){star}{mark}")
        rows.append(row)
    print(markdown_table(["style", "held-out real", *labels], rows))

    print("\nPer style: FID_k (vs the style's held-out real segments; baseline = random train-split windows of the style), "
          "novelty (1 = as new as held-out real dancing, < 0.5 = replays), beat-folded speed swing (median over dances; "
          "real = held-out split of the style's clips with beats, on their own beats), frozen share (max over dances, per seed; "
          "real = max over the style's held-out clips)\n")  # fmt: skip
    headers = ["style", "FID_k baseline"] + [f"FID_k {l}" for l in labels] + ["novelty baseline"] + [f"novelty {l}" for l in labels]
    headers += ["swing real"] + [f"swing {l}" for l in labels] + ["frozen real (max)"] + [f"frozen {l} (seeds)" for l in labels]
    rows = []
    for style in styles:
        base = every["baseline"]["per_style"].get(style, {})
        row = [style, fmt(base.get("fid_k"), 2)]
        row += [fmt(every["models"][l]["per_style"].get(style, {}).get("fid_k"), 2) for l in labels]
        row += [fmt(base.get("novelty", {}).get("ratio"), 2)]
        row += [fmt(every["models"][l]["per_style"].get(style, {}).get("novelty", {}).get("ratio"), 2) for l in labels]
        row += [fmt(every["real_swing"].get(style, {}).get("median"), 2)]
        row += [fmt(every["models"][l]["per_style"].get(style, {}).get("swing"), 2) for l in labels]
        row += [pct(every.get("real_frozen_max", {}).get(style))]
        row += [" / ".join(pct(v) for v in every["models"][l]["per_style"].get(style, {}).get("frozen_max_by_seed", {}).values()) for l in labels]
        rows.append(row)
    median = ["**median**", fmt(every["baseline"]["fid_k_median_style"], 2)] + [fmt(every["models"][l]["fid_k_median_style"], 2) for l in labels]
    median += ["–"] + [fmt(every["models"][l]["novelty"]["ratio"], 2) + " (all)" for l in labels]
    median += [fmt(nanmedian([v.get("median") for v in every["real_swing"].values()]), 2)]
    median += [fmt(nanmedian([v["swing"] for v in every["models"][l]["per_style"].values()]), 2) for l in labels] + ["" for _ in range(len(labels) + 1)]
    print(markdown_table(headers, rows + [median]))
    print("\nStyle_c / Style_d of the every-style dances vs the held-out real windows, each in its model's own embedding space\n")
    rows = [[l, fmt(every["models"][l]["real_style"]["consistency"], 2), fmt(every["models"][l]["style"]["consistency"], 2),
             fmt(every["models"][l]["real_style"]["diversity"], 2), fmt(every["models"][l]["style"]["diversity"], 2)] for l in labels]  # fmt: skip
    print(markdown_table(["model", "Style_c real", "Style_c generated", "Style_d real", "Style_d generated"], rows))

    loso = results.get("loso") or {}
    if loso.get("styles"):
        print("\n### Styles fitted from clips (leave-one-style-out)\n")
        rows = []
        for label in labels:
            for style in loso["styles"]:
                r = loso["rows"].get(label, {}).get(style)
                if r:
                    rows.append([label, style, {True: "no", False: "yes", None: "unknown"}[r["unseen"]], fmt(r["recognition"], 2),
                                 fmt(r["recognition_dances"], 2), r.get("reference") or "–", fmt(r.get("reference_recognition"), 2)])  # fmt: skip
        print(markdown_table(["model", "style", "trained on it", "recognised (windows)", "(dances)", "full model", "full model recognised"], rows))

    tempo = results["tempo"]
    if any(tempo.values()):
        first = next(v for v in tempo.values() if v)
        print(f"\n### Tempo following: {results['settings']['tempo_seconds']:.0f}-s tracks, dances for "
              f"{', '.join(sorted({d['style'] for r in first for d in r['dances']}))} x {results['settings']['tempo_seeds']} seed(s); "
              "follows = share of dances whose period is within 8 % of 1/2, 1 or 2 beats (dance / beat period of each dance)\n")  # fmt: skip
        rows = []
        for i, r in enumerate(first):
            row = [r["kind"], r["bpm"], fmt(r["detected_bpm"], 1)]
            for label in labels:
                t = tempo[label][i]
                row.append(f"{fmt(t['follow_share'], 2)} ({ratio_list([d['ratio'] for d in t['dances']])})")
            rows.append(row)
        print(markdown_table(["track", "BPM", "detected BPM", *labels], rows))

    print("\n### Targets of issue 10\n")
    rows = []
    names = [t["target"] for t in results["targets"][labels[0]]]
    for extra in (t["target"] for l in labels for t in results["targets"][l]):
        if extra not in names:
            names.append(extra)
    for name in names:
        row = [name]
        for label in labels:
            t = next((t for t in results["targets"][label] if t["target"] == name), None)
            row += ["–", ""] if t is None else [t["value"], "yes" if t["met"] else "**no**"]
        rows.append(row)
    headers = ["target"] + [h for label in labels for h in (label, "met")]
    print(markdown_table(headers, rows))
    print("\n### Runtime\n")
    timings = results["timings_s"]
    print(markdown_table(["part", "seconds"], [[k, fmt(v, 1)] for k, v in timings.items()] + [["total", fmt(sum(timings.values()), 1)]]))


def met_count(results: dict, label: str) -> str:
    ts = results["targets"][label]
    return f"{sum(bool(t['met']) for t in ts)} of {len(ts)}"

