"""The OpenPose drawing of COCO-18 keypoints (ControlNet's annotator's scheme): pose images and pose video."""

from __future__ import annotations

import math
from typing import Iterator

import cv2
import numpy as np

# The COCO-18 drawing scheme of the reference OpenPose renderer (CMU OpenPose, as re-implemented in
# Hzzone/pytorch-openpose and copied by ControlNet's annotator: lllyasviel/ControlNet-v1-1-nightly,
# annotator/openpose/util.py, draw_bodypose; the ComfyUI / controlnet_aux preprocessors draw the same):
# one colour per keypoint (RGB, keypoint i's dot has colour i), 17 limbs given as 1-based COCO-18 keypoint
# pairs (limb i is drawn in colour i), joint dots of radius 4 drawn first, then each limb as a filled
# ellipse of half-length |a - b| / 2 and half-width 4 px ("stickwidth"), blended 60 % over the canvas.
# Only the published constants are taken; the drawing below is choreo's own (and restricted to each
# limb's bounding box, which gives the same pixels as blending the whole frame).
OPENPOSE_COLORS: tuple[tuple[int, int, int], ...] = (
    (255, 0, 0), (255, 85, 0), (255, 170, 0), (255, 255, 0), (170, 255, 0), (85, 255, 0), (0, 255, 0),
    (0, 255, 85), (0, 255, 170), (0, 255, 255), (0, 170, 255), (0, 85, 255), (0, 0, 255), (85, 0, 255),
    (170, 0, 255), (255, 0, 255), (255, 0, 170), (255, 0, 85),
)  # fmt: skip
#: The 17 drawn limbs as 0-based COCO-18 index pairs (the scheme's 1-based list minus one).
OPENPOSE_LIMBS: tuple[tuple[int, int], ...] = tuple(
    (a - 1, b - 1)
    for a, b in (
        (2, 3), (2, 6), (3, 4), (4, 5), (6, 7), (7, 8), (2, 9), (9, 10), (10, 11), (2, 12), (12, 13),
        (13, 14), (2, 1), (1, 15), (15, 17), (1, 16), (16, 18),
    )
)  # fmt: skip
OPENPOSE_STICK_WIDTH = 4  # half-width of a limb ellipse, pixels
OPENPOSE_JOINT_RADIUS = 4  # joint dot radius, pixels
OPENPOSE_LIMB_ALPHA = 0.6  # a limb is blended over the canvas at this weight

_COLORS_BGR = [tuple(int(v) for v in c[::-1]) for c in OPENPOSE_COLORS]


def draw_openpose(canvas: np.ndarray, keypoints: np.ndarray, bgr: bool = True) -> np.ndarray:
    """Draw COCO-18 ``keypoints (18, 2)`` (pixels, y down; NaN = missing) on ``canvas (H, W, 3)`` uint8 in
    place, with the reference OpenPose scheme (see :data:`OPENPOSE_COLORS`); returns the canvas.

    ``bgr``: the canvas is BGR (OpenCV's order; PNG and video writers); else RGB. As the reference,
    coordinates are truncated to whole pixels, the dots go first and each limb is blended over them.
    """
    colors = _COLORS_BGR if bgr else OPENPOSE_COLORS
    kp = np.asarray(keypoints, dtype=np.float64)
    ok = np.isfinite(kp).all(-1)
    H, W = canvas.shape[:2]
    ipts = np.where(ok[:, None], kp, 0.0).astype(np.int64)
    for i in range(18):
        if ok[i]:
            cv2.circle(canvas, (int(ipts[i, 0]), int(ipts[i, 1])), OPENPOSE_JOINT_RADIUS, colors[i], thickness=-1)
    for i, (a, b) in enumerate(OPENPOSE_LIMBS):
        if not (ok[a] and ok[b]):
            continue
        (xa, ya), (xb, yb) = kp[a], kp[b]
        length = math.hypot(xa - xb, ya - yb)
        angle = math.degrees(math.atan2(ya - yb, xa - xb))
        centre = (int((xa + xb) / 2), int((ya + yb) / 2))
        poly = cv2.ellipse2Poly(centre, (int(length / 2), OPENPOSE_STICK_WIDTH), int(angle), 0, 360, 1)
        bx, by, bw, bh = cv2.boundingRect(poly)
        x_lo, y_lo, x_hi, y_hi = max(bx, 0), max(by, 0), min(bx + bw, W), min(by + bh, H)
        if x_lo >= x_hi or y_lo >= y_hi:
            continue
        roi = canvas[y_lo:y_hi, x_lo:x_hi]
        layer = roi.copy()
        poly -= np.array([x_lo, y_lo], dtype=poly.dtype)
        cv2.fillConvexPoly(layer, poly, colors[i])
        cv2.addWeighted(roi, 1.0 - OPENPOSE_LIMB_ALPHA, layer, OPENPOSE_LIMB_ALPHA, 0, dst=roi)
    return canvas


def openpose_frames(coco: np.ndarray, size: tuple[int, int]) -> Iterator[np.ndarray]:
    """COCO-18 keypoints ``(T, 18, 2)`` in pixels -> each frame drawn on black (BGR; one reused canvas)."""
    w, h = size
    canvas = np.zeros((h, w, 3), dtype=np.uint8)
    for t in range(len(coco)):
        canvas[:] = 0
        yield draw_openpose(canvas, coco[t])
