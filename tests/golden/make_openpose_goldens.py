"""Make the golden pose pictures of tests/test_golden_openpose.py with the REAL controlnet_aux drawer.

Run in a scratch venv, never the project's (controlnet_aux pulls torch, timm and a second OpenCV):

    python3 -m venv /tmp/cnaux && /tmp/cnaux/bin/pip install controlnet_aux==0.0.10
    /tmp/cnaux/bin/python tests/golden/make_openpose_goldens.py

For each keypoint set (COCO-18 order, pixels of a frame, y down, None = missing) it writes
``openpose/<name>.json`` (the frame size and the keypoints) and ``openpose/<name>.png``: what
``controlnet_aux.open_pose.draw_poses`` draws (body only) for those keypoints handed over as fractions
of the frame, x / W and y / H, as the ControlNet editors' JSON loader hands over an OpenPose file.
The sets are made here, deterministically (numpy's default_rng seeds), with no choreo code.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent / "openpose"

# COCO-18: nose, neck, r shoulder, r elbow, r wrist, l shoulder, l elbow, l wrist, r hip, r knee, r ankle,
# l hip, l knee, l ankle, r eye, l eye, r ear, l ear
STANDING = [(256.4, 141.7), (255.9, 214.2), (197.3, 221.8), (175.6, 287.1), (168.2, 352.9), (314.8, 221.3),
            (336.1, 287.6), (343.7, 353.4), (226.5, 360.2), (219.3, 491.6), (218.8, 623.4), (285.6, 360.9),
            (292.7, 491.1), (293.2, 622.8), (248.1, 131.2), (264.7, 131.5), (234.6, 141.1), (278.3, 140.6)]
CROSSED = [(250.2, 120.3), (252.6, 196.8), (193.4, 205.2), (262.7, 250.1), (330.9, 214.6), (311.8, 203.9),
           (236.5, 262.3), None, (226.1, 358.7), (288.4, 462.2), (236.3, 588.9), (281.9, 357.4), (205.7, 455.3),
           (270.6, 590.1), (243.3, 110.2), (258.8, 109.7), None, (274.1, 118.8)]


def sets() -> dict:
    rng = np.random.default_rng(20)
    out = {"standing-512x768": ((512, 768), STANDING), "crossed-missing-512x768": ((512, 768), CROSSED)}
    # landscape, the dancer half out of the frame on the right
    out["offframe-768x512"] = ((768, 512), [None if p is None else (p[0] + 520.37, p[1] * 0.64 + 11.9) for p in STANDING])
    # random points: limbs that cross every which way, one missing
    pts = [tuple(float(v) for v in rng.uniform(5, 635, 2)) for _ in range(18)]
    pts[int(rng.integers(18))] = None
    out["random-640x640"] = ((640, 640), pts)
    big = rng.uniform([100, 100], [924, 924], (18, 2))
    out["random-1024x1024"] = ((1024, 1024), [tuple(float(v) for v in p) for p in big])
    return out


def main() -> None:
    from controlnet_aux.open_pose import PoseResult, draw_poses
    from controlnet_aux.open_pose.body import BodyResult, Keypoint
    from PIL import Image

    HERE.mkdir(parents=True, exist_ok=True)
    for name, ((w, h), points) in sets().items():
        keypoints = [None if p is None else Keypoint(p[0] / w, p[1] / h) for p in points]
        pose = PoseResult(BodyResult(keypoints, total_score=1.0, total_parts=18), None, None, None)
        canvas = draw_poses([pose], h, w, draw_body=True, draw_hand=False, draw_face=False)
        Image.fromarray(canvas).save(HERE / f"{name}.png")
        (HERE / f"{name}.json").write_text(json.dumps({"size": [w, h], "keypoints": points}, indent=1) + "\n")
        print(name, canvas.shape, int((canvas.sum(-1) > 0).sum()), "lit pixels")


if __name__ == "__main__":
    main()
