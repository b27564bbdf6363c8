"""The README's model-comparison tables, from the results.json files of benchmarks/evaluate_model.py.

    python benchmarks/compare_models.py gendance-v2=results-v2/results.json gendance-v1=results-v1/results.json

Every file must come from the same held-out music and seeds (the script checks the song lists). The
real and baseline rows are taken from the first file; each model contributes its own row and its
"no style embedding" row. A second table puts the issue's targets side by side.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _fmt(value, digits: int = 2) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _row(label: str, summary: dict, recognised: str, tempo: str) -> str:
    bas, style = summary["bas"], summary.get("style") or {}
    low, high = bas.get("gain_ci") or (None, None)
    gain = _fmt(bas.get("gain")) + (f" ({low:.2f}-{high:.2f})" if low is not None and high is not None else "")
    cells = [
        label, _fmt(bas.get("own"), 3), _fmt(bas.get("shifted"), 3), gain,
        _fmt(summary["fid_k"], 1), _fmt(summary["div_k"]), _fmt(summary["bone_cv"]), _fmt(summary["frozen_share"], 3),
        _fmt(style.get("consistency")), _fmt(style.get("diversity")), recognised, tempo,
    ]
    return "| " + " | ".join(cells) + " |"


def tables(named: list[tuple[str, dict]]) -> str:
    first_name, first = named[0]
    songs = first.get("held_out_songs")
    for name, result in named[1:]:
        if result.get("held_out_songs") != songs:
            raise SystemExit(f"{name}: evaluated on other held-out songs than {first_name}; rerun with the same data and seed")
    lines = [
        "| row | BAS own | BAS shifted | **gain** (95 % CI) | FID_k ↓ | Div_k | bone CV | frozen | Style_c ↓ | Style_d ↑ | recognised (balanced) | tempo follows (tracks) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    real = first["held_out"]["real"]["summary"]
    lines.append(_row("real", real, _fmt(first["recognition"]["held_out_real"]["balanced"]), "–"))
    for name, result in named:
        held = result["held_out"]
        tempo_ok = sum(t["follow_share"] > 0.5 for t in result["tempo"])
        tempo = f"{tempo_ok} of {len(result['tempo'])}"
        lines.append(_row(f"**{name}**", held["choreo"]["summary"], _fmt(result["recognition"]["choreo"]["dances"]["balanced"]), tempo))
        if "no style embedding" in held:
            lines.append(_row(f"{name}, no style embedding", held["no style embedding"]["summary"], "–", "–"))
        if "no contrastive" in held:
            lines.append(_row(f"{name}, no contrastive loss", held["no contrastive"]["summary"],
                              _fmt(result["recognition"].get("no contrastive", {}).get("dances", {}).get("balanced")), "–"))
    lines.append(_row("baseline (random real window)", first["held_out"]["baseline"]["summary"], "–", "–"))
    lines += ["", "| target | " + " | ".join(name for name, _ in named) + " |", "|---|" + "---|" * len(named)]
    targets = [t["target"] for t in first["targets"]]
    for i, target in enumerate(targets):
        cells = []
        for _, result in named:
            t = result["targets"][i]
            cells.append(f"{t['value']} {'(met)' if t['met'] else '**(missed)**'}")
        lines.append(f"| {target} | " + " | ".join(cells) + " |")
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
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise SystemExit(f"not the results.json of benchmarks/evaluate_model.py: no {exc} in it") from None


if __name__ == "__main__":
    sys.exit(main())
