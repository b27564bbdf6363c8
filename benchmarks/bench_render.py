"""Speed of `choreo render`: a 3-minute dance (5400 frames) at 640x480, with and without the music mux.

    python benchmarks/bench_render.py            (~1 minute)
    python benchmarks/bench_render.py --repeat 3 (best of 3 per row)

The dance is a real mocap clip from ../shared/data (motorica-hiphop-d02, 4403 frames, played forwards
then backwards to 5400 frames) in model space, as `choreo generate` writes it; the music is a real
4-minute mp3 of the pack (dwm-rumba-06), trimmed to the dance by the renderer. Without the data, a
synthetic dancing figure and no music. Each row is the whole render_video call (fit, drawing, I420
conversion, x264, AAC, mux, atomic rename) with the default x264 tuning 'stick' (see choreo.video.STICK_X264),
in parts at once (the default on 2 or more cores) and as one x264, veryfast (the default before) and
ultrafast (`render --fast`). "draw + I420" rows are the OpenCV part alone. The machine is shared
with other jobs (the load average is printed), so the times are upper bounds.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
DATA = Path(os.environ.get("CHOREO_SHARED", REPO.parent / "shared")) / "data"
FRAMES = 3 * 60 * 30


def dance_and_song() -> tuple[np.ndarray, Path | None, str]:
    from choreo import skeleton
    from choreo.motion_io import read_motion

    clip = DATA / "coach-v1/hiphop/motorica-hiphop-d02.npz"
    song = DATA / "coach-v1/rumba/dwm-rumba-06.mp3"
    if clip.is_file():
        poses = read_motion(clip).poses
        poses = np.concatenate([poses, poses[::-1]])[:FRAMES]
        normed, _ = skeleton.normalize(poses)
        return normed, song if song.is_file() else None, "motorica-hiphop-d02 (model space)"
    rng = np.random.default_rng(0)
    base = rng.normal(scale=0.3, size=(1, 21, 2))
    wave = np.sin(np.arange(FRAMES) / 30 * 2 * np.pi)[:, None, None]
    return (base + 0.2 * wave * rng.normal(size=(1, 21, 2))).astype(np.float32), None, "synthetic"


def timed(fn) -> tuple[float, float]:
    """(wall seconds, CPU seconds of this process and its children) of fn()."""
    r0s, r0c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    fn()
    wall = time.perf_counter() - t0
    r1s, r1c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = sum(b.ru_utime - a.ru_utime + b.ru_stime - a.ru_stime for a, b in ((r0s, r1s), (r0c, r1c)))
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="runs per row; the best is kept")
    args = parser.parse_args()

    import cv2

    import choreo.video as render
    from choreo.video import draw

    poses, song, what = dance_and_song()
    size = (640, 480)
    rows = []

    fit = render.fit_frame(poses, size)
    pixels = fit.to_pixels(poses)
    canvas = np.zeros((size[1], size[0], 3), np.uint8)

    def draw_only():
        for t in range(len(poses)):
            canvas[:] = 0
            render.draw_frame(canvas, pixels[t], None, 3, fit.head_radius_px)
            cv2.cvtColor(canvas, cv2.COLOR_BGR2YUV_I420)

    def draw_incremental():  # what render_video does: only the box around the figure is redrawn
        for _ in draw._video_frames(pixels, size, draw._colors(None), render.DEFAULT_BACKGROUND, 3, fit.head_radius_px):
            pass

    configs = [("draw + I420 of whole frames (no encoding)", draw_only, None),
               ("draw + I420, incremental as render_video (no encoding)", draw_incremental, None)]  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        parts_default = render.auto_parts(len(poses), 30.0)
        for preset, parts in (("stick", None), ("stick", 1), ("veryfast", None), ("ultrafast", None)):
            for music in (None, song) if song else (None,):
                name = "'stick' (the default)" if preset == "stick" else preset
                how = (f"in {parts_default} parts at once (the default here)" if parts is None and parts_default > 1
                       else "one x264 with its own threads")  # fmt: skip
                label = f"render_video, x264 {name}, {how}, " + ("music muxed (mp3 -> AAC)" if music else "no music")
                out = Path(tmp) / f"{preset}-{parts}-{bool(music)}.mp4"

                def run(music=music, out=out, preset=preset, parts=parts):
                    render.render_video(poses, out, music=music, size=size, force=True, preset=preset, parts=parts)

                configs.append((label, run, out))
        for label, fn, out in configs:
            best = min((timed(fn) for _ in range(args.repeat)), key=lambda r: r[0])
            size_mb = out.stat().st_size / 1e6 if out is not None else float("nan")
            rows.append((label, best[0], best[1], size_mb))

    load = os.getloadavg()
    print(f"3-minute dance: {len(poses)} frames at {size[0]}x{size[1]}, 30 fps; dance: {what}; "
          f"music: {song.name if song else 'none'}; {os.cpu_count()} cores, load average {load[0]:.1f}")  # fmt: skip
    print()
    print("| what | wall s | frames/s | CPU s (all processes) | MP4 MB |")
    print("|---|---:|---:|---:|---:|")
    for label, wall, cpu, mb in rows:
        mb_text = "" if np.isnan(mb) else f"{mb:.1f}"
        print(f"| {label} | {wall:.1f} | {len(poses) / wall:.0f} | {cpu:.1f} | {mb_text} |")


if __name__ == "__main__":
    main()
