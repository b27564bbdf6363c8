"""The README's model-comparison tables, from the results.json files of benchmarks/evaluate_model.py.

    python benchmarks/compare_models.py v2=results-v2/results.json graph=results-graph/results.json

One ``evaluate_model.py --model A --model B`` run already gives one table; this joins runs made apart.
Every file must come from the same held-out music and seeds (the script checks the song lists). The
real and baseline rows are taken from the first file; each model of each file contributes its row and
its "no style embedding" row (named ``NAME`` when the file holds one model, else ``NAME/label``). A
second table puts issue 10's targets side by side.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the choreo_eval parts beside this script

from choreo_eval.common import fmt, markdown_table, pct  # noqa: E402
from choreo_eval.sections import UNSTYLED  # noqa: E402

HEADERS = ["row", "BAS own", "BAS shifted", "**gain** (95 % CI)", "FID_k ↓", "Div_k", "frozen max", "novelty", "swing",
           "Style_d ↑", "recognised (balanced)", "tempo follows (tracks)", "targets met"]  # fmt: skip


def _cells(label: str, summary: dict, recognised: str = "–", tempo: str = "–", met: str = "–") -> list[str]:
    bas = summary["bas"]
    low, high = bas.get("gain_ci") or (None, None)
    gain = fmt(bas.get("gain"), 2) + (f" ({low:.2f}-{high:.2f})" if low is not None and high is not None else "")
    return [label, fmt(bas.get("own")), fmt(bas.get("shifted")), gain, fmt(summary.get("fid_k"), 1), fmt(summary.get("div_k"), 2),
            pct(summary.get("frozen_max")), fmt((summary.get("novelty") or {}).get("ratio"), 2), fmt(summary.get("swing_median"), 2),
            fmt((summary.get("style") or {}).get("diversity"), 2), recognised, tempo, met]  # fmt: skip


def model_rows(named: list[tuple[str, dict]]) -> list[tuple[str, str, dict]]:
    """(row name, label inside its file, that file's results) of every model of every file."""
    rows = []
    for name, result in named:
        labels = [m["label"] for m in result["models"]]
        for label in labels:
            rows.append((name if len(labels) == 1 else f"{name}/{label}", label, result))
    return rows


def tables(named: list[tuple[str, dict]]) -> str:
    first_name, first = named[0]
    songs = first.get("held_out_songs")
    for name, result in named[1:]:
        if result.get("held_out_songs") != songs:
            raise SystemExit(f"{name}: evaluated on other held-out songs than {first_name}; rerun with the same data and seed")
    rows = [_cells("real", first["held_out"]["real"]["summary"], fmt(first["recognition"]["held_out_real"]["balanced"], 2))]
    models = model_rows(named)
    for row_name, label, result in models:
        held = result["held_out"]
        tempo = result["tempo"][label]
        followed = sum(t["follow_share"] > 0.5 for t in tempo)
        targets = result["targets"][label]
        met = f"{sum(bool(t['met']) for t in targets)} of {len(targets)}"
        balanced = fmt(result["every_style"]["models"][label]["windows"]["balanced"], 2)
        rows.append(_cells(f"**{row_name}**", held[label]["summary"], balanced, f"{followed} of {len(tempo)}", met))
        if label + UNSTYLED in held:
            rows.append(_cells(f"{row_name}{UNSTYLED}", held[label + UNSTYLED]["summary"]))
    rows.append(_cells("baseline (random real window)", first["held_out"]["baseline"]["summary"]))
    lines = [markdown_table(HEADERS, rows), ""]
    names = []
    for _, label, result in models:
        names += [t["target"] for t in result["targets"][label] if t["target"] not in names]
    target_rows = []
    for target in names:
        cells = [target]
        for _, label, result in models:
            t = next((t for t in result["targets"][label] if t["target"] == target), None)
            cells.append("–" if t is None else f"{t['value']} {'(met)' if t['met'] else '**(missed)**'}")
        target_rows.append(cells)
    lines.append(markdown_table(["target"] + [row_name for row_name, _, _ in models], target_rows))
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="+", help="NAME=path/to/results.json, the first gives the real and baseline rows")
    args = parser.parse_args(argv)
    named = []
    for item in args.results:
        name, sep, path = item.partition("=")
        if not sep:
            name, path = Path(item).parent.name, item
        try:
            named.append((name, json.loads(Path(path).read_text())))
        except (OSError, ValueError) as exc:
            raise SystemExit(f"{path}: not a readable results.json ({exc})") from None
    try:
        print(tables(named))
    except (KeyError, TypeError, IndexError, ValueError, StopIteration) as exc:
        raise SystemExit(f"not the results.json of benchmarks/evaluate_model.py: no {exc} in it") from None


if __name__ == "__main__":
    sys.exit(main())
