"""The OpenPose drawing of COCO-18 keypoints (ControlNet's annotator's scheme): pose images and pose video."""

from __future__ import annotations

import math
from typing import Iterator

import cv2
import numpy as np

# The COCO-18 drawing of today's ControlNet OpenPose annotators (controlnet_aux >= 0.0.4 ``draw_bodypose``,
# comfyui_controlnet_aux, sd-webui-controlnet and the ControlNet 1.1 annotator since 2023-03-27; the scheme
# comes from CMU OpenPose via Hzzone/pytorch-openpose): one colour per keypoint (RGB, keypoint i's dot has
# colour i), 17 limbs given as 1-based COCO-18 keypoint pairs (limb i in colour i). The limbs go first, each a
# filled ellipse of half-length |a - b| / 2 and half-width 4 px ("stickwidth") in its colour dimmed to 60 %
# (each channel ``int(c * 0.6)``, opaque: a later limb covers an earlier one), then the joint dots of radius
# 4 in full colour on top. (ControlNet 1.0 drew the dots first and blended each limb 60 % over them.)
# Only the published constants and the order are taken; the code below is choreo's own.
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
OPENPOSE_LIMB_ALPHA = 0.6  # a limb is drawn in its colour times this (each channel truncated), opaque

_COLORS_BGR = [tuple(int(v) for v in c[::-1]) for c in OPENPOSE_COLORS]
_LIMB_COLORS = [tuple(int(float(v) * OPENPOSE_LIMB_ALPHA) for v in c) for c in OPENPOSE_COLORS]
_LIMB_COLORS_BGR = [c[::-1] for c in _LIMB_COLORS]


def draw_openpose(canvas: np.ndarray, keypoints: np.ndarray, bgr: bool = True) -> np.ndarray:
    """Draw COCO-18 ``keypoints (18, 2)`` (pixels, y down; NaN = missing) on ``canvas (H, W, 3)`` uint8 in
    place, with the ControlNet annotator's scheme (see :data:`OPENPOSE_COLORS`); returns the canvas.

    ``bgr``: the canvas is BGR (OpenCV's order; PNG and video writers); else RGB. As the annotator,
    coordinates are truncated to whole pixels, the limbs go first (dimmed, opaque) and the dots on top.
    """
    dots = _COLORS_BGR if bgr else OPENPOSE_COLORS
    limbs = _LIMB_COLORS_BGR if bgr else _LIMB_COLORS
    kp = np.asarray(keypoints, dtype=np.float64)
    ok = np.isfinite(kp).all(-1)
    for i, (a, b) in enumerate(OPENPOSE_LIMBS):
        if not (ok[a] and ok[b]):
            continue
        (xa, ya), (xb, yb) = kp[a], kp[b]
        half_length = int(math.hypot(xa - xb, ya - yb) / 2)
        angle = int(math.degrees(math.atan2(ya - yb, xa - xb)))
        centre = (int((xa + xb) / 2), int((ya + yb) / 2))
        cv2.fillConvexPoly(canvas, cv2.ellipse2Poly(centre, (half_length, OPENPOSE_STICK_WIDTH), angle, 0, 360, 1), limbs[i])
    for i in np.flatnonzero(ok):
        cv2.circle(canvas, (int(kp[i, 0]), int(kp[i, 1])), OPENPOSE_JOINT_RADIUS, dots[i], thickness=-1)
    return canvas


def openpose_frames(coco: np.ndarray, size: tuple[int, int]) -> Iterator[np.ndarray]:
    """COCO-18 keypoints ``(T, 18, 2)`` in pixels -> each frame drawn on black (BGR; one reused canvas)."""
    w, h = size
    canvas = np.zeros((h, w, 3), dtype=np.uint8)
    for t in range(len(coco)):
        canvas[:] = 0
        yield draw_openpose(canvas, coco[t])
