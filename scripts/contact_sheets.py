"""Contact sheets of the default model's dances, one per shipped style, for the README.

    python scripts/contact_sheets.py [--model default] [--song examples/song.wav] [--out docs/sheets] [--seed 0]

Each sheet is 12 frames over the first 12 s of a dance generated for the bundled example song.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import choreo
from choreo.api import style_dirs
from choreo.styles import list_styles
from choreo.video import render_sheet


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="default")
    parser.add_argument("--song", default=str(Path(__file__).resolve().parents[1] / "examples" / "song.wav"))
    parser.add_argument("--out", default="docs/sheets")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=12.0)
    args = parser.parse_args(argv)
    model = choreo.load_model(args.model)
    music = choreo.load_music(args.song)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    shipped = style_dirs(model)[-1]
    for name, _ in list_styles([shipped]):
        dance = choreo.generate(args.song, name, model=model, seed=args.seed, music=music)
        render_sheet(dance.poses[: int(args.seconds * dance.fps)], out / f"{name}.png", n=12, force=True)
        print(f"wrote {out / name}.png")


if __name__ == "__main__":
    main()
