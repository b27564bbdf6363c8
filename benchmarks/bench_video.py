"""Speed of pose extraction from videos (choreo.pose), on this machine, one thread.

    python benchmarks/bench_video.py [--video PATH ...] [--size 640x480] [--fit]

Each video (default: the four of ../shared/data/video) is first scaled and padded to --size with
ffmpeg, so every row is measured at the same resolution; then the default dancer and every dancer
(`--person all`) are extracted without the cache. Prints a markdown table: frames, wall seconds,
frames per second overall, CPU seconds (on a busy machine frames per CPU second is the fairer
number: the wall time then includes waiting for a core), and the seconds of each pass (scan: finding the dancers 4 times a second;
tracking: the per-dancer pass over every frame).

``--fit`` instead times what issue 20 asks about, a user's first ``choreo fit-style VIDEO`` (the video as
it is, a fresh process, an empty pose cache: every dancer is tracked): wall seconds against the video's
length, the process's CPU seconds and the load average before and after (``CHOREO_VIDEO_WORKERS=1``
measures what a user gets when another program holds the second core).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("CHOREO_SHARED", REPO.parent / "shared"))


def resized(video: Path, size: str, work: Path) -> Path:
    import imageio_ffmpeg

    w, h = size.split("x")
    out = work / f"{video.stem}-{size}.mp4"
    vf = f"scale={w}:{h}:force_original_aspect_ratio=decrease,pad={w}:{h}:(ow-iw)/2:(oh-ih)/2"
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-loglevel", "error", "-y", "-i", str(video), "-vf", vf,
                    "-c:v", "libx264", "-preset", "veryfast", "-crf", "18", "-c:a", "copy", str(out)], check=True)
    return out


def _cpu() -> float:
    """CPU seconds of this process and its threads (user + system)."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--video", type=Path, action="append")
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--fit", action="store_true", help="time a first `choreo fit-style VIDEO` per video instead")
    args = parser.parse_args()
    videos = args.video or sorted((SHARED / "data" / "video").glob("*.mp4"))
    if not videos:
        sys.exit(f"no videos: give --video, or set CHOREO_SHARED (looked in {SHARED / 'data' / 'video'})")
    if args.fit:
        return fit_rows(videos)
    import torch  # noqa: F401  (as choreo would have it loaded)

    from choreo.pose import read_video

    print(f"| video ({args.size}) | dancers | extracted | frames | wall s | frames/s | CPU s | frames per CPU s | scan s | tracking s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    print(f"load average before: {os.getloadavg()[0]:.2f}\n")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["CHOREO_CACHE_DIR"] = tmp
        for video in videos:
            clip = resized(video, args.size, Path(tmp))
            for person in (None, "all"):
                stages: dict[str, list[float]] = {}

                def progress(stage, done, total):
                    now = time.perf_counter()
                    entry = stages.setdefault(stage, [now, now, 0])
                    entry[1], entry[2] = now, done

                began, cpu0 = time.perf_counter(), _cpu()
                poses = read_video(clip, person=person, use_cache=False, progress=progress)
                wall, cpu = time.perf_counter() - began, _cpu() - cpu0
                frames = len(poses.landmarks[0])
                took = {k: v[1] - v[0] for k, v in stages.items()}
                print(f"| {video.name} | {len(poses.people)} | {'default' if person is None else 'all'} "
                      f"({len(poses.chosen)}) | {frames} | {wall:.1f} | {frames / wall:.1f} | {cpu:.1f} | {frames / cpu:.1f} | "
                      f"{took.get('finding dancers', 0):.1f} | {took.get('tracking', 0):.1f} |", flush=True)


def fit_rows(videos: list[Path]) -> None:
    """One row per video: a first ``choreo fit-style`` in a fresh process with an empty cache."""
    import resource

    from choreo.pose.video import probe

    print("| video | seconds | fit-style wall s | CPU s | wall / video | load before -> after |")
    print("|---|---|---|---|---|---|")
    for video in videos:
        seconds = probe(video).seconds
        with tempfile.TemporaryDirectory() as tmp:
            env = {k: v for k, v in os.environ.items() if k != "CHOREO_CACHE_DIR"}
            env["XDG_CACHE_HOME"] = tmp
            load0, before = os.getloadavg()[0], resource.getrusage(resource.RUSAGE_CHILDREN)
            began = time.perf_counter()
            subprocess.run([sys.executable, "-m", "choreo.cli", "fit-style", str(video), "--name", "bench", "-q",
                            "-o", str(Path(tmp) / "bench.json")], env=env, check=True, stdout=subprocess.DEVNULL)
            wall = time.perf_counter() - began
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
            print(f"| {video.name} | {seconds:.1f} | {wall:.1f} | {cpu:.1f} | {wall / seconds:.2f} | "
                  f"{load0:.2f} -> {os.getloadavg()[0]:.2f} |", flush=True)


if __name__ == "__main__":
    main()
