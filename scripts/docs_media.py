"""The pictures and videos in docs/ that show what the default model dances, beside real clips.

    python scripts/docs_media.py [--model default] [--song examples/song.wav] [--out docs] [--real-video DIR]

For every style of the model, from the bundled example song (seed 0):
- ``docs/sheets/<style>.png``: 12 frames of the first 12 s of the dance;
- ``docs/sheets/<style>-real.png``: 12 frames of 12 s of a held-out real clip of the style (the pack's,
  from ../shared/data; the last 20 % of its first clip, which the model never saw);
- ``docs/joins/<style>.png``: three joins of the dance, 7 frames across each (0.2 s before to 0.2 s after);
- ``docs/video/<style>.mp4``: the dance's first 10 s, with the song.
``--real-video DIR`` also renders 10 s of each real clip there (not into docs/: the pack's terms do not
allow redistributing its motion, see the model card).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> None:
    import choreo
    from choreo import api
    from choreo.data import split_point
    from choreo.errors import ChoreoError
    from choreo.motion_io import read_motion
    from choreo.skeleton import normalize
    from choreo.video import render_sheet, render_video

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="default")
    parser.add_argument("--song", type=Path, default=ROOT / "examples" / "song.wav")
    parser.add_argument("--out", type=Path, default=ROOT / "docs")
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "coach-v1")
    parser.add_argument("--real-video", type=Path, default=None)
    args = parser.parse_args(argv)
    try:
        model = choreo.load_model(args.model)
        music = api.load_music(args.song, harmony=False)
        styles = [s.stem for s in sorted(Path(model.choreo_styles_dir).glob("*.json"))] if hasattr(model, "choreo_styles_dir") else model.bank.styles
        for folder in ("sheets", "joins", "video"):
            (args.out / folder).mkdir(parents=True, exist_ok=True)
        for style in styles:
            dance = api.generate(args.song, style, model=model, seed=0, music=music)
            poses = dance.poses
            render_sheet(poses[: 12 * 30], args.out / "sheets" / f"{style}.png", n=12, force=True)
            joins = [j for j in dance.metadata.get("joins", []) if 60 <= j < len(poses) - 10][:3] or [60, 120, 180]
            frames = [j + o for j in joins for o in range(-6, 7, 2)]
            render_sheet(poses, args.out / "joins" / f"{style}.png", frames=frames, columns=7, force=True)
            render_video(poses[: 10 * 30], args.out / "video" / f"{style}.mp4", music=args.song, force=True, size=(480, 360))
            real = _real_clip(args.data, style, read_motion, normalize, split_point)
            if real is not None:
                render_sheet(real[: 12 * 30], args.out / "sheets" / f"{style}-real.png", n=12, force=True)
                if args.real_video:
                    args.real_video.mkdir(parents=True, exist_ok=True)
                    render_video(real[: 10 * 30], args.real_video / f"{style}-real.mp4", force=True, size=(480, 360))
            print(f"{style}: sheets, joins at {[round(j / 30, 1) for j in joins]} s, video")
    except ChoreoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


def _real_clip(data: Path, style: str, read_motion, normalize, split_point):
    """The held-out split of the style's first clip in the pack, model space, or None without the pack."""
    folder = data / style
    clips = sorted(folder.glob("*.npz")) if folder.is_dir() else []
    if not clips:
        return None
    poses, _ = normalize(read_motion(clips[0]).poses)
    poses = np.nan_to_num(poses)
    return poses[split_point(len(poses)) :]


if __name__ == "__main__":
    main()
