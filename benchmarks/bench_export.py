"""Speed of `choreo export`: a 3-minute dance (5400 frames at 30 fps) to every format, at 512x768.

    python benchmarks/bench_export.py              (~1 minute)
    python benchmarks/bench_export.py --repeat 3   (best of 3 per row)
    python benchmarks/bench_export.py --formats pose-images pose-video
    python benchmarks/bench_export.py --reference-frame docs/export-openpose-reference.png  (the README's image)

The dance is a real mocap clip from ../shared/data (motorica-hiphop-d02, played forwards then backwards
to 5400 frames) in model space, as `choreo generate` writes it; without the data, a synthetic dancing
figure. Each row is the whole export_dance call (load, fit, keypoints, drawing, encoding, writing the
files into a temp folder, the rename). The target of issue 12 is <= 10 s for pose-images and
pose-video. The machine is shared with other jobs (the load average is printed), so the times are
upper bounds.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
DATA = Path(os.environ.get("CHOREO_SHARED", REPO.parent / "shared")) / "data"
FRAMES = 3 * 60 * 30
TARGET_S = 10.0


def the_dance() -> tuple[np.ndarray, str]:
    from choreo import skeleton
    from choreo.motion_io import read_motion

    clip = DATA / "coach-v1/hiphop/motorica-hiphop-d02.npz"
    if clip.is_file():
        poses = read_motion(clip).poses
        poses = np.concatenate([poses, poses[::-1]] * 2)[:FRAMES]
        return skeleton.normalize(poses)[0], f"{clip.name} (mirrored in time to {FRAMES} frames)"
    t = np.arange(FRAMES)[:, None, None] / 30.0
    rng = np.random.default_rng(0)
    base = rng.normal(0, 0.6, (1, 21, 2))
    poses = base + 0.15 * np.sin(2 * np.pi * rng.uniform(0.5, 2, (1, 21, 2)) * t + rng.uniform(0, 6, (1, 21, 2)))
    return poses.astype(np.float32), "synthetic figure (../shared/data is absent)"


def reference_draw(keypoints: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """ControlNet's OpenPose annotator drawing (controlnet_aux ``draw_bodypose``) the plain way: the limbs
    first, each ellipse filled with its colour dimmed to int(c * 0.6), then the dots in full colour on
    top, RGB: what choreo's drawing must equal pixel for pixel."""
    import math

    import cv2

    from choreo.export import OPENPOSE_COLORS, OPENPOSE_LIMBS

    w, h = size
    canvas = np.zeros((h, w, 3), np.uint8)
    for i, (a, b) in enumerate(OPENPOSE_LIMBS):
        (xa, ya), (xb, yb) = keypoints[a], keypoints[b]
        angle = math.degrees(math.atan2(ya - yb, xa - xb))
        axes = (int(math.hypot(xa - xb, ya - yb) / 2), 4)
        dimmed = [int(float(c) * 0.6) for c in OPENPOSE_COLORS[i]]
        cv2.fillConvexPoly(canvas, cv2.ellipse2Poly((int((xa + xb) / 2), int((ya + yb) / 2)), axes, int(angle), 0, 360, 1), dimmed)
    for i, (x, y) in enumerate(keypoints):
        cv2.circle(canvas, (int(x), int(y)), 4, OPENPOSE_COLORS[i], thickness=-1)
    return canvas


def write_reference_frame(path: Path) -> None:
    """A constructed pose drawn by the reference scheme and by choreo export, and a frame of a real dance."""
    import cv2

    from choreo import skeleton
    from choreo.export import draw_openpose, fit_transform, openpose_keypoints

    size = (512, 768)
    pose = {"Nose": (0.05, 1.5), "Neck": (0, 1), "RShoulder": (-0.4, 0.95), "RElbow": (-0.75, 0.6), "RWrist": (-0.8, 1.2),
            "LShoulder": (0.4, 0.95), "LElbow": (0.6, 0.45), "LWrist": (0.85, 0.1), "MidHip": (0, 0), "RHip": (-0.2, 0),
            "RKnee": (-0.35, -0.9), "RAnkle": (-0.3, -1.8), "LHip": (0.2, 0), "LKnee": (0.45, -0.85), "LAnkle": (0.4, -1.75),
            "REar": (-0.12, 1.45), "LEar": (0.18, 1.45), "RHand": (-0.82, 1.4), "LHand": (0.95, -0.02), "RToe": (-0.32, -1.95),
            "LToe": (0.45, -1.9)}  # fmt: skip
    constructed = np.array([[pose[n] for n in skeleton.JOINTS]], np.float32)
    real, _ = the_dance()
    panels = []
    for poses, label, plain in ((constructed, "reference scheme", True), (constructed, "choreo export", False), (real[2400:2401], "choreo export, a dance", False)):
        px = fit_transform(poses, size).to_pixels(poses)
        coco = openpose_keypoints(px, np.ones((1, 21)), "coco18")[0][0]
        img = reference_draw(coco, size) if plain else draw_openpose(np.zeros((size[1], size[0], 3), np.uint8), coco, bgr=False)
        cv2.putText(img, label, (12, size[1] - 16), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (200, 200, 200), 2, cv2.LINE_AA)
        panels.append(img)
    sheet = np.concatenate([np.pad(p, ((0, 0), (0, 4), (0, 0)), constant_values=60) for p in panels], axis=1)
    sheet = cv2.resize(sheet, (sheet.shape[1] // 2, sheet.shape[0] // 2), interpolation=cv2.INTER_AREA)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), sheet[..., ::-1])
    print(f"wrote {path}")


def main() -> None:
    from choreo.export import FORMATS, export_dance

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--formats", nargs="*", default=list(FORMATS))
    parser.add_argument("--size", default="512x768")
    parser.add_argument("--reference-frame", type=Path, help="Write the README's comparison image here and stop.")
    args = parser.parse_args()
    if args.reference_frame:
        write_reference_frame(args.reference_frame)
        return

    poses, what = the_dance()
    print(f"dance: {what}, {len(poses)} frames; size {args.size}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        npy = Path(tmp) / "bench.npy"
        np.save(npy, poses.astype(np.float32))
        rows = []
        for fmt in args.formats:
            best, files, size = float("inf"), 0, 0
            for _ in range(args.repeat):
                out = Path(tmp) / "out"
                shutil.rmtree(out, ignore_errors=True)
                start = time.perf_counter()
                result = export_dance(npy, fmt, out, size=args.size)
                best = min(best, time.perf_counter() - start)
                files = result.files
                size = sum(p.stat().st_size for p in result.folder.iterdir())
            rows.append((fmt, best, files, size))
    print()
    print("| format | time (s) | frames/s | files | folder size (MB) | target |")
    print("|---|---:|---:|---:|---:|---|")
    for fmt, seconds, files, size in rows:
        target = f"<= {TARGET_S:.0f} s: {'met' if seconds <= TARGET_S else 'NOT met'}" if fmt in ("pose-images", "pose-video") else ""
        print(f"| {fmt} | {seconds:.2f} | {len(poses) / seconds:.0f} | {files} | {size / 1e6:.1f} | {target} |")


if __name__ == "__main__":
    main()
