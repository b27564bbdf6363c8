"""On-style, always: how many dances of a style are made mostly of another style's moves.

    python benchmarks/on_style.py [--model default] [--song ../shared/data/music/vibe-ace.ogg] [--seeds 10]

For every style of the model, ``--seeds`` dances (seeds 0..N-1, ``--spread 1``: a new Gaussian sample of
the style each) on one song; each dance's ``.json`` ``sources`` say which clips its moves came from, and
so which styles. Prints, per style, the smallest and the mean share of a dance's seconds that are the
style's own moves, and how many dances were mostly (over half) another style's. Motion-graph models only.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> None:
    import numpy as np

    import choreo
    from choreo import api
    from choreo.errors import ChoreoError

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="default")
    parser.add_argument("--song", type=Path, default=ROOT.parent / "shared" / "data" / "music" / "vibe-ace.ogg")
    parser.add_argument("--seeds", type=int, default=10)
    args = parser.parse_args(argv)
    try:
        model = choreo.load_model(args.model)
        if not hasattr(model, "bank"):
            raise ChoreoError(f"{args.model}: not a motion-graph model (no bank of moves to count)")
        music = api.load_music(args.song, harmony=False)
        style_of = {s["clip"]: model.bank.styles[model.bank.style_of[k]] for k, s in enumerate(model.bank.sources)}
        print("| style | own moves' share: min | mean | dances mostly another style's |\n|---|---|---|---|")
        off = total = 0
        for style in model.bank.styles:
            shares = []
            for seed in range(args.seeds):
                used = api.generate(args.song, style, model=model, seed=seed, music=music, spread=1.0).metadata["sources"]
                shares.append(sum(u["seconds"] for u in used if style_of.get(u["clip"]) == style) / sum(u["seconds"] for u in used))
            bad = sum(s < 0.5 for s in shares)
            off, total = off + bad, total + len(shares)
            print(f"| {style} | {min(shares):.2f} | {np.mean(shares):.2f} | {bad} of {len(shares)} |")
        print(f"\n{off} of {total} dances ({off / total:.1%}) are mostly another style's moves")
    except ChoreoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()
