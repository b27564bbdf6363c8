"""How clean the poses choreo takes from dance videos are, and the dances of a style fitted from one (issue 20).

    python benchmarks/video_quality.py [--video PATH ...] [--raw] [--dances] [--songs N]

Poses: every video (default: the four of ../shared/data/video) is read with ``--person all`` through the
pose cache (``$CHOREO_CACHE_DIR``, else ``$XDG_CACHE_HOME/choreo``, else ``~/.cache/choreo``: the first run
extracts each video once, a rerun reads the cache), and each dancer's clip (``VideoPoses.motion``: 21 joints,
30 fps, cleaned by choreo/pose/smooth.py) is measured. ``--raw`` adds a row per dancer without that
cleaning. One markdown row per video and dancer:

- neck up: share of frames (with both points) where the Neck is above the MidHip;
- limb 2x: share of frames where an arm or leg bone (upper arm, forearm, thigh, shin) is longer than
  twice its median length over the clip;
- limb 2x local: the same, with each frame's lengths divided by the body's local scale first (:func:`body_scale`:
  the size of the body's longer bones, median over one second either side), so that a camera zoom (in
  hiphop-couple.mp4 the dancers grow to 1.4-1.7 times their size at 22-29 s) does not count as long limbs;
- spikes/min, swaps/min: ``choreo.metrics.spikes_per_minute`` (one-frame spikes, one-frame left/right
  swaps) on the clip in torso lengths, with travel;
- jerk: ``choreo.metrics.jitter`` (mean jerk, torso lengths/s^3);
- step max, jumps: the largest one-frame move of the torso centre (torso lengths) and the frames where it
  moves more than 0.35 torso in one frame (a jump to another dancer would be one; ``tests/test_pose.py``
  uses that bound on two-dancers.mp4);
- near others: frames where this dancer's torso centre is within 0.15 torso of another chosen dancer's
  (the same person tracked twice).

``--dances``: a style is fitted from hiphop-couple.mp4 (the default dancer) and danced on ``--songs`` songs
of ../shared/data/music (seed 0), beside the shipped popping and locking styles on the same songs and the
pack's Motorica mocap clips (coach-v1 popping, locking, hiphop ``motorica-*``): spikes per minute and
jerk, in model space (1 = one torso length).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("CHOREO_SHARED", REPO.parent / "shared"))
LIMBS = (("RShoulder", "RElbow"), ("RElbow", "RWrist"), ("LShoulder", "LElbow"), ("LElbow", "LWrist"),
         ("RHip", "RKnee"), ("RKnee", "RAnkle"), ("LHip", "LKnee"), ("LKnee", "LAnkle"))
JUMP_TORSO = 0.35
NEAR_TORSO = 0.15


def _centres(p: np.ndarray) -> np.ndarray:
    from choreo.skeleton import JOINT_INDEX as J

    return np.nanmean(p[:, [J["RShoulder"], J["LShoulder"], J["RHip"], J["LHip"]]], axis=1)


def body_scale(x: np.ndarray, fps: float) -> np.ndarray:
    """The body's size in each frame of ``x (T, 21, 2)``, 1 = its usual size: per frame, the upper
    quartile of (bone length / the bone's clip median) over the torso, the shoulder and hip widths and
    the eight limb bones (foreshortening shortens some bones of a pose, a zoom all of them), then the
    median of that over one second either side, over its own median. ``(T,)``."""
    from choreo.skeleton import JOINT_INDEX as J

    bones = (("Neck", "MidHip"), ("LShoulder", "RShoulder"), ("LHip", "RHip")) + LIMBS
    lengths = np.stack([np.linalg.norm(x[:, J[b]] - x[:, J[a]], axis=-1) for a, b in bones], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(lengths > 0, lengths / np.nanmedian(lengths, axis=0), np.nan)
    size = np.array([np.nanpercentile(r, 75) if np.isfinite(r).sum() >= 3 else np.nan for r in ratio])
    half = int(round(fps))
    rolling = np.array([np.nanmedian(size[max(0, t - half): t + half + 1]) if np.isfinite(size[max(0, t - half): t + half + 1]).any()
                        else np.nan for t in range(len(size))])
    rolling = np.where(np.isfinite(rolling), rolling, np.nanmedian(size))
    return rolling / np.nanmedian(size)


def clip_quality(p: np.ndarray, fps: float) -> dict:
    """The numbers of one clip ``p (T, 21, 2)`` (any units, y up)."""
    from choreo.metrics import jitter
    from choreo.metrics.naturalness import spikes_per_minute
    from choreo.skeleton import JOINT_INDEX as J
    from choreo.skeleton import torso_length

    torso = torso_length(p)
    x = p / torso
    neck, hip = x[:, J["Neck"], 1], x[:, J["MidHip"], 1]
    both = np.isfinite(neck) & np.isfinite(hip)
    lengths = np.stack([np.linalg.norm(x[:, J[b]] - x[:, J[a]], axis=-1) for a, b in LIMBS], axis=1)
    with np.errstate(invalid="ignore"):
        long = (lengths > 2 * np.nanmedian(lengths, axis=0)).any(axis=1)
    local = lengths / body_scale(x, fps)[:, None]
    with np.errstate(invalid="ignore"):
        long_local = (local > 2 * np.nanmedian(local, axis=0)).any(axis=1)
    seen = np.isfinite(lengths).any(axis=1)
    steps = np.linalg.norm(np.diff(_centres(x), axis=0), axis=1)
    glitches = spikes_per_minute(x, fps=fps)
    return {"frames": len(x), "neck_up": float((neck[both] > hip[both]).mean()),
            "limb2x": float(long[seen].mean()), "limb2x_local": float(long_local[seen].mean()), "spikes": glitches["spikes"], "swaps": glitches["swaps"],
            "jerk": jitter(x, fps=fps), "step_max": float(np.nanmax(steps)),
            "jumps": int(np.nansum(steps > JUMP_TORSO)), "torso": torso}


def _near_others(motions: list, torsos: list[float], fps: float) -> list[int]:
    """Per clip: frames (on the video's clock) where its torso centre is within NEAR_TORSO of another's."""
    starts = [int(round(m.music_offset_s * fps)) for m in motions]
    n = max(s + len(m.poses) for s, m in zip(starts, motions))
    timeline = np.full((len(motions), n, 2), np.nan)
    for k, (s, m) in enumerate(zip(starts, motions)):
        timeline[k, s:s + len(m.poses)] = _centres(m.poses)
    near = []
    for k in range(len(motions)):
        d = np.linalg.norm(timeline[k][None] - np.delete(timeline, k, axis=0), axis=-1)
        with np.errstate(invalid="ignore"):
            near.append(int(np.nansum((d < NEAR_TORSO * torsos[k]).any(axis=0))))
    return near


def poses_table(videos: list[Path], raw: bool) -> None:
    import choreo.pose.smooth as smooth
    from choreo.pose import read_video

    print("| video | size | dancer | cleaned | seconds | found | neck up | limb 2x | limb 2x local | spikes/min | swaps/min | jerk | step max | jumps > 0.35 | near others |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    clean = smooth.smooth_video_poses
    for video in videos:
        began = time.perf_counter()
        poses = read_video(video, person="all")
        took = time.perf_counter() - began
        for label, fn in (("yes", clean), ("raw", lambda kp, conf, *a, **k: (kp, conf, None))) if raw else (("yes", clean),):
            smooth.smooth_video_poses = fn
            try:
                motions = [poses.motion(k) for k in range(len(poses.chosen))]
            finally:
                smooth.smooth_video_poses = clean
            rows = [clip_quality(m.poses, m.fps) for m in motions]
            near = _near_others(motions, [r["torso"] for r in rows], motions[0].fps) if len(motions) > 1 else [0]
            for k, (m, r) in enumerate(zip(motions, rows)):
                print(f"| {video.name} | {poses.info.width}x{poses.info.height} | {poses.chosen[k]} of {len(poses.people)} | {label} | "
                      f"{r['frames'] / m.fps:.1f} | {poses.found[k]:.1%} | {r['neck_up']:.1%} | {r['limb2x']:.2%} | {r['limb2x_local']:.2%} | "
                      f"{r['spikes']:.1f} | {r['swaps']:.1f} | {r['jerk']:.0f} | {r['step_max']:.2f} | {r['jumps']} | {near[k]} |", flush=True)
        print(f"<!-- {video.name}: {'from the cache' if poses.from_cache else 'extracted'} in {took:.1f} s -->", flush=True)


def dances_table(n_songs: int) -> None:
    from choreo import api
    from choreo.motion_io import read_motion
    from choreo.skeleton import normalize

    model = api.load_model("default")
    video = SHARED / "data" / "video" / "hiphop-couple.mp4"
    style, failures = api.fit_style([video], "couple", model)
    if failures:
        sys.exit(f"fit failed: {failures}")
    songs = sorted((SHARED / "data" / "music").glob("*.ogg"))[:n_songs]
    print("| dances of | songs | minutes | spikes/min | swaps/min | jerk (torso/s³) | jerk / popping | jerk / locking |")
    print("|---|---|---|---|---|---|---|---|")
    results = {}
    for label, spec in (("hiphop-couple.mp4 (fitted)", style), ("popping (shipped)", "popping"), ("locking (shipped)", "locking")):
        dances = [api.generate(song, spec, model, seed=0) for song in songs]
        results[label] = [clip_quality(d.poses, d.fps) for d in dances]
    jerk = {k: float(np.mean([r["jerk"] for r in v])) for k, v in results.items()}
    mocap = []
    for style_dir in ("popping", "locking", "hiphop"):
        for clip in sorted((SHARED / "data" / "coach-v1" / style_dir).glob("motorica*.npz")):
            motion = read_motion(clip)
            poses, _ = normalize(motion.poses, motion.fps)
            mocap.append((clip.stem, clip_quality(poses, motion.fps), len(poses) / motion.fps / 60))
    for label, rows in results.items():
        minutes = sum(r["frames"] for r in rows) / 30.0 / 60
        spikes = sum(r["spikes"] * r["frames"] for r in rows) / sum(r["frames"] for r in rows)
        swaps = sum(r["swaps"] * r["frames"] for r in rows) / sum(r["frames"] for r in rows)
        print(f"| {label} | {len(rows)} | {minutes:.1f} | {spikes:.2f} | {swaps:.2f} | {jerk[label]:.0f} | "
              f"{jerk[label] / jerk['popping (shipped)']:.2f} | {jerk[label] / jerk['locking (shipped)']:.2f} |")
    for name, r, minutes in mocap:
        print(f"| {name} (mocap clip) | – | {minutes:.1f} | {r['spikes']:.2f} | {r['swaps']:.2f} | {r['jerk']:.0f} | "
              f"{r['jerk'] / jerk['popping (shipped)']:.2f} | {r['jerk'] / jerk['locking (shipped)']:.2f} |")
    fitted = jerk["hiphop-couple.mp4 (fitted)"]
    print("\nfitted-style jerk / each mocap clip's: " + ", ".join(f"{n} {fitted / r['jerk']:.2f}" for n, r, _ in mocap))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--video", type=Path, action="append")
    parser.add_argument("--raw", action="store_true", help="also each dancer's clip without choreo/pose/smooth.py")
    parser.add_argument("--dances", action="store_true", help="dances of a style fitted on hiphop-couple.mp4")
    parser.add_argument("--songs", type=int, default=4)
    args = parser.parse_args()
    videos = args.video or sorted((SHARED / "data" / "video").glob("*.mp4"))
    if not videos:
        sys.exit(f"no videos: give --video, or set CHOREO_SHARED (looked in {SHARED / 'data' / 'video'})")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    poses_table(videos, args.raw)
    if args.dances:
        print()
        dances_table(args.songs)
    print(f"\nload average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
